# The manifest (schema/, examples/, loader) and the dataset readers/writers (VOC, COCO, YOLO, Pascal3D+).
viewaug_module(viewaug_datasets viewaug_core pugixml::pugixml PkgConfig::MATIO ZLIB::ZLIB)
