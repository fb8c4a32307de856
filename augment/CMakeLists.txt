# Two libraries share this folder.
# - viewaug_augment, the augmentation algorithms: mesh/ (import, catalogs, parts), render/
#   (Embree G-buffers), align/ (2D-to-3D alignment), synth/ (novel-view synthesis) and the
#   manifest-free stages of pipeline/ (view sampling, instances and compositing rules, the
#   compositing pixel operations, contact sheets, benchmark generation, their options). They see core, the datasets layer and the
#   detectors' features, never the manifest: each declares its own options (Errors()/Check()).
# - viewaug_pipeline, the job the manifest drives: pipeline/augment.cc (plan -> align ->
#   synthesize -> composite -> write), pipeline/finalize.cc (sets, formats, summary; shard
#   merge), pipeline/aligners.cc (the aligners and alignment files) and pipeline/align_setup.cc
#   (manifest -> alignment setup). Above the manifest.
set(VIEWAUG_PIPELINE_SOURCES ${CMAKE_CURRENT_SOURCE_DIR}/pipeline/augment.cc
    ${CMAKE_CURRENT_SOURCE_DIR}/pipeline/finalize.cc ${CMAKE_CURRENT_SOURCE_DIR}/pipeline/aligners.cc
    ${CMAKE_CURRENT_SOURCE_DIR}/pipeline/align_setup.cc)
file(GLOB_RECURSE VIEWAUG_AUGMENT_SOURCES CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/*.cc)
list(REMOVE_ITEM VIEWAUG_AUGMENT_SOURCES ${VIEWAUG_PIPELINE_SOURCES})
add_library(viewaug_augment ${VIEWAUG_AUGMENT_SOURCES})
target_include_directories(viewaug_augment PUBLIC ${VIEWAUG_INCLUDE_ROOT})
target_link_libraries(viewaug_augment PUBLIC viewaug_core viewaug_datasets viewaug_detectors
                      embree OpenEXR::OpenEXR assimp::assimp libzip::zip opencv_photo)

add_library(viewaug_pipeline ${VIEWAUG_PIPELINE_SOURCES})
target_include_directories(viewaug_pipeline PUBLIC ${VIEWAUG_INCLUDE_ROOT})
target_link_libraries(viewaug_pipeline PUBLIC viewaug_manifest viewaug_augment viewaug_detectors
                      viewaug_datasets viewaug_core)
