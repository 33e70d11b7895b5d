# libFuzzer harnesses (issue 28), built with -DCORRODE_FUZZ=ON and clang (scripts/test.sh
# --sanitize, scripts/fuzz.sh): the scene parser with --set overrides, the OBJ importer, the
# checkpoint loader, the replay reader. Seed corpora live in corpus/<name>/; anything a fuzzer
# finds becomes a regression test (tests/engine/scene/hostile_input_test.cpp) and its input a
# seed here. With the tests on, ctest replays the seeds (fuzz_seeds.<name>, label unit) and fuzzes
# each harness for CORRODE_FUZZ_SECONDS (fuzz.<name>, label fuzz); a finding fails the test and
# prints its reproducer (run_fuzzer.sh).
set(CORRODE_FUZZ_SECONDS 15 CACHE STRING "Seconds each fuzz.<name> ctest fuzzes its harness")
foreach(name scene obj checkpoint replay)
  add_executable(corrode_fuzz_${name} fuzz_${name}.cpp)
  target_compile_options(corrode_fuzz_${name} PRIVATE -fsanitize=fuzzer-no-link)
  target_link_options(corrode_fuzz_${name} PRIVATE -fsanitize=fuzzer)
  target_link_libraries(corrode_fuzz_${name} PRIVATE corrode_engine)
  add_test(NAME fuzz_seeds.${name}
           COMMAND ${CMAKE_CURRENT_SOURCE_DIR}/run_fuzzer.sh $<TARGET_FILE:corrode_fuzz_${name}>
                   ${CMAKE_CURRENT_SOURCE_DIR}/corpus/${name} ${CMAKE_CURRENT_BINARY_DIR}/seeds_${name} 0)
  set_tests_properties(fuzz_seeds.${name} PROPERTIES LABELS unit TIMEOUT 120)
  add_test(NAME fuzz.${name}
           COMMAND ${CMAKE_CURRENT_SOURCE_DIR}/run_fuzzer.sh $<TARGET_FILE:corrode_fuzz_${name}>
                   ${CMAKE_CURRENT_SOURCE_DIR}/corpus/${name} ${CMAKE_CURRENT_BINARY_DIR}/run_${name}
                   ${CORRODE_FUZZ_SECONDS})
  set_tests_properties(fuzz.${name} PROPERTIES LABELS fuzz TIMEOUT 300)
endforeach()
