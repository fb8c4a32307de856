# One GoogleTest binary per folder of tests/ (tests/<module>/*_test.cc), each test registered
# with ctest by gtest_discover_tests so `ctest -R` filters single tests.
include(GoogleTest)
set(VIEWAUG_TEST_DATA ${CMAKE_CURRENT_SOURCE_DIR}/data)
# Tests that need the benchmark read it from here and skip (GTEST_SKIP) when it is absent.
get_filename_component(VIEWAUG_SHARED_DIR ${CMAKE_SOURCE_DIR}/../shared ABSOLUTE)

# Support code every test binary links (tests/testing/testutil.h): temporary folders, shell
# commands, output snapshots, an analytic test mesh.
add_library(viewaug_testing STATIC testing/testutil.cc)
target_link_libraries(viewaug_testing PUBLIC viewaug_pipeline viewaug_augment viewaug_core)

file(GLOB VIEWAUG_TEST_DIRS LIST_DIRECTORIES true ${CMAKE_CURRENT_SOURCE_DIR}/*)
foreach(dir ${VIEWAUG_TEST_DIRS})
  if(NOT IS_DIRECTORY ${dir})
    continue()
  endif()
  file(GLOB test_sources CONFIGURE_DEPENDS ${dir}/*_test.cc)
  if(NOT test_sources)
    continue()
  endif()
  get_filename_component(name ${dir} NAME)
  file(GLOB helper_sources CONFIGURE_DEPENDS ${dir}/*_helpers.cc)
  add_executable(${name}_test ${test_sources} ${helper_sources})
  target_link_libraries(${name}_test PRIVATE viewaug_testing viewaug_cli viewaug_experiment viewaug_pipeline
                        viewaug_manifest viewaug_augment viewaug_detectors viewaug_eval viewaug_datasets viewaug_core GTest::gtest GTest::gtest_main
                        dlib::dlib)
  target_compile_definitions(${name}_test PRIVATE
      VIEWAUG_TEST_DATA="${VIEWAUG_TEST_DATA}" VIEWAUG_SHARED_DIR="${VIEWAUG_SHARED_DIR}"
      VIEWAUG_BINARY="$<TARGET_FILE:viewaug>")
  add_dependencies(${name}_test viewaug)
  gtest_discover_tests(${name}_test DISCOVERY_TIMEOUT 60 PROPERTIES TIMEOUT 900)
  if(VIEWAUG_PCH)  # the test programs share one precompiled header (same flags)
    if(NOT VIEWAUG_TEST_PCH_OWNER)
      target_precompile_headers(${name}_test PRIVATE ${CMAKE_SOURCE_DIR}/cmake/pch_test.h)
      set(VIEWAUG_TEST_PCH_OWNER ${name}_test)
    else()
      target_precompile_headers(${name}_test REUSE_FROM ${VIEWAUG_TEST_PCH_OWNER})
    endif()
  endif()
endforeach()
