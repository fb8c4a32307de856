# Every find_package of the project lives here (Debian 12 packages; scripts/setup.sh installs them).
find_package(PkgConfig REQUIRED)
find_package(Threads REQUIRED)
find_package(OpenCV 4 REQUIRED COMPONENTS core imgproc imgcodecs photo)
find_package(embree 3 REQUIRED)                 # target: embree
find_package(OpenEXR 3 REQUIRED)                # target: OpenEXR::OpenEXR
find_package(TBB REQUIRED)                      # target: TBB::tbb
find_package(nlohmann_json 3.11 REQUIRED)       # target: nlohmann_json::nlohmann_json
find_package(assimp REQUIRED)                   # target: assimp::assimp
find_package(Eigen3 3.3 REQUIRED NO_MODULE)     # target: Eigen3::Eigen
find_package(CLI11 REQUIRED)                    # target: CLI11::CLI11
find_package(pugixml REQUIRED)                  # target: pugixml::pugixml
find_package(ZLIB REQUIRED)                     # target: ZLIB::ZLIB (palette PNG index masks)
find_package(libzip REQUIRED)                   # target: libzip::zip (needs zipcmp/zipmerge/ziptool installed)
pkg_check_modules(MATIO REQUIRED IMPORTED_TARGET matio)   # no CMake config on Debian
find_package(ZLIB REQUIRED)                     # target: ZLIB::ZLIB (checks .mat files matio reads leniently)
if(VIEWAUG_BUILD_TESTS)
  find_package(GTest REQUIRED)
endif()
if(VIEWAUG_BUILD_TESTS OR VIEWAUG_BUILD_BENCHMARKS)
  # dlib is the numerical reference for FHOG and the peer detector; only tests and benchmarks link it.
  find_package(dlib REQUIRED)
endif()
if(VIEWAUG_BUILD_BENCHMARKS)
  find_package(benchmark REQUIRED)
endif()

# viewaug_module(NAME DEPS...): one library per top-level folder, built from every .cc below
# CMAKE_CURRENT_SOURCE_DIR (a header-only folder becomes an INTERFACE library).
function(viewaug_module name)
  file(GLOB_RECURSE sources CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/*.cc)
  if(sources)
    add_library(${name} ${sources})
    target_include_directories(${name} PUBLIC ${VIEWAUG_INCLUDE_ROOT})
    target_link_libraries(${name} PUBLIC ${ARGN})
  else()
    add_library(${name} INTERFACE)
    target_include_directories(${name} INTERFACE ${VIEWAUG_INCLUDE_ROOT})
    target_link_libraries(${name} INTERFACE ${ARGN})
  endif()
endfunction()
