list(APPEND CORRODE_ENGINE_TESTS engine/grid/grid3_test.cpp engine/grid/storage_pool_test.cpp
     engine/grid/transform_test.cpp engine/grid/row_bits_test.cpp)
