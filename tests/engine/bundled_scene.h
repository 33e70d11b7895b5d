#pragma once
// Test helper: a bundled scene (assets/scenes) loaded and built as `corrode run` does, with its
// scripted shots playing.
#include <string>
#include <vector>

#include "scene/scene_build.h"
#include "scene/scene_json.h"
#include "scene/scene_registry.h"
#include "world.h"

namespace corrode {

// Empty string on success, else the error (the world is then unusable). `overrides` are
// `--set` style key.path=value strings.
inline std::string buildBundledScene(const std::string& name, SceneDef* def, World* world,
                                     const std::vector<std::string>& overrides = {}) {
    std::string path;
    std::string err = resolveScene(name, &path);
    SceneLoadOptions load;
    load.overrides = overrides;
    if (err.empty()) err = loadSceneFile(path, load, def);
    if (err.empty()) err = buildWorld(*def, world);
    if (err.empty()) world->playReplay(sceneShots(*def));
    return err;
}

}  // namespace corrode
