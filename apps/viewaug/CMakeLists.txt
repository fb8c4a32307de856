# The CLI: every subcommand is a Run<Name>(args) function in viewaug_cli so tests call them;
# main.cc is only the table that dispatches to them.
file(GLOB VIEWAUG_CLI_SOURCES CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/commands/*.cc)
add_library(viewaug_cli ${VIEWAUG_CLI_SOURCES})
target_include_directories(viewaug_cli PUBLIC ${VIEWAUG_INCLUDE_ROOT})
target_link_libraries(viewaug_cli PUBLIC viewaug_experiment viewaug_pipeline viewaug_manifest viewaug_augment
                      viewaug_detectors viewaug_eval viewaug_datasets viewaug_core CLI11::CLI11)
add_executable(viewaug main.cc)
target_link_libraries(viewaug PRIVATE viewaug_cli)

# The demo manifest is embedded in the binary (viewaug demo needs no source tree).
set(VIEWAUG_DEMO_MANIFEST ${CMAKE_SOURCE_DIR}/datasets_manifest/examples/demo.json)
set_property(DIRECTORY APPEND PROPERTY CMAKE_CONFIGURE_DEPENDS ${VIEWAUG_DEMO_MANIFEST})
file(READ ${VIEWAUG_DEMO_MANIFEST} VIEWAUG_DEMO_MANIFEST_TEXT)
file(WRITE ${CMAKE_CURRENT_BINARY_DIR}/generated/demo_manifest.h
     "// Generated from datasets_manifest/examples/demo.json by CMake.\n#pragma once\ninline constexpr const char* kDemoManifestJson = R\"VIEWAUGJSON(${VIEWAUG_DEMO_MANIFEST_TEXT})VIEWAUGJSON\";\n")
target_include_directories(viewaug_cli PRIVATE ${CMAKE_CURRENT_BINARY_DIR}/generated)
