# Two libraries share this folder:
# - viewaug_datasets: the dataset readers and writers (VOC, COCO, YOLO, Pascal3D+, instance
#   masks, dataset-info) and the plain dataset specs; sees core only.
# - viewaug_manifest: the JSON manifest (manifest*.cc, schema/, examples/), which maps JSON onto
#   the options every module declares (options.h gathers them), so it sits above the algorithm
#   modules and the scorer.
file(GLOB VIEWAUG_DATASETS_SOURCES CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/*.cc)
set(VIEWAUG_MANIFEST_SOURCES ${CMAKE_CURRENT_SOURCE_DIR}/manifest.cc ${CMAKE_CURRENT_SOURCE_DIR}/manifest_reader.cc
    ${CMAKE_CURRENT_SOURCE_DIR}/manifest_json.cc)
list(REMOVE_ITEM VIEWAUG_DATASETS_SOURCES ${VIEWAUG_MANIFEST_SOURCES})
add_library(viewaug_datasets ${VIEWAUG_DATASETS_SOURCES})
target_include_directories(viewaug_datasets PUBLIC ${VIEWAUG_INCLUDE_ROOT})
target_link_libraries(viewaug_datasets PUBLIC viewaug_core pugixml::pugixml PkgConfig::MATIO ZLIB::ZLIB)

add_library(viewaug_manifest ${VIEWAUG_MANIFEST_SOURCES})
target_include_directories(viewaug_manifest PUBLIC ${VIEWAUG_INCLUDE_ROOT})
target_link_libraries(viewaug_manifest PUBLIC viewaug_augment viewaug_detectors viewaug_eval
                      viewaug_datasets viewaug_core)
