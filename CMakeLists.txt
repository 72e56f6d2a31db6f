cmake_minimum_required(VERSION 3.25)
project(spreadsense VERSION 0.1.0 LANGUAGES CXX)

set(CMAKE_CXX_STANDARD 20)
set(CMAKE_CXX_STANDARD_REQUIRED ON)
set(CMAKE_CXX_EXTENSIONS OFF)
set(CMAKE_EXPORT_COMPILE_COMMANDS ON)
if(NOT CMAKE_BUILD_TYPE)
  set(CMAKE_BUILD_TYPE Release)
endif()

option(SS_WERROR "Treat warnings as errors" OFF)
option(SS_SANITIZE "Build with AddressSanitizer and UndefinedBehaviorSanitizer" OFF)
option(SS_BUILD_TESTS "Build the GoogleTest suites" ON)
option(SS_ENGINE_ONLY "Build only the engine and its tests (sanitizer job)" OFF)

add_compile_options(-Wall -Wextra -Wpedantic)
# No fused multiply-add contraction: the vectorised contact kernel (AVX2/AVX-512 clones,
# chosen at run time) must give the same bits as the SSE2 build on any x86-64 machine.
add_compile_options(-ffp-contract=off)
if(CMAKE_CXX_COMPILER_ID STREQUAL "GNU" AND CMAKE_CXX_COMPILER_VERSION VERSION_LESS 13)
  # GCC 12 at -O3 reports false -Wrestrict positives inside std::string (GCC bug 105329).
  add_compile_options(-Wno-restrict)
endif()
if(SS_WERROR)
  add_compile_options(-Werror)
endif()
if(SS_SANITIZE)
  add_compile_options(-fsanitize=address,undefined -fno-omit-frame-pointer -fno-sanitize-recover=undefined)
  add_link_options(-fsanitize=address,undefined)
endif()
if(CMAKE_BUILD_TYPE STREQUAL "Release")
  # Portable optimisation: no -march=native so results and binaries travel between machines.
  add_compile_options(-O3)
  # No caller reads errno from maths functions; this lets sqrt compile to one instruction.
  add_compile_options(-fno-math-errno)
endif()

find_package(OpenMP REQUIRED)
find_package(Eigen3 3.3 REQUIRED NO_MODULE)
find_package(nlohmann_json 3 REQUIRED)
# The command-line parser of every subcommand (engine/util/command_line.hpp); header-only.
find_package(CLI11 2.1 CONFIG QUIET)
if(NOT CLI11_FOUND)
  message(FATAL_ERROR "CLI11 (2.1 or newer) not found: install the Debian package libcli11-dev "
                      "(bash scripts/setup.sh installs everything spreadsense needs)")
endif()

add_subdirectory(engine)
if(NOT SS_ENGINE_ONLY)
  find_package(SQLite3 REQUIRED)
  find_package(NLopt REQUIRED)
  add_subdirectory(db)
  add_subdirectory(orchestrator)
  add_subdirectory(api)
endif()

if(SS_BUILD_TESTS)
  enable_testing()
  find_package(GTest REQUIRED)
  add_subdirectory(tests)
endif()
