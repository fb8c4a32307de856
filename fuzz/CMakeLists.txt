# libFuzzer targets for the parsers (issue 9). Needs clang (Debian clang + libclang-rt-14-dev):
#   CC=clang CXX=clang++ cmake -S . -B build-fuzz -DVIEWAUG_BUILD_FUZZ=ON -DVIEWAUG_SANITIZE=ON \
#       -DVIEWAUG_BUILD_TESTS=OFF -DVIEWAUG_BUILD_BENCHMARKS=OFF
# scripts/fuzz.sh does this and runs every target. Each target compiles only the sources of the
# parser it exercises (plus core/), instrumented for coverage, so the build stays small; the
# project's libraries are not needed.
if(NOT CMAKE_CXX_COMPILER_ID MATCHES "Clang")
  message(FATAL_ERROR "VIEWAUG_BUILD_FUZZ needs clang (CXX=clang++): libFuzzer is part of clang")
endif()
if(NOT VIEWAUG_SANITIZE)
  message(WARNING "VIEWAUG_BUILD_FUZZ without VIEWAUG_SANITIZE: memory errors will go unnoticed")
endif()

set(fuzz_flags -fsanitize=fuzzer-no-link -fno-omit-frame-pointer -g)
set(src ${CMAKE_SOURCE_DIR})

# fuzz_library(NAME SOURCES... LINK deps...): parser sources compiled with coverage.
function(fuzz_library name)
  cmake_parse_arguments(F "" "" "SOURCES;LINK" ${ARGN})
  add_library(${name} STATIC ${F_SOURCES})
  target_include_directories(${name} PUBLIC ${VIEWAUG_INCLUDE_ROOT})
  target_compile_options(${name} PRIVATE ${fuzz_flags})
  target_link_libraries(${name} PUBLIC ${F_LINK})
endfunction()

file(GLOB core_sources ${src}/core/*.cc)
fuzz_library(fuzz_core SOURCES ${core_sources}
             LINK Eigen3::Eigen opencv_core opencv_imgproc opencv_imgcodecs TBB::tbb
                  nlohmann_json::nlohmann_json Threads::Threads)
# The manifest maps JSON onto the options each module declares: their rules come along.
file(GLOB datasets_sources ${src}/datasets_manifest/*.cc ${src}/augment/*/*_options.cc
     ${src}/augment/render/render_settings.cc ${src}/detectors/dpm/detector_options.cc
     ${src}/eval/eval_options.cc)
fuzz_library(fuzz_datasets SOURCES ${datasets_sources} LINK fuzz_core pugixml::pugixml PkgConfig::MATIO ZLIB::ZLIB)
file(GLOB mesh_sources ${src}/augment/mesh/*.cc)
fuzz_library(fuzz_mesh SOURCES ${mesh_sources} LINK fuzz_core assimp::assimp libzip::zip)
fuzz_library(fuzz_exr SOURCES ${src}/augment/render/exr.cc ${src}/augment/render/gbuffer.cc
             LINK fuzz_core OpenEXR::OpenEXR)
fuzz_library(fuzz_dpm SOURCES ${src}/detectors/dpm/model.cc ${src}/detectors/features/fhog.cc LINK fuzz_core)
fuzz_library(fuzz_comp3 SOURCES ${src}/eval/comp3.cc LINK fuzz_core)

# One executable per fuzz/<target>_fuzz.cc; seed corpus in fuzz/corpus/<target>/.
function(fuzz_target name lib)
  add_executable(${name}_fuzz ${name}_fuzz.cc)
  target_compile_options(${name}_fuzz PRIVATE ${fuzz_flags})
  target_link_options(${name}_fuzz PRIVATE -fsanitize=fuzzer)
  target_link_libraries(${name}_fuzz PRIVATE ${lib})
endfunction()
fuzz_target(manifest fuzz_datasets)
fuzz_target(voc fuzz_datasets)
fuzz_target(rle fuzz_datasets)
fuzz_target(pascal3d fuzz_datasets)
fuzz_target(obj fuzz_mesh)
fuzz_target(off fuzz_mesh)
fuzz_target(sh3f fuzz_mesh)
fuzz_target(exr fuzz_exr)
fuzz_target(dpm_model fuzz_dpm)
fuzz_target(comp3 fuzz_comp3)
add_custom_target(fuzz DEPENDS manifest_fuzz voc_fuzz rle_fuzz pascal3d_fuzz obj_fuzz off_fuzz sh3f_fuzz exr_fuzz dpm_model_fuzz comp3_fuzz)
