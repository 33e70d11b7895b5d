list(APPEND CORRODE_ENGINE_SOURCES
  model/aabb.h
  model/sdf.h model/sdf.cpp
  model/build.h model/build.cpp
  model/density.h model/density.cpp
  model/obj_import.h model/obj_import.cpp
)
