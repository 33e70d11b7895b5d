# fluid tests: solver
list(APPEND CORRODE_ENGINE_TESTS engine/fluid/fluid_test.cpp)
