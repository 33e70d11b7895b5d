list(APPEND CORRODE_ENGINE_SOURCES
  scene/builtin_scenes.h scene/builtin_scenes.cpp)
