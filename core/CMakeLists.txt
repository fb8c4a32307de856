# Small shared pieces: camera and view-sphere conventions, parallel facade, logging, progress, I/O.
viewaug_module(viewaug_core Eigen3::Eigen opencv_core opencv_imgproc opencv_imgcodecs
               TBB::tbb nlohmann_json::nlohmann_json Threads::Threads)
