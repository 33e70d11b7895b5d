// Loading a scene into a World (issue 22): a scene file's scripted shots fire whichever way the
// scene is loaded.
#include <gtest/gtest.h>

#include <filesystem>
#include <fstream>
#include <unistd.h>
#include <vector>

#include "scene/scene_load.h"

namespace corrode {
namespace {

namespace fs = std::filesystem;

std::string writeTemp(const std::string& name, const std::string& text) {
    const fs::path dir = fs::path(::testing::TempDir()) / ("corrode_scene_load_test_" + std::to_string(::getpid()));
    fs::create_directories(dir);
    const std::string path = (dir / name).string();
    std::ofstream(path) << text;
    return path;
}

// A static block with two shots fired straight down at it, 1 and 2 tenths of a second in.
const char* kShotScene = R"({
  "description": "a block and two shots",
  "solids": [ { "name": "block", "shape": { "type": "box", "half_extents": [0.2, 0.1, 0.2] },
                "position": [0, 0.1, 0], "resolution": 24 } ],
  "acid": [
    { "type": "shot", "time": 0.1, "position": [0, 1, 0], "velocity": [0, -10, 0], "moles": 0.5 },
    { "type": "shot", "time": 0.2, "position": [0, 1, 0], "velocity": [0, -10, 0], "moles": 0.25 }
  ] })";

// Loading a file (loadNamedScene: what the tests, the benchmarks, `corrode run` and the Scene
// panel use) fires the file's shots, as `corrode run` always did: after 0.5 s both balls have
// been fired (0.75 mol) and have landed on the block. (Before issue 22 one of the five copies
// of the loading code, scene_build.cpp's loadAndBuildScene, fired none.)
TEST(SceneLoad, LoadingASceneFileFiresTheScriptedShots) {
    const std::string path = writeTemp("shots.json", kShotScene);
    World world;
    SceneDef def;
    ASSERT_EQ(loadNamedScene(path, SceneLoadOptions{}, SceneBuildOptions{}, &def, &world), "");
    ASSERT_EQ(world.bodies().size(), 1u);
    for (int s = 0; s < 30; ++s) world.step(1.0f / 60.0f);
    const WorldTotals t = world.totals();
    std::printf("acid fired %g mol, deposited %g mol (expected 0.75 and 0.75)\n", t.acidFired, t.acidDeposited);
    EXPECT_NEAR(t.acidFired, 0.75, 1e-6);
    EXPECT_NEAR(t.acidDeposited, 0.75, 1e-6);
    EXPECT_EQ(world.replay().shots.size(), 0u) << "scripted shots are played, not recorded as the player's";
}

// The options: the scene's shots can be left out (a benchmark fires its own), and more shots
// (corrode run --replay) play with them in time order.
TEST(SceneLoad, ShotOptions) {
    const std::string path = writeTemp("shots.json", kShotScene);
    SceneDef def;
    SceneBuildOptions none;
    none.playShots = false;
    World quiet;
    ASSERT_EQ(loadNamedScene(path, SceneLoadOptions{}, none, &def, &quiet), "");
    for (int s = 0; s < 30; ++s) quiet.step(1.0f / 60.0f);
    EXPECT_EQ(quiet.totals().acidFired, 0.0);

    SceneBuildOptions more;
    Shot extra;
    extra.time = 0.15;  // between the scene's two
    extra.origin = Vec3(0.1f, 1.0f, 0.0f);
    extra.direction = Vec3(0.0f, -1.0f, 0.0f);
    extra.params.speed = 10.0f;
    extra.params.acid = 0.125f;
    more.extraShots = {extra};
    World world;
    ASSERT_EQ(loadScene(def, &world, more), "");
    double fired = 0.0;
    std::vector<double> firedAt;
    for (int s = 0; s < 30; ++s) {
        world.step(1.0f / 60.0f);
        if (world.totals().acidFired > fired) firedAt.push_back(world.time());
        fired = world.totals().acidFired;
    }
    EXPECT_NEAR(fired, 0.875, 1e-6);
    ASSERT_EQ(firedAt.size(), 3u);
    EXPECT_LT(firedAt[0], firedAt[1]);
    EXPECT_LT(firedAt[1], firedAt[2]);
}

// frameSteps: a frame of 1/fps s in the fewest equal steps no longer than time_step.
TEST(SceneLoad, FrameSteps) {
    SceneDef def;
    def.fps = 30.0;
    def.timeStep = 1.0f / 60.0f;
    EXPECT_EQ(frameSteps(def).steps, 2);
    EXPECT_EQ(frameSteps(def).dt, float((1.0 / 30.0) / 2));
    def.timeStep = 0.004f;
    EXPECT_EQ(frameSteps(def, 50.0).steps, 5);
    EXPECT_EQ(frameSteps(def, 50.0).dt, float(0.02 / 5));
    EXPECT_EQ(frameSteps(def).steps, 9);  // ceil(33.3 ms / 4 ms)
}

}  // namespace
}  // namespace corrode
