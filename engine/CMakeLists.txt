# The DEM library. Sources are globbed (every subfolder) so new modules need no CMake edits.
file(GLOB_RECURSE SS_ENGINE_SOURCES CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/*.cpp)
add_library(ss_engine STATIC ${SS_ENGINE_SOURCES})
target_include_directories(ss_engine PUBLIC ${PROJECT_SOURCE_DIR})
target_link_libraries(ss_engine PUBLIC OpenMP::OpenMP_CXX nlohmann_json::nlohmann_json
                      CLI11::CLI11)
# The kernels (engine/dem/: the contact batch, the pair and wall passes, the integrator and
# the per-particle loops) vectorise only when GCC may evaluate both sides of a select (see
# engine/dem/contact_batch.cpp); this changes no value, only which floating-point exception
# flags lanes that are discarded may raise. Every file of the folder gets it, so a kernel
# moved or added there keeps it.
file(GLOB_RECURSE SS_DEM_SOURCES CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/dem/*.cpp)
set_source_files_properties(${SS_DEM_SOURCES} PROPERTIES COMPILE_OPTIONS "-fno-trapping-math")
