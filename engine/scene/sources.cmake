# Scene files (JSON, parsed with the header-only nlohmann-json from /usr/include), the preset
# registry, loading a scene into a World, checkpoints and probes.
list(APPEND CORRODE_ENGINE_SOURCES
  scene/scene_def.h
  scene/scene_json.h scene/scene_json.cpp
  scene/scene_registry.h scene/scene_registry.cpp
  scene/scene_load.h scene/scene_load.cpp
  scene/checkpoint.h scene/checkpoint.cpp
  scene/probe.h scene/probe.cpp)
