# Benchmarks (Google Benchmark), one executable; OpenVDB is linked for side-by-side comparisons.
find_package(benchmark REQUIRED)
list(APPEND CMAKE_MODULE_PATH /usr/lib/x86_64-linux-gnu/cmake/OpenVDB)
find_package(OpenVDB REQUIRED)
find_package(Eigen3 3.3 REQUIRED NO_MODULE)  # the pressure solve's peer (fluid_pressure_bench.cpp)
add_executable(corrode_bench
  bench_main.cpp
  bench_shapes.h bench_shapes.cpp
  acid_bench.cpp
  wall_shots_bench.cpp
  levelset_bench.cpp
  split_bench.cpp
  openvdb_bench.cpp
  fluid_bench.cpp
  erosion_bench.cpp
  fluid_pressure_bench.cpp
  coupling_bench.cpp)
target_compile_options(corrode_bench PRIVATE ${CORRODE_WARNINGS})
target_link_libraries(corrode_bench PRIVATE corrode_engine benchmark::benchmark OpenVDB::openvdb
                      Eigen3::Eigen)

# The Step benchmark's work as a plain program: stage medians and a result hash for bitwise checks.
add_executable(corrode_step_probe step_probe.cpp bench_shapes.h bench_shapes.cpp)
target_compile_options(corrode_step_probe PRIVATE ${CORRODE_WARNINGS})
target_link_libraries(corrode_step_probe PRIVATE corrode_engine)
