#pragma once
// Loading a scene into a World: the one place that turns a SceneDef into the World's settings,
// bodies and scripted shots. `corrode play`, `corrode run`, the Scene panel, the tests and the
// benchmarks all load scenes through loadScene (or loadNamedScene, which parses the file first).
// It is the second phase of loading (the first is scene_json.h): everything in the definition has
// been validated, so what can still fail here is what needs the grids (a dynamic solid with no
// cell inside at its resolution, an OBJ file changed since it was checked).

#include <string>
#include <vector>

#include "scene/scene_def.h"
#include "scene/scene_json.h"
#include "shoot/replay.h"
#include "world.h"

namespace corrode {

struct SceneBuildOptions {
    bool playShots = true;         // play the scene's scripted shots (acid sources of type
                                   // "shot"); false: the caller fires its own (benchmarks)
    std::vector<Shot> extraShots;  // more shots to play with them (`corrode run --replay`),
                                   // merged in time order (stable: the scene's first at a tie)
};

// Builds the scene into a fresh World and moves it into *world on success (returns ""); on
// failure returns the message and leaves *world untouched. In order: the scene's world-level
// values (applySceneSettings), its solids in file order (ids 0, 1, ...), then the shots
// (options), played through World::playReplay: a shot fires on the first step whose middle is
// past its time, from `position` along `velocity` at |velocity| m/s, with `radius` and `moles`
// of acid. Baths and pours go to WorldSettings::sources.
//
// SDF solids go through World::addBody. OBJ solids are built here (loadObj, the scale applied to
// the vertices, meshToLevelSet, fillDensity, measures) and added with World::addBuiltBody,
// because BodyDef has no mesh scale and addBody cannot scale a mesh.
std::string loadScene(const SceneDef& scene, World* world, const SceneBuildOptions& options = {});

// Resolves a bundled scene name or a scene file (scene_registry.h resolveScene), reads and
// validates it with `parse` (overrides, memory limit: scene_json.h) into *def and loads it
// (loadScene). Returns "" or the message; a failure to build is prefixed with the file's path.
// On failure *world is untouched (*def may hold the parsed scene when only the build failed).
std::string loadNamedScene(const std::string& nameOrPath, const SceneLoadOptions& parse,
                           const SceneBuildOptions& build, SceneDef* def, World* world);

// Copies the scene's world-level values (gravity, solver settings, camera, and the baths and
// pours as WorldSettings::sources) into *world; no bodies. For a world restored from a
// checkpoint (scene/checkpoint.h restoreCheckpoint), whose bodies and shots come from the file.
void applySceneSettings(const SceneDef& scene, World* world);
// Configures and builds the scene's fluid (nothing without a fluid section), after the bodies are
// in (the starting liquid volume counts only the liquid outside them); loadScene calls it last,
// and a resumed run between restoring the bodies and the state (restoreCheckpoint), whose fluid
// state then replaces the fresh one. Returns "" or what is wrong.
std::string applySceneFluid(const SceneDef& scene, World* world);

// How a frame of 1/fps seconds is stepped: `steps` World::step calls of `dt` each, the fewest
// whose length is at most the scene's time_step (stepsPerFrame), so frames stay exact in time.
// `corrode run` and `corrode play` step a scene this way. fps <= 0: the scene's own fps.
struct FrameSteps {
    int steps = 1;
    float dt = 1.0f / 60.0f;  // s
};
FrameSteps frameSteps(const SceneDef& scene, double fps = 0.0);

}  // namespace corrode
