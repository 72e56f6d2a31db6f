# libFuzzer targets for the four input parsers, built with clang into their own build folder
# by tests/fuzz/run.sh (not part of the main build: it needs clang and its sanitizer runtimes).
cmake_minimum_required(VERSION 3.25)
project(spreadsense_fuzz LANGUAGES CXX)
set(CMAKE_CXX_STANDARD 20)
set(CMAKE_CXX_STANDARD_REQUIRED ON)
if(NOT CMAKE_CXX_COMPILER_ID STREQUAL "Clang")
  message(FATAL_ERROR "the fuzz targets need clang (libFuzzer): -DCMAKE_CXX_COMPILER=clang++")
endif()
get_filename_component(SS_ROOT ${CMAKE_CURRENT_SOURCE_DIR}/../.. ABSOLUTE)
find_package(OpenMP REQUIRED)
find_package(nlohmann_json 3 REQUIRED)
find_package(Eigen3 3.3 REQUIRED NO_MODULE)

# The parsers, instrumented (coverage for libFuzzer, ASan, UBSan) at -O1; what they link but
# never run while parsing (the DEM kernel, generation, analysis) plain, so the build stays short.
set(SS_FUZZ_FLAGS -O1 -g -fno-omit-frame-pointer -fsanitize=fuzzer-no-link,address,undefined
                  -fno-sanitize-recover=undefined)
# The parsers: the engine's top-level files (CLI, scene, input checks, material, generation)
# with its readers and writers, every scene, the shared layer and worker protocol; the campaign
# and calibration parsers with the design registry they read.
file(GLOB SS_FUZZ_PARSER_SOURCES CONFIGURE_DEPENDS
     ${SS_ROOT}/engine/*.cpp ${SS_ROOT}/engine/io/*.cpp ${SS_ROOT}/engine/util/*.cpp
     ${SS_ROOT}/engine/worker/*.cpp ${SS_ROOT}/orchestrator/designs/*.cpp)
list(APPEND SS_FUZZ_PARSER_SOURCES
     ${SS_ROOT}/orchestrator/campaign/campaign_spec.cpp
     ${SS_ROOT}/orchestrator/calibration/calibration_spec.cpp)
file(GLOB_RECURSE SS_FUZZ_SCENES CONFIGURE_DEPENDS ${SS_ROOT}/engine/scenes/*.cpp)
# Linked, never run while parsing: the DEM kernel, the analysis and the sensitivity analysers
# the design registry's entries call.
file(GLOB SS_FUZZ_SUPPORT_SOURCES CONFIGURE_DEPENDS ${SS_ROOT}/engine/analysis/*.cpp
     ${SS_ROOT}/engine/dem/*.cpp ${SS_ROOT}/orchestrator/sensitivity/*.cpp)

add_library(ss_fuzz_support STATIC ${SS_FUZZ_SUPPORT_SOURCES})
target_include_directories(ss_fuzz_support PUBLIC ${SS_ROOT})
target_compile_options(ss_fuzz_support PRIVATE -O1)
target_link_libraries(ss_fuzz_support PUBLIC OpenMP::OpenMP_CXX nlohmann_json::nlohmann_json Eigen3::Eigen)
target_precompile_headers(ss_fuzz_support PRIVATE <nlohmann/json.hpp> <vector> <string>)

add_library(ss_fuzz_parsers STATIC ${SS_FUZZ_PARSER_SOURCES} ${SS_FUZZ_SCENES})
target_compile_options(ss_fuzz_parsers PUBLIC ${SS_FUZZ_FLAGS})
target_link_options(ss_fuzz_parsers PUBLIC -fsanitize=address,undefined)
target_link_libraries(ss_fuzz_parsers PUBLIC ss_fuzz_support)
target_precompile_headers(ss_fuzz_parsers PRIVATE <nlohmann/json.hpp> <vector> <string>)

foreach(target campaign_spec scene calibration_spec lammps_data)
  add_executable(fuzz_${target} fuzz_${target}.cpp)
  target_link_libraries(fuzz_${target} PRIVATE ss_fuzz_parsers)
  target_link_options(fuzz_${target} PRIVATE -fsanitize=fuzzer)
endforeach()
