list(APPEND CORRODE_ENGINE_TESTS
  engine/levelset/level_set_test_util.h
  engine/levelset/level_set_fill_test.cpp
  engine/levelset/advect_test.cpp
  engine/levelset/extend_speed_test.cpp
  engine/levelset/reinit_test.cpp
  engine/levelset/diagnostics_test.cpp
)
