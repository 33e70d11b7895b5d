// Checkpoints: a restored world continues exactly like the original; damaged files are refused
// with a message saying what is wrong. Also: results do not depend on the thread count.
#include <gtest/gtest.h>

#include <cstring>
#include <filesystem>
#include <fstream>

#include "core/parallel.h"
#include "scene/checkpoint.h"
#include "scene/scene_build.h"
#include "scene/scene_json.h"
#include "scene/scene_registry.h"

namespace corrode {
namespace {

namespace fs = std::filesystem;

struct ThreadGuard {
    int saved = threadCount();
    ~ThreadGuard() { setThreadCount(saved); }
};

bool contains(const std::string& s, const std::string& part) { return s.find(part) != std::string::npos; }
std::string tempPath(const std::string& name) { return (fs::path(::testing::TempDir()) / name).string(); }

// The showcase on coarse grids, with warm starting off: checkpoints cannot hold the rigid
// solver's warm-start impulses (scene/checkpoint.h), so this is the setting in which resume is
// exact while bodies touch.
SceneDef coarseShowcase(bool warmStarting) {
    std::string path;
    EXPECT_EQ(resolveScene("showcase", &path), "");
    SceneLoadOptions o;
    o.overrides = {"solids[0].resolution=24", "solids[1].resolution=16"};
    if (!warmStarting) o.overrides.push_back("rigid.warm_starting=false");
    SceneDef def;
    EXPECT_EQ(loadSceneFile(path, o, &def), "");
    return def;
}

// Every value the statistics report, bit for bit.
void expectSameState(const World& a, const World& b, const std::string& when) {
    ASSERT_EQ(a.bodies().size(), b.bodies().size()) << when;
    EXPECT_EQ(a.time(), b.time()) << when;
    EXPECT_EQ(a.stepCount(), b.stepCount()) << when;
    for (size_t i = 0; i < a.bodies().size(); ++i) {
        const Body& x = a.bodies()[i];
        const Body& y = b.bodies()[i];
        EXPECT_EQ(x.id, y.id) << when;
        EXPECT_EQ(x.name, y.name) << when;
        EXPECT_EQ(x.rigid.pose.translation, y.rigid.pose.translation) << when << " body " << i;
        EXPECT_EQ(x.rigid.pose.rotation, y.rigid.pose.rotation) << when << " body " << i;
        EXPECT_EQ(x.rigid.linearVelocity, y.rigid.linearVelocity) << when << " body " << i;
        EXPECT_EQ(x.rigid.angularVelocity, y.rigid.angularVelocity) << when << " body " << i;
        EXPECT_EQ(x.rigid.sleeping, y.rigid.sleeping) << when;
        EXPECT_EQ(x.mass.volume, y.mass.volume) << when;
        EXPECT_EQ(x.mass.mass, y.mass.mass) << when;
        EXPECT_EQ(x.levelSet.phi.data(), y.levelSet.phi.data()) << when;
        EXPECT_EQ(x.density.data(), y.density.data()) << when;
        EXPECT_EQ(x.chem.acid.data(), y.chem.acid.data()) << when;
        EXPECT_EQ(x.chem.temperature.data(), y.chem.temperature.data()) << when;
        EXPECT_EQ(x.mesh().positions.size(), y.mesh().positions.size()) << when;
        EXPECT_EQ(x.mesh().triangleCount(), y.mesh().triangleCount()) << when;
    }
    const WorldTotals ta = a.totals(), tb = b.totals();
    EXPECT_EQ(ta.solidMass, tb.solidMass) << when;
    EXPECT_EQ(ta.acid, tb.acid) << when;
    EXPECT_EQ(ta.heat, tb.heat) << when;
}

TEST(Checkpoint, ResumeMatchesAnUninterruptedRun) {
    const SceneDef def = coarseShowcase(false);
    const float dt = def.timeStep;
    World straight, first;
    ASSERT_EQ(buildWorld(def, &straight), "");
    ASSERT_EQ(buildWorld(def, &first), "");
    // 20 steps in: the torus is on the ground (contacts), 20 more after the restore.
    for (int s = 0; s < 20; ++s) {
        straight.step(dt);
        first.step(dt);
    }
    CheckpointMeta meta;
    meta.frame = 10;
    meta.fps = 30;
    meta.sceneName = def.name;
    meta.scenePath = def.path;
    meta.sceneJson = def.resolvedJson;
    const std::string path = tempPath("resume.ckpt");
    ASSERT_EQ(writeCheckpoint(path, meta, first), "");
    EXPECT_FALSE(fs::exists(path + ".tmp"));

    CheckpointMeta back;
    std::vector<Body> bodies;
    World::Clock clock;
    ASSERT_EQ(readCheckpoint(path, &back, &bodies, &clock), "");
    EXPECT_EQ(back.frame, 10);
    EXPECT_EQ(back.fps, 30.0);
    EXPECT_EQ(back.sceneName, "showcase");
    EXPECT_EQ(back.sceneJson, def.resolvedJson);
    // The scene travels in the checkpoint: parse it back (no OBJ needed) and restore.
    SceneDef again;
    SceneLoadOptions lo;
    lo.loadMeshes = false;
    ASSERT_EQ(parseSceneText(back.sceneJson, "checkpoint", "", back.sceneName, lo, &again), "");
    World resumed;
    applySceneSettings(again, &resumed);
    restoreCheckpoint(std::move(bodies), clock, &resumed);
    expectSameState(straight, resumed, "after restore");
    for (int s = 0; s < 20; ++s) {
        straight.step(dt);
        resumed.step(dt);
    }
    expectSameState(straight, resumed, "20 steps after restore");
}

TEST(Checkpoint, DamagedFilesAreRefused) {
    const SceneDef def = coarseShowcase(true);
    World world;
    ASSERT_EQ(buildWorld(def, &world), "");
    world.step(def.timeStep);
    CheckpointMeta meta;
    meta.sceneJson = def.resolvedJson;
    const std::string path = tempPath("good.ckpt");
    ASSERT_EQ(writeCheckpoint(path, meta, world), "");
    std::string bytes;
    {
        std::ifstream in(path, std::ios::binary);
        bytes.assign(std::istreambuf_iterator<char>(in), {});
    }
    auto tryRead = [&](const std::string& name, const std::string& data) {
        const std::string p = tempPath(name);
        std::ofstream(p, std::ios::binary) << data;
        CheckpointMeta m;
        m.frame = 77;
        std::vector<Body> b;
        World::Clock c;
        const std::string err = readCheckpoint(p, &m, &b, &c);
        EXPECT_EQ(m.frame, 77) << "untouched on failure";
        return err;
    };
    EXPECT_TRUE(contains(tryRead("magic.ckpt", "not a checkpoint at all, just text"), "bad magic header"));
    std::string v = bytes;
    v[8] = 9;  // version
    EXPECT_TRUE(contains(tryRead("version.ckpt", v), "format version 9"));
    EXPECT_TRUE(contains(tryRead("short.ckpt", bytes.substr(0, bytes.size() / 2)), "truncated or padded"));
    std::string flipped = bytes;
    flipped[bytes.size() / 2] ^= 0x40;
    const std::string err = tryRead("flipped.ckpt", flipped);
    EXPECT_TRUE(contains(err, "checksum mismatch") || contains(err, "flipped.ckpt")) << err;
    EXPECT_FALSE(err.empty());
    CheckpointMeta m;
    std::vector<Body> b;
    World::Clock c;
    EXPECT_TRUE(contains(readCheckpoint(tempPath("absent.ckpt"), &m, &b, &c), "no such file"));
}

// parallelFor is deterministic by design: the same scene gives the same state on 1 and 2
// threads, bit for bit.
TEST(Determinism, OneAndTwoThreadsGiveTheSameWorld) {
    ThreadGuard guard;
    const SceneDef def = coarseShowcase(true);
    World one, two;
    setThreadCount(1);
    ASSERT_EQ(buildWorld(def, &one), "");
    for (int s = 0; s < 30; ++s) one.step(def.timeStep);
    setThreadCount(2);
    ASSERT_EQ(buildWorld(def, &two), "");
    for (int s = 0; s < 30; ++s) two.step(def.timeStep);
    expectSameState(one, two, "30 steps");
}

}  // namespace
}  // namespace corrode
