# Peer comparisons (issue 6): programs run by hand, not by scripts/bench.sh (they train
# detectors for minutes). dlib_peer: dlib's HOG detector vs our DPM on viewbench-cars.
add_executable(dlib_peer dlib_peer.cc)
target_link_libraries(dlib_peer PRIVATE viewaug_detectors viewaug_eval viewaug_datasets viewaug_core
                      dlib::dlib nlohmann_json::nlohmann_json)
target_compile_definitions(dlib_peer PRIVATE VIEWAUG_SHARED_DIR="${CMAKE_SOURCE_DIR}/../shared")
