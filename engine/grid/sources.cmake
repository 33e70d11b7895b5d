list(APPEND CORRODE_ENGINE_SOURCES
  grid/grid3.h
  grid/transform.h
  grid/bricks.h grid/bricks.cpp
  grid/row_bits.h
  grid/storage_pool.h grid/storage_pool.cpp)
