# The fuzz harnesses replayed on their seed corpora in the ordinary build (no libFuzzer, no
# clang): ctest fuzz_seeds.<name>, label unit. Included from tests/CMakeLists.txt.
foreach(name scene obj checkpoint replay)
  add_executable(corrode_fuzz_seeds_${name} ${CMAKE_CURRENT_LIST_DIR}/fuzz_${name}.cpp ${CMAKE_CURRENT_LIST_DIR}/seed_main.cpp)
  target_compile_options(corrode_fuzz_seeds_${name} PRIVATE ${CORRODE_WARNINGS})
  target_link_libraries(corrode_fuzz_seeds_${name} PRIVATE corrode_engine)
  add_test(NAME fuzz_seeds.${name} COMMAND corrode_fuzz_seeds_${name} ${CMAKE_CURRENT_LIST_DIR}/corpus/${name})
  set_tests_properties(fuzz_seeds.${name} PROPERTIES LABELS unit TIMEOUT 60)
endforeach()
