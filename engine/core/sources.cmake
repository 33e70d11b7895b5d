list(APPEND CORRODE_ENGINE_SOURCES
  core/assert.h core/assert.cpp
  core/parallel.h core/parallel.cpp
  core/memory.h core/memory.cpp
  core/file_check.h core/file_check.cpp
  core/profile.h
  core/math.h)
