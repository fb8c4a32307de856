cmake_minimum_required(VERSION 3.25)
project(viewaug VERSION 0.1.0 LANGUAGES CXX)

option(VIEWAUG_BUILD_TESTS "Build the GoogleTest suite (registered with ctest)" ON)
option(VIEWAUG_BUILD_BENCHMARKS "Build the Google Benchmark programs" ON)
option(VIEWAUG_SANITIZE "Build with -fsanitize=address,undefined" OFF)
option(VIEWAUG_TSAN "Build with -fsanitize=thread (scripts/test.sh --tsan)" OFF)
# UBSan checks left out of a VIEWAUG_SANITIZE build (a -fno-sanitize= list, e.g. "alignment,null").
# CI's sanitized pass leaves out these two: they instrument every pointer access and took a test
# file's sanitized compile from 11 to 19 s; ASan still reports a null dereference (as a SEGV).
set(VIEWAUG_UBSAN_EXCLUDE "" CACHE STRING "UBSan checks not compiled in (-fno-sanitize=LIST)")

set(CMAKE_CXX_STANDARD 20)
set(CMAKE_CXX_STANDARD_REQUIRED ON)
set(CMAKE_CXX_EXTENSIONS OFF)
set(CMAKE_EXPORT_COMPILE_COMMANDS ON)
if(NOT CMAKE_BUILD_TYPE AND NOT CMAKE_CONFIGURATION_TYPES)
  set(CMAKE_BUILD_TYPE RelWithDebInfo CACHE STRING "Build type" FORCE)
endif()
# Precompiled headers (cmake/pch.h, cmake/pch_test.h): about 40% off a cold build, which is what
# CI waits for (.ci/run turns them on). Off by default: with them ccache would need its PCH
# sloppiness settings, and a warm ccache is faster for everyday rebuilds.
option(VIEWAUG_PCH "Precompile the heavy third-party headers (for cold builds; disables ccache)" OFF)
find_program(CCACHE_PROGRAM ccache)
if(CCACHE_PROGRAM AND NOT VIEWAUG_PCH)
  set(CMAKE_CXX_COMPILER_LAUNCHER ${CCACHE_PROGRAM})
endif()

add_compile_options(-Wall -Wextra -Wno-unused-parameter)
# Release code paths are hot (renders, FHOG, convolutions, synthesis): let the compiler vectorise.
# x86-64-v3 = AVX2 + FMA, which every machine of this project's kind has; set VIEWAUG_MARCH to
# build for another target (results stay deterministic for a given build, whatever the threads).
set(VIEWAUG_MARCH "x86-64-v3" CACHE STRING "Value of -march (e.g. x86-64-v2, native)")
add_compile_options($<$<NOT:$<CONFIG:Debug>>:-O3> -march=${VIEWAUG_MARCH})
if(VIEWAUG_SANITIZE)
  # -O1 -g1 (after the -O3 above and the build type's -g, so they win): ASan's recommended
  # optimisation level, and line tables only, which is all its reports use; both cut the
  # compile and link time of the sanitized build, which is what CI waits for.
  add_compile_options(-fsanitize=address,undefined -fno-omit-frame-pointer -O1 -g1)
  add_link_options(-fsanitize=address,undefined)
  if(VIEWAUG_UBSAN_EXCLUDE)
    add_compile_options(-fno-sanitize=${VIEWAUG_UBSAN_EXCLUDE})
  endif()
endif()
if(VIEWAUG_TSAN)
  if(VIEWAUG_SANITIZE)
    message(FATAL_ERROR "VIEWAUG_TSAN and VIEWAUG_SANITIZE cannot be combined")
  endif()
  # As for ASan: -O1 -g1 after the -O3 above. Debian's TBB and OpenCV are not instrumented:
  # scripts/tsan.supp lists what that makes TSan report inside them.
  add_compile_options(-fsanitize=thread -fno-omit-frame-pointer -O1 -g1)
  add_link_options(-fsanitize=thread)
endif()

include(cmake/Dependencies.cmake)

# The source root is the include root: #include "core/camera.h".
set(VIEWAUG_INCLUDE_ROOT ${CMAKE_CURRENT_SOURCE_DIR})
# Where the schema and examples live at run time (tests and the CLI look here first).
add_compile_definitions(VIEWAUG_SOURCE_DIR="${CMAKE_CURRENT_SOURCE_DIR}")

add_subdirectory(core)
add_subdirectory(datasets_manifest)
add_subdirectory(detectors)
add_subdirectory(eval)
add_subdirectory(augment)
add_subdirectory(experiment)
add_subdirectory(apps/viewaug)

if(VIEWAUG_BUILD_TESTS)
  enable_testing()
  add_subdirectory(tests)
endif()
if(VIEWAUG_BUILD_BENCHMARKS)
  add_subdirectory(benchmarks)
endif()
if(VIEWAUG_PCH)
  # One precompiled header for the libraries and programs (built with viewaug_core, whose flags
  # they share), one with GoogleTest for the test programs (tests/CMakeLists.txt).
  target_precompile_headers(viewaug_core PRIVATE ${CMAKE_SOURCE_DIR}/cmake/pch.h)
  foreach(t viewaug_datasets viewaug_detectors viewaug_eval viewaug_augment viewaug_manifest viewaug_pipeline
            viewaug_experiment viewaug_cli viewaug ${VIEWAUG_BENCH_TARGETS})
    get_target_property(type ${t} TYPE)
    if(NOT type STREQUAL "INTERFACE_LIBRARY")
      target_precompile_headers(${t} REUSE_FROM viewaug_core)
    endif()
  endforeach()
endif()
# libFuzzer targets of the parsers (clang only; scripts/fuzz.sh builds and runs them).
option(VIEWAUG_BUILD_FUZZ "Build the libFuzzer targets in fuzz/ (needs CXX=clang++)" OFF)
if(VIEWAUG_BUILD_FUZZ)
  add_subdirectory(fuzz)
endif()
