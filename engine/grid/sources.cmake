list(APPEND CORRODE_ENGINE_SOURCES
  grid/grid3.h grid/grid3.cpp
  grid/transform.h
  grid/bricks.h grid/bricks.cpp)
