# libFuzzer harnesses (issue 28), built with -DCORRODE_FUZZ=ON and clang (see scripts/fuzz.sh):
# the scene parser with --set overrides, the OBJ importer, the checkpoint loader, the replay
# reader. Seed corpora live in corpus/<name>/; anything a fuzzer finds becomes a regression test
# (tests/engine/scene/hostile_input_test.cpp) and its input a seed here.
foreach(name scene obj checkpoint replay)
  add_executable(corrode_fuzz_${name} fuzz_${name}.cpp)
  target_compile_options(corrode_fuzz_${name} PRIVATE -fsanitize=fuzzer,address,undefined)
  target_link_options(corrode_fuzz_${name} PRIVATE -fsanitize=fuzzer,address,undefined)
  target_link_libraries(corrode_fuzz_${name} PRIVATE corrode_engine)
endforeach()
