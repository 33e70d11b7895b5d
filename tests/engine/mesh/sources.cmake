list(APPEND CORRODE_ENGINE_TESTS engine/mesh/tri_mesh_test.cpp)
