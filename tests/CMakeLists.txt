include(GoogleTest)
# One test binary per module folder; files are globbed so suites need no CMake edits.
file(GLOB_RECURSE SS_ENGINE_TESTS CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/engine/*.cpp)
add_executable(engine_tests ${SS_ENGINE_TESTS})
target_link_libraries(engine_tests PRIVATE ss_engine GTest::gtest_main)
target_compile_definitions(engine_tests PRIVATE SS_SOURCE_DIR="${PROJECT_SOURCE_DIR}")
gtest_discover_tests(engine_tests DISCOVERY_TIMEOUT 60 PROPERTIES TIMEOUT 600)

if(NOT SS_ENGINE_ONLY)
  foreach(suite orchestrator db api)
    file(GLOB_RECURSE SS_SUITE_TESTS CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/${suite}/*.cpp)
    if(SS_SUITE_TESTS)
      add_executable(${suite}_tests ${SS_SUITE_TESTS})
      target_link_libraries(${suite}_tests PRIVATE ss_orchestrator ss_db ss_engine GTest::gtest_main)
      if(suite STREQUAL "api")
        # The API's own unit tests (the rest of the suite talks to a server process).
        target_link_libraries(${suite}_tests PRIVATE ss_api)
      endif()
      target_compile_definitions(${suite}_tests PRIVATE SS_SOURCE_DIR="${PROJECT_SOURCE_DIR}"
                                 SS_BINARY="$<TARGET_FILE:spreadsense>")
      add_dependencies(${suite}_tests spreadsense)
      gtest_discover_tests(${suite}_tests DISCOVERY_TIMEOUT 60 PROPERTIES TIMEOUT 900)
    endif()
  endforeach()
endif()

# The dashboard in headless chromium (tests/browser/run.sh); scripts/setup.sh installs chromium,
# node and the npm packages, so it always runs.
if(NOT SS_ENGINE_ONLY AND EXISTS ${CMAKE_CURRENT_SOURCE_DIR}/browser/run.sh)
  add_test(NAME browser_dashboard
           COMMAND ${CMAKE_CURRENT_SOURCE_DIR}/browser/run.sh $<TARGET_FILE:spreadsense>
                   ${PROJECT_BINARY_DIR}/screenshots)
  set_tests_properties(browser_dashboard PROPERTIES TIMEOUT 600)
endif()

if(NOT SS_ENGINE_ONLY)
  # The peer benchmark's pipeline, at toy size (no timing assertions): pour, data file, our
  # runs, and LAMMPS/LIGGGHTS runs where those are installed (experiments/bench/run.sh installs them).
  add_test(NAME bench_smoke COMMAND bash ${PROJECT_SOURCE_DIR}/experiments/bench/smoke.sh)
  set_tests_properties(bench_smoke PROPERTIES TIMEOUT 600
    ENVIRONMENT "SPREADSENSE_NO_BUILD=1;SPREADSENSE_BUILD_DIR=${PROJECT_BINARY_DIR}")

  # The reference OAT design at smoke fidelity, end to end on local workers (about a minute).
  add_test(NAME campaign_smoke COMMAND bash ${PROJECT_SOURCE_DIR}/tests/campaign_smoke.sh $<TARGET_FILE:spreadsense>)
  set_tests_properties(campaign_smoke PROPERTIES TIMEOUT 900)

  # The fidelity study's pipeline on a tiny scene (to keep it working, not to time it).
  if(EXISTS ${PROJECT_SOURCE_DIR}/experiments/accuracy/run.sh)
    add_test(NAME accuracy_study_small
             COMMAND bash ${PROJECT_SOURCE_DIR}/experiments/accuracy/run.sh --small
                     --build ${PROJECT_BINARY_DIR})
    set_tests_properties(accuracy_study_small PROPERTIES TIMEOUT 1200)
  endif()

  # The Slurm executor against a real single-node Slurm on localhost (munge, slurmctld, slurmd
  # from Debian; scripts/setup.sh installs them): about a minute. Needs root; skipped otherwise.
  add_test(NAME slurm_cluster COMMAND bash ${PROJECT_SOURCE_DIR}/tests/slurm/run.sh ${PROJECT_BINARY_DIR})
  set_tests_properties(slurm_cluster PROPERTIES TIMEOUT 600 SKIP_RETURN_CODE 77)
endif()

# The reliability suite's short version (tests/reliability/ and tests/fuzz/; README
# "Reliability and security"): fault injection on a running service, the security checks, and
# each input parser fuzzed for 15 s (built with clang into build/fuzz).
if(NOT SS_ENGINE_ONLY AND EXISTS ${CMAKE_CURRENT_SOURCE_DIR}/reliability/run.sh)
  add_test(NAME reliability_faults
           COMMAND bash ${CMAKE_CURRENT_SOURCE_DIR}/reliability/run.sh ${PROJECT_BINARY_DIR} --short)
  set_tests_properties(reliability_faults PROPERTIES TIMEOUT 600)
  add_test(NAME reliability_security
           COMMAND bash ${CMAKE_CURRENT_SOURCE_DIR}/reliability/security.sh ${PROJECT_BINARY_DIR} --short)
  set_tests_properties(reliability_security PROPERTIES TIMEOUT 300)
  # --short: fails on errors under load only; its latency and slowdown figures are printed, not
  # asserted (the full run, tests/reliability/load.sh BUILD, asserts them).
  add_test(NAME reliability_load
           COMMAND bash ${CMAKE_CURRENT_SOURCE_DIR}/reliability/load.sh ${PROJECT_BINARY_DIR} --short)
  set_tests_properties(reliability_load PROPERTIES TIMEOUT 600)
endif()
if(NOT SS_ENGINE_ONLY AND EXISTS ${CMAKE_CURRENT_SOURCE_DIR}/fuzz/run.sh)
  add_test(NAME fuzz_parsers
           COMMAND bash ${CMAKE_CURRENT_SOURCE_DIR}/fuzz/run.sh 15 ${PROJECT_BINARY_DIR}/fuzz)
  set_tests_properties(fuzz_parsers PROPERTIES TIMEOUT 900)
endif()

# The command line's refusals, help texts and exit codes (tests/cli/messages.sh).
if(NOT SS_ENGINE_ONLY)
  add_test(NAME cli_messages COMMAND bash ${CMAKE_CURRENT_SOURCE_DIR}/cli/messages.sh $<TARGET_FILE:spreadsense>)
  set_tests_properties(cli_messages PROPERTIES TIMEOUT 120)
  # `sim --checkpoint` stopped (SIGTERM, SIGKILL, a damaged checkpoint) and resumed gives the
  # uninterrupted run's result and final state (tests/cli/checkpoint_resume.sh).
  add_test(NAME cli_checkpoint_resume COMMAND bash ${CMAKE_CURRENT_SOURCE_DIR}/cli/checkpoint_resume.sh $<TARGET_FILE:spreadsense>)
  set_tests_properties(cli_checkpoint_resume PROPERTIES TIMEOUT 600)
endif()

# The code's shape: file and function sizes, a comment at the top of every file.
find_package(Python3 COMPONENTS Interpreter QUIET)
if(Python3_FOUND)
  add_test(NAME code_shape COMMAND ${Python3_EXECUTABLE} ${CMAKE_CURRENT_SOURCE_DIR}/style/code_shape.py ${PROJECT_SOURCE_DIR})
endif()

# The long tests start first, so that with `ctest -j2` the hundreds of short ones fill the other
# slot instead of two long ones ending the run alone (a fresh clone has no CTest cost data; COST
# is the order CTest uses then). Rough seconds on a quiet 2-core machine.
foreach(entry reliability_load:250 accuracy_study_small:210 fuzz_parsers:180
              browser_dashboard:170 campaign_smoke:110 slurm_cluster:60 reliability_faults:40
              cli_checkpoint_resume:25 reliability_security:20 bench_smoke:12)
  string(REPLACE ":" ";" pair ${entry})
  list(GET pair 0 name)
  list(GET pair 1 cost)
  if(TEST ${name})
    set_tests_properties(${name} PROPERTIES COST ${cost})
  endif()
endforeach()
