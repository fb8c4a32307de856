# The CLI: every subcommand is a Run<Name>(args) function in viewaug_cli so tests call them;
# main.cc is only the table that dispatches to them.
file(GLOB VIEWAUG_CLI_SOURCES CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/commands/*.cc)
add_library(viewaug_cli ${VIEWAUG_CLI_SOURCES})
target_include_directories(viewaug_cli PUBLIC ${VIEWAUG_INCLUDE_ROOT})
target_link_libraries(viewaug_cli PUBLIC viewaug_augment viewaug_detectors viewaug_eval
                      viewaug_datasets viewaug_core CLI11::CLI11)
add_executable(viewaug main.cc)
target_link_libraries(viewaug PRIVATE viewaug_cli)
