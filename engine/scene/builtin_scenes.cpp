#include "scene/builtin_scenes.h"

#include "mesh/primitive_mesh.h"

namespace corrode {

const std::vector<SceneInfo>& builtinScenes() {
    static const std::vector<SceneInfo> scenes = {
        {"showcase", "a metal torus resting above the ground (default)"},
    };
    return scenes;
}

bool buildScene(const std::string& name, World* world) {
    if (name == "showcase") {
        Body torus;
        torus.name = "torus";
        torus.mesh = makeTorusMesh(0.6f, 0.25f, 96, 48);
        torus.pose.translation = Vec3(0.0f, 0.6f, 0.0f);
        torus.pose.rotation = glm::angleAxis(glm::radians(35.0f), Vec3(1, 0, 0));
        world->addBody(std::move(torus));
        world->camera.eye = Vec3(2.2f, 1.8f, 2.6f);
        world->camera.target = Vec3(0.0f, 0.45f, 0.0f);
        return true;
    }
    return false;
}

}  // namespace corrode
