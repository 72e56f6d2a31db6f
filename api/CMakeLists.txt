# The HTTP service (`spreadsense serve`) and the command-line entry point: one binary,
# `spreadsense`, with subcommands.
# Debian's cpp-httplib is split into a header and a shared library; its pkg-config flags also
# carry the feature macros (OpenSSL, zlib, brotli) that change the header's class layouts, so
# they must come from pkg-config, not be guessed.
find_package(PkgConfig REQUIRED)
pkg_check_modules(HTTPLIB REQUIRED IMPORTED_TARGET cpp-httplib)
find_package(Threads REQUIRED)

# Every source but the entry point, globbed (every subfolder) so new files need no CMake edits.
file(GLOB_RECURSE SS_API_SOURCES CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/*.cpp)
list(REMOVE_ITEM SS_API_SOURCES ${CMAKE_CURRENT_SOURCE_DIR}/main.cpp)
add_library(ss_api STATIC ${SS_API_SOURCES})
target_include_directories(ss_api PUBLIC ${PROJECT_SOURCE_DIR})
target_link_libraries(ss_api PUBLIC ss_orchestrator ss_db ss_engine
                      PRIVATE PkgConfig::HTTPLIB Threads::Threads)
target_compile_definitions(ss_api PRIVATE SS_WEB_STATIC_DIR="${PROJECT_SOURCE_DIR}/web_static"
                           SS_VERSION="${PROJECT_VERSION}")

add_executable(spreadsense main.cpp)
target_link_libraries(spreadsense PRIVATE ss_api ss_engine ss_orchestrator ss_db)
set_target_properties(spreadsense PROPERTIES RUNTIME_OUTPUT_DIRECTORY ${PROJECT_BINARY_DIR})
