# Benchmarks (Google Benchmark), one executable; OpenVDB is linked for side-by-side comparisons.
find_package(benchmark REQUIRED)
list(APPEND CMAKE_MODULE_PATH /usr/lib/x86_64-linux-gnu/cmake/OpenVDB)
find_package(OpenVDB REQUIRED)
find_package(Eigen3 3.3 REQUIRED NO_MODULE)  # the pressure solve's peer (fluid_pressure_bench.cpp)
# Compiled once for the benchmarks, the step probe and the OpenVDB agreement test (the OpenVDB
# pipelines are among the slowest files of the build).
add_library(corrode_bench_shapes STATIC bench_shapes.h bench_shapes.cpp)
target_compile_options(corrode_bench_shapes PRIVATE ${CORRODE_WARNINGS})
target_link_libraries(corrode_bench_shapes PUBLIC corrode_engine)
add_library(corrode_bench_pipelines STATIC levelset_pipelines.h levelset_pipelines.cpp)
target_compile_options(corrode_bench_pipelines PRIVATE ${CORRODE_WARNINGS})
target_link_libraries(corrode_bench_pipelines PUBLIC corrode_bench_shapes corrode_engine OpenVDB::openvdb)
add_executable(corrode_bench
  bench_main.cpp
  acid_bench.cpp
  wall_shots_bench.cpp
  levelset_bench.cpp
  split_bench.cpp
  openvdb_bench.cpp
  fluid_bench.cpp
  erosion_bench.cpp
  fluid_pressure_bench.cpp
  bubbles_bench.cpp
  rigid_bench.cpp
  coupling_bench.cpp)
target_compile_options(corrode_bench PRIVATE ${CORRODE_WARNINGS})
target_link_libraries(corrode_bench PRIVATE corrode_engine corrode_bench_shapes corrode_bench_pipelines
                      benchmark::benchmark OpenVDB::openvdb Eigen3::Eigen)

# The Step benchmark's work as a plain program: stage medians and a result hash for bitwise checks.
add_executable(corrode_step_probe step_probe.cpp)
target_compile_options(corrode_step_probe PRIVATE ${CORRODE_WARNINGS})
target_link_libraries(corrode_step_probe PRIVATE corrode_engine corrode_bench_shapes)

# The renderer's frame cost with shadows, full against simplified meshes (issue 27); needs the app's
# renderer library and an EGL context (Mesa llvmpipe runs it headless).
if(CORRODE_BUILD_APP)
  add_executable(corrode_render_bench render_bench.cpp)
  target_compile_options(corrode_render_bench PRIVATE ${CORRODE_WARNINGS})
  target_link_libraries(corrode_render_bench PRIVATE corrode_render benchmark::benchmark)
  # `corrode play`'s display copy, old against lean, on big fluid scenes (issue 27).
  add_executable(corrode_display_copy_bench display_copy_bench.cpp)
  target_compile_options(corrode_display_copy_bench PRIVATE ${CORRODE_WARNINGS})
  target_link_libraries(corrode_display_copy_bench PRIVATE corrode_render benchmark::benchmark)
endif()

# The two level-set pipelines agree and are accurate (issue 30): a unit test that needs OpenVDB.
if(CORRODE_BUILD_TESTS)
  find_package(GTest REQUIRED)
  include(GoogleTest)
  add_executable(corrode_vdb_agreement_test openvdb_agreement_test.cpp)
  target_compile_options(corrode_vdb_agreement_test PRIVATE ${CORRODE_WARNINGS})
  target_link_libraries(corrode_vdb_agreement_test PRIVATE corrode_engine corrode_bench_shapes
                        corrode_bench_pipelines OpenVDB::openvdb GTest::gtest_main)
  gtest_discover_tests(corrode_vdb_agreement_test PROPERTIES LABELS unit DISCOVERY_TIMEOUT 60)
endif()

# The wall preset's shots step by step: per-step stage times, metal removed, first split (issue 23).
add_executable(corrode_wall_probe wall_probe.cpp)
target_compile_options(corrode_wall_probe PRIVATE ${CORRODE_WARNINGS})
target_link_libraries(corrode_wall_probe PRIVATE corrode_engine)

# BM_RigidLattice's drop step by step: per-step rigid times and counts, a hash of the end state (issue 29).
add_executable(corrode_lattice_probe lattice_probe.cpp)
target_compile_options(corrode_lattice_probe PRIVATE ${CORRODE_WARNINGS})
target_link_libraries(corrode_lattice_probe PRIVATE corrode_engine)
# The sand castle with erosion on or off step by step: stage times, the ledger, a result hash;
# callgrind over a range of steps (issue 25).
add_executable(corrode_castle_probe castle_probe.cpp)
target_compile_options(corrode_castle_probe PRIVATE ${CORRODE_WARNINGS})
target_link_libraries(corrode_castle_probe PRIVATE corrode_engine)
# The lattice pile's sleep, step by step: why the awake bodies are awake (issue 29).
add_executable(corrode_sleep_probe sleep_probe.cpp)
target_compile_options(corrode_sleep_probe PRIVATE ${CORRODE_WARNINGS})
target_link_libraries(corrode_sleep_probe PRIVATE corrode_engine)
# The 10-box tower's drift (issue 29), with the solve time; callgrind counts only the steps.
add_executable(corrode_tower_probe tower_probe.cpp)
target_compile_options(corrode_tower_probe PRIVATE ${CORRODE_WARNINGS})
target_link_libraries(corrode_tower_probe PRIVATE corrode_engine)
