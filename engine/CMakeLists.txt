# The DEM library. Sources are globbed (every subfolder) so new modules need no CMake edits.
file(GLOB_RECURSE SS_ENGINE_SOURCES CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/*.cpp)
add_library(ss_engine STATIC ${SS_ENGINE_SOURCES})
target_include_directories(ss_engine PUBLIC ${PROJECT_SOURCE_DIR})
target_link_libraries(ss_engine PUBLIC OpenMP::OpenMP_CXX nlohmann_json::nlohmann_json)
# The kernels (the contact batch, the integrator and the per-particle loops) vectorise only
# when GCC may evaluate both sides of a select (see engine/contact_batch.cpp); this changes
# no value, only which floating-point exception flags lanes that are discarded may raise.
set_source_files_properties(${CMAKE_CURRENT_SOURCE_DIR}/contact_batch.cpp
  ${CMAKE_CURRENT_SOURCE_DIR}/system.cpp PROPERTIES COMPILE_OPTIONS "-fno-trapping-math")
