list(APPEND CORRODE_ENGINE_TESTS
  engine/model/sdf_test.cpp
  engine/model/density_test.cpp
  engine/model/obj_import_test.cpp
)
