list(APPEND CORRODE_ENGINE_TESTS engine/core/parallel_test.cpp)
