list(APPEND CORRODE_ENGINE_SOURCES
  levelset/level_set.h
)
