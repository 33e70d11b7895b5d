#pragma once
// SceneDef -> World. The second phase of loading (the first is scene_json.h): everything in the
// definition has been validated, so what can still fail here is what needs the grids (a dynamic
// solid with no cell inside at its resolution, an OBJ file changed since it was checked).

#include <string>

#include "scene/scene_def.h"
#include "shoot/replay.h"
#include "world.h"

namespace corrode {

// Copies the scene's world-level values (gravity, solver settings, camera, acid baths) into
// *world; no bodies.
void applySceneSettings(const SceneDef& scene, World* world);

// Builds the scene into a fresh World and moves it into *world on success (returns ""); on
// failure returns the message and leaves *world untouched.
//
// SDF solids go through World::addBody. OBJ solids are built here (loadObj, the scale applied to
// the vertices, meshToLevelSet, fillDensity, measures) and added with World::addBuiltBody,
// because BodyDef has no mesh scale and addBody cannot scale a mesh.
std::string buildWorld(const SceneDef& scene, World* world);

// The scene's scripted shots (acid sources of type "shot") as a replay, in time order, for
// World::playReplay: a shot fires on the first step whose middle is past its time, from
// `position` along `velocity` at |velocity| m/s, with `radius` and `moles` of acid. (Baths go to
// World::baths in applySceneSettings; pours are kept in SceneDef::acid only.) Call
// playReplay on the world that will run: World keeps a pointer to its own copy, so move the
// world first, then play.
Replay sceneShots(const SceneDef& scene);

// Loads a scene file (scene_json.h, no overrides) and builds it: for tests, benchmarks and the
// Scene panel. Returns "" or the message.
std::string loadAndBuildScene(const std::string& path, World* world, SceneDef* def = nullptr);

}  // namespace corrode
