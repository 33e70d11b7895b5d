find_package(benchmark REQUIRED)
add_executable(corrode_bench bench_main.cpp)
target_compile_options(corrode_bench PRIVATE ${CORRODE_WARNINGS})
target_link_libraries(corrode_bench PRIVATE corrode_engine benchmark::benchmark)
