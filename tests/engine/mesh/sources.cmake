list(APPEND CORRODE_ENGINE_TESTS
  engine/mesh/tri_mesh_test.cpp
  engine/mesh/mesh_test_fields.h
  engine/mesh/marching_cubes_test.cpp
  engine/mesh/mesh_io_test.cpp)
