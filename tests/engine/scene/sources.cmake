list(APPEND CORRODE_ENGINE_TESTS
  engine/scene/scene_json_test.cpp
  engine/scene/checkpoint_test.cpp
  engine/scene/probe_test.cpp
  engine/scene/preset_test.cpp
  engine/scene/scene_load_test.cpp
  engine/scene/default_scene_test.cpp
  engine/scene/hostile_input_test.cpp
)
