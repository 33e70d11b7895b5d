list(APPEND CORRODE_ENGINE_SOURCES
  shoot/projectiles.h shoot/projectiles.cpp
  shoot/replay.h shoot/replay.cpp
  shoot/aim.h shoot/aim.cpp)
