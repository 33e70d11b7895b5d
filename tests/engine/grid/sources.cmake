list(APPEND CORRODE_ENGINE_TESTS engine/grid/grid3_test.cpp)
