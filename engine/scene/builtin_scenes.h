#pragma once
// Scenes built in code, shared by the app, the headless runner, the tests and the benchmarks.

#include <string>
#include <vector>

#include "world.h"

namespace corrode {

struct SceneInfo {
    std::string name;
    std::string description;  // one line
};

const std::vector<SceneInfo>& builtinScenes();
// Fills `world` with the named scene. Returns false (world untouched) for an unknown name.
bool buildScene(const std::string& name, World* world);

}  // namespace corrode
