// Loading a scene into a World (issue 22): a scene file's scripted shots fire whichever way the
// scene is loaded.
#include <gtest/gtest.h>

#include <filesystem>
#include <fstream>
#include <unistd.h>

#include "scene/scene_build.h"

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

// loadAndBuildScene (tests, benchmarks, the Scene panel) fires the file's shots, as `corrode run`
// does: after 0.5 s both balls have been fired (0.75 mol) and have landed on the block.
TEST(SceneLoad, LoadAndBuildSceneFiresTheScriptedShots) {
    const std::string path = writeTemp("shots.json", kShotScene);
    World world;
    SceneDef def;
    ASSERT_EQ(loadAndBuildScene(path, &world, &def), "");
    ASSERT_EQ(world.bodies().size(), 1u);
    for (int s = 0; s < 30; ++s) world.step(1.0f / 60.0f);
    const WorldTotals t = world.totals();
    std::printf("acid fired %g mol, deposited %g mol (expected 0.75 and 0.75)\n", t.acidFired, t.acidDeposited);
    EXPECT_NEAR(t.acidFired, 0.75, 1e-6);
    EXPECT_NEAR(t.acidDeposited, 0.75, 1e-6);
    EXPECT_EQ(world.replay().shots.size(), 0u) << "scripted shots are played, not recorded as the player's";
}

}  // namespace
}  // namespace corrode
