#include "scene/builtin_scenes.h"

namespace corrode {

const std::vector<SceneInfo>& builtinScenes() {
    static const std::vector<SceneInfo> scenes = {
        {"showcase", "a metal torus and a block on the ground (default)"},
    };
    return scenes;
}

bool buildScene(const std::string& name, World* world) {
    if (name == "showcase") {
        BodyDef torus;
        torus.name = "torus";
        torus.shape = rotate(::corrode::torus(0.6f, 0.25f), glm::angleAxis(glm::radians(35.0f), Vec3(1, 0, 0)));
        torus.pose.translation = Vec3(0.0f, 0.75f, 0.0f);
        torus.resolution = 64;
        torus.density.base = 1738.0f;  // magnesium, kg/m^3
        torus.dynamic = true;
        world->addBody(torus);
        BodyDef block;
        block.name = "block";
        block.shape = roundBox(Vec3(0.35f, 0.2f, 0.25f), 0.04f);
        block.pose.translation = Vec3(-1.1f, 0.2f, -0.5f);
        block.resolution = 48;
        block.color = Vec3(0.6f, 0.45f, 0.35f);
        world->addBody(block);
        world->camera.eye = Vec3(2.2f, 1.8f, 2.6f);
        world->camera.target = Vec3(-0.2f, 0.5f, 0.0f);
        return true;
    }
    return false;
}

}  // namespace corrode
