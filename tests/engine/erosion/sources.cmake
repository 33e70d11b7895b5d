list(APPEND CORRODE_ENGINE_TESTS
  engine/erosion/erosion_test.cpp
  engine/erosion/surface_speed_test.cpp
  engine/erosion/surface_move_test.cpp
  engine/erosion/critical_shear_test.cpp
  engine/erosion/sediment_transport_test.cpp
  engine/erosion/trilinear4_test.cpp
)
