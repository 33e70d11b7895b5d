# fluid tests: pressure
list(APPEND CORRODE_ENGINE_TESTS engine/fluid/pressure_test.cpp)
