# One library for the augmentation side: mesh/, render/, align/, synth/, pipeline/.
viewaug_module(viewaug_augment viewaug_core viewaug_datasets viewaug_detectors
               embree OpenEXR::OpenEXR assimp::assimp libzip::zip opencv_photo)
