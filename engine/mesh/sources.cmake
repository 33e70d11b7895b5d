list(APPEND CORRODE_ENGINE_SOURCES
  mesh/tri_mesh.h mesh/tri_mesh.cpp
  mesh/primitive_mesh.h mesh/primitive_mesh.cpp)
