# The command-line entry point: one binary, `spreadsense`, with subcommands.
add_executable(spreadsense main.cpp)
target_link_libraries(spreadsense PRIVATE ss_engine ss_orchestrator ss_db)
set_target_properties(spreadsense PROPERTIES RUNTIME_OUTPUT_DIRECTORY ${PROJECT_BINARY_DIR})
