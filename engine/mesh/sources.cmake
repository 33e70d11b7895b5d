list(APPEND CORRODE_ENGINE_SOURCES
  mesh/tri_mesh.h mesh/tri_mesh.cpp
  mesh/primitive_mesh.h mesh/primitive_mesh.cpp
  mesh/marching_cubes_table.h mesh/marching_cubes_table.cpp
  mesh/marching_cubes.h mesh/marching_cubes.cpp
  mesh/mesh_io.h mesh/mesh_io.cpp)
