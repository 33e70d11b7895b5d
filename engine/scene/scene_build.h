#pragma once
// SceneDef -> World. The second phase of loading (the first is scene_json.h): everything in the
// definition has been validated, so what can still fail here is what needs the grids (a dynamic
// solid with no cell inside at its resolution, an OBJ file changed since it was checked).

#include <string>

#include "scene/scene_def.h"
#include "shoot/replay.h"
#include "world.h"

namespace corrode {

// Copies the scene's world-level values (gravity, solver settings, camera, and the baths and
// pours as WorldSettings::sources) into *world; no bodies.
void applySceneSettings(const SceneDef& scene, World* world);

// The scene's baths and pours (acid sources of type "bath" and "pour"), in file order.
AcidSources sceneAcidSources(const SceneDef& scene);

// Builds the scene into a fresh World and moves it into *world on success (returns ""); on
// failure returns the message and leaves *world untouched.
//
// SDF solids go through World::addBody. OBJ solids are built here (loadObj, the scale applied to
// the vertices, meshToLevelSet, fillDensity, measures) and added with World::addBuiltBody,
// because BodyDef has no mesh scale and addBody cannot scale a mesh.
std::string buildWorld(const SceneDef& scene, World* world);

// The scene's scripted shots (acid sources of type "shot") as a replay, in time order, for
// World::playReplay: a shot fires on the first step whose middle is past its time, from
// `position` along `velocity` at |velocity| m/s, with `radius` and `moles` of acid. (Baths and
// pours go to WorldSettings::sources, applySceneSettings.) World keeps its own copy of the
// replay and only an index into it, so the world may be moved after playReplay.
Replay sceneShots(const SceneDef& scene);

// How a frame of 1/fps seconds is stepped: `steps` World::step calls of `dt` each, the fewest
// whose length is at most the scene's time_step (stepsPerFrame), so frames stay exact in time.
// `corrode run` and `corrode play` step a scene this way. fps <= 0: the scene's own fps.
struct FrameSteps {
    int steps = 1;
    float dt = 1.0f / 60.0f;  // s
};
FrameSteps frameSteps(const SceneDef& scene, double fps = 0.0);

// Loads a scene file (scene_json.h, no overrides), builds it and plays its scripted shots: for
// tests, benchmarks and the Scene panel. Returns "" or the message.
std::string loadAndBuildScene(const std::string& path, World* world, SceneDef* def = nullptr);

}  // namespace corrode
