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

// The showcase on coarse grids, with or without rigid warm starting (checkpoints hold the
// warm-start cache, so resume is exact either way).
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
    const SceneDef def = coarseShowcase(/*warmStarting=*/false);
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
    World::State state;
    ASSERT_EQ(readCheckpoint(path, &back, &bodies, &state), "");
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
    restoreCheckpoint(std::move(bodies), std::move(state), &resumed);
    expectSameState(straight, resumed, "after restore");
    for (int s = 0; s < 20; ++s) {
        straight.step(dt);
        resumed.step(dt);
    }
    expectSameState(straight, resumed, "20 steps after restore");
}

void expectSameWarmStart(const std::vector<RigidSolver::CachedImpulse>& a,
                         const std::vector<RigidSolver::CachedImpulse>& b, int step) {
    ASSERT_EQ(a.size(), b.size()) << step;
    for (size_t i = 0; i < a.size(); ++i) {
        EXPECT_EQ(a[i].a, b[i].a) << step;
        EXPECT_EQ(a[i].b, b[i].b) << step;
        EXPECT_EQ(a[i].localPointA, b[i].localPointA) << step;
        EXPECT_EQ(a[i].normalForce, b[i].normalForce) << step;
        EXPECT_EQ(a[i].tangentForce, b[i].tangentForce) << step;
    }
}

// Cuts the static block of the showcase in two (|x| < 10 cm of its middle, local: the coarse
// grid's cells are 12 cm wide) and tells the world, which splits it at its next step.
void cutBlock(World* w) {
    Body& b = w->bodies()[1];
    LevelSet& ls = b.levelSet;
    const GridShape& g = ls.shape();
    for (int k = 0; k < g.size.z; ++k)
        for (int j = 0; j < g.size.y; ++j)
            for (int i = 0; i < g.size.x; ++i) {
                const float x = std::abs(g.cellCenter(i, j, k).x);
                if (x < 0.1f) ls.phi.at(i, j, k) = std::max(ls.phi.at(i, j, k), 0.1f - x);
            }
    ls.bricks.setAll(BrickMask::Dirty);
    w->markShapeChanged(b.id);
}

Shot slowShot(const Vec3& origin, const Vec3& direction) {
    Shot s;
    s.origin = origin;
    s.direction = glm::normalize(direction);
    s.params.speed = 20.0f;
    s.params.radius = 0.04f;
    s.params.acid = 0.5f;
    return s;
}

// Everything World::step carries between steps, in one checkpoint: warm-started contacts (the
// torus resting on the ground), a ball in flight, a shot fired but not flown, a pending
// markShapeChanged() that splits the block at the next step, a replay half played, and the
// retired ledger of the body that split. The restored world continues bit for bit.
TEST(Checkpoint, FullStateResumesBitForBit) {
    const SceneDef def = coarseShowcase(/*warmStarting=*/true);
    const float dt = def.timeStep;
    World straight, first;
    ASSERT_EQ(buildWorld(def, &straight), "");
    ASSERT_EQ(buildWorld(def, &first), "");
    // Three shots at the block (~0.3 s of flight each): landed, in flight at the checkpoint
    // (step 60, t = 1 s), and still to fire.
    Replay replay;
    for (double t : {0.15, 0.9, 1.3}) {
        replay.shots.push_back(slowShot(Vec3(-1.3f - 0.05f * float(t), 0.3f, 6.0f), Vec3(0.0f, 0.08f, -1.0f)));
        replay.shots.back().time = t;
    }
    straight.playReplay(replay);
    first.playReplay(replay);
    for (int s = 0; s < 60; ++s) {
        if (s == 40) {  // the first split, and acid on the pieces
            cutBlock(&straight);
            cutBlock(&first);
        }
        straight.step(dt);
        first.step(dt);
    }
    // The checkpoint, with a shot fired just before and a second cut pending.
    const Shot extra = slowShot(Vec3(0.3f, 0.8f, 3.0f), Vec3(-0.1f, -0.2f, -1.0f));  // at the torus
    straight.fire(extra);
    first.fire(extra);
    cutBlock(&straight);
    cutBlock(&first);
    const World::State saved = first.saveState();
    ASSERT_FALSE(saved.warmStart.empty()) << "the case needs warm-started contacts";
    ASSERT_FALSE(saved.projectiles.empty()) << "the case needs a ball in flight";
    ASSERT_EQ(saved.pendingShots.size(), 1u);
    ASSERT_EQ(saved.edited.size(), 1u);
    ASSERT_EQ(saved.playbackNext, 2u);
    ASSERT_GT(first.bodies().size(), 2u) << "the block should have split at step 40";
    ASSERT_GT(saved.retiredLedger.total.acidDeposited, 0.0) << "the first shot should have hit the block";

    CheckpointMeta meta;
    meta.sceneName = def.name;
    meta.sceneJson = def.resolvedJson;
    const std::string path = tempPath("full.ckpt");
    ASSERT_EQ(writeCheckpoint(path, meta, first), "");
    std::vector<Body> bodies;
    World::State state;
    CheckpointMeta back;
    ASSERT_EQ(readCheckpoint(path, &back, &bodies, &state), "");
    World resumed;
    applySceneSettings(def, &resumed);
    restoreCheckpoint(std::move(bodies), std::move(state), &resumed);
    expectSameState(straight, resumed, "after restore");
    int hits = 0;
    for (int s = 0; s < 40; ++s) {
        straight.step(dt);
        resumed.step(dt);
        hits += straight.flags().projectileHits;
        EXPECT_EQ(straight.flags().projectileHits, resumed.flags().projectileHits) << s;
        EXPECT_EQ(straight.flags().piecesCreated, resumed.flags().piecesCreated) << s;
        expectSameWarmStart(straight.saveState().warmStart, resumed.saveState().warmStart, s);
    }
    EXPECT_GE(hits, 2) << "the ball in flight, the pending shot and the last replayed shot should land";
    expectSameState(straight, resumed, "40 steps after restore");
    const WorldTotals ta = straight.totals(), tb = resumed.totals();
    EXPECT_EQ(ta.acidDeposited, tb.acidDeposited);
    EXPECT_EQ(ta.acidConsumed, tb.acidConsumed);
    EXPECT_EQ(ta.acidInFlight, tb.acidInFlight);
    EXPECT_EQ(straight.replay().shots.size(), resumed.replay().shots.size());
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
        World::State c;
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
    World::State c;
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
