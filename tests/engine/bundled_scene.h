#pragma once
// Test helper: a bundled scene (assets/scenes) loaded and built as `corrode run` does, with its
// scripted shots playing.
#include <string>
#include <vector>

#include "scene/scene_load.h"
#include "world.h"

namespace corrode {

// Empty string on success, else the error (the world is then unusable). `overrides` are
// `--set` style key.path=value strings.
inline std::string buildBundledScene(const std::string& name, SceneDef* def, World* world,
                                     const std::vector<std::string>& overrides = {}) {
    SceneLoadOptions load;
    load.overrides = overrides;
    return loadNamedScene(name, load, SceneBuildOptions{}, def, world);
}

}  // namespace corrode
