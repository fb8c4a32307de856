# Google Benchmark kernels: every benchmarks/*_bench.cc is one program; scripts/bench.sh runs
# them in Release and collects their figures into bench.json.
file(GLOB VIEWAUG_BENCH_SOURCES CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/*_bench.cc)
foreach(src ${VIEWAUG_BENCH_SOURCES})
  get_filename_component(name ${src} NAME_WE)
  add_executable(${name} ${src} ${CMAKE_CURRENT_SOURCE_DIR}/bench_context.cc)
  target_link_libraries(${name} PRIVATE viewaug_cli viewaug_experiment viewaug_pipeline viewaug_manifest viewaug_augment viewaug_detectors viewaug_eval
                        viewaug_datasets viewaug_core benchmark::benchmark dlib::dlib)
  target_compile_definitions(${name} PRIVATE VIEWAUG_SHARED_DIR="${CMAKE_SOURCE_DIR}/../shared")
  list(APPEND bench_targets ${name})
endforeach()
set(VIEWAUG_BENCH_TARGETS ${bench_targets} dlib_peer PARENT_SCOPE)
add_subdirectory(peers)
