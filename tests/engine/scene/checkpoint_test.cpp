// Checkpoints: a restored world continues exactly like the original; damaged files are refused
// with a message saying what is wrong. Also: results do not depend on the thread count.
#include <gtest/gtest.h>

#include <algorithm>
#include <cstring>
#include <filesystem>
#include <fstream>

#include "core/parallel.h"
#include "scene/checkpoint.h"
#include "scene/scene_load.h"
#include "scene/scene_json.h"
#include "scene/scene_registry.h"

namespace corrode {
namespace {

namespace fs = std::filesystem;

using ThreadGuard = ScopedThreadCount;  // restores the thread count on exit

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
    ASSERT_EQ(loadScene(def, &straight), "");
    ASSERT_EQ(loadScene(def, &first), "");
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
    ASSERT_EQ(loadScene(def, &straight), "");
    ASSERT_EQ(loadScene(def, &first), "");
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
    ASSERT_EQ(loadScene(def, &world), "");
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

// Three boxes resting on the ground; the first is emptied and dissolves, so the others' ids (1
// and 2) are no longer their indices (0 and 1). The warm-start cache names bodies by id
// (format 4): the checkpoint keeps it, and the resumed world continues bit for bit. A version 3
// file (the same bytes with the cache naming the bodies by index) is read and converted to ids.
TEST(Checkpoint, WarmStartByIdSurvivesARemovalAndVersion3Converts) {
    auto boxAt = [](float x, float density) {
        BodyDef d;
        d.shape = box(Vec3(0.1f));
        d.pose.translation = Vec3(x, 0.102f, 0.0f);
        d.resolution = 24;
        d.density.base = density;
        d.dynamic = true;
        return d;
    };
    const float dt = 1.0f / 60.0f;
    World straight, first;
    for (World* w : {&straight, &first}) {
        w->settings.rigid.allowSleep = false;
        ASSERT_EQ(w->addBody(boxAt(-1.0f, 8000.0f)), "");
        ASSERT_EQ(w->addBody(boxAt(0.0f, 1000.0f)), "");
        ASSERT_EQ(w->addBody(boxAt(1.0f, 1000.0f)), "");
        for (int s = 0; s < 20; ++s) w->step(dt);
        Body& gone = w->bodies()[0];
        std::fill(gone.levelSet.phi.data().begin(), gone.levelSet.phi.data().end(), gone.levelSet.bandWidth());
        w->markShapeChanged(gone.id);
        for (int s = 0; s < 5; ++s) w->step(dt);
        ASSERT_EQ(w->bodies().size(), 2u);
        ASSERT_EQ(w->bodies()[0].id, 1);
    }
    const std::vector<RigidSolver::CachedImpulse> cache = first.saveState().warmStart;
    ASSERT_FALSE(cache.empty());
    for (const RigidSolver::CachedImpulse& c : cache) {
        EXPECT_TRUE(c.a == 1 || c.a == 2) << "body id " << c.a;
        EXPECT_EQ(c.b, RigidSolver::kGround);
    }
    CheckpointMeta meta;
    const std::string path = tempPath("removal.ckpt");
    ASSERT_EQ(writeCheckpoint(path, meta, first), "");
    CheckpointMeta back;
    std::vector<Body> bodies;
    World::State state;
    ASSERT_EQ(readCheckpoint(path, &back, &bodies, &state), "");
    expectSameWarmStart(cache, state.warmStart, 0);
    World resumed;
    resumed.settings.rigid.allowSleep = false;
    restoreCheckpoint(std::move(bodies), std::move(state), &resumed);
    for (int s = 0; s < 10; ++s) {
        straight.step(dt);
        resumed.step(dt);
    }
    expectSameState(straight, resumed, "10 steps after the restore");

    // The same world as version 3: written in format 4 (no erosion or fluid sections), then ids
    // 1, 2 -> indices 0, 1 in the cache (the payload's last 36-byte records), the checksum made
    // again over the payload.
    const std::string v4 = tempPath("removal_v4.ckpt");
    ASSERT_EQ(writeCheckpoint(v4, meta, first, 4), "");
    {
        std::vector<Body> v4Bodies;
        World::State v4State;
        ASSERT_EQ(readCheckpoint(v4, &back, &v4Bodies, &v4State), "") << "format 4 files are still read";
        expectSameWarmStart(cache, v4State.warmStart, 4);
    }
    std::string bytes;
    {
        std::ifstream in(v4, std::ios::binary);
        bytes.assign(std::istreambuf_iterator<char>(in), {});
    }
    const size_t header = 32, end = bytes.size() - 4;
    const uint32_t v3 = 3;
    std::memcpy(&bytes[8], &v3, 4);
    for (size_t i = 0; i < cache.size(); ++i) {
        const size_t at = end - (cache.size() - i) * 36;
        int32_t a = 0;
        std::memcpy(&a, &bytes[at], 4);
        ASSERT_EQ(a, cache[i].a);
        a -= 1;  // id -> index
        std::memcpy(&bytes[at], &a, 4);
    }
    uint64_t hash = 1469598103934665603ull;
    for (size_t i = header; i < end; ++i) hash = (hash ^ uint8_t(bytes[i])) * 1099511628211ull;
    std::memcpy(&bytes[24], &hash, 8);
    const std::string old = tempPath("removal_v3.ckpt");
    std::ofstream(old, std::ios::binary) << bytes;
    std::vector<Body> oldBodies;
    World::State oldState;
    ASSERT_EQ(readCheckpoint(old, &back, &oldBodies, &oldState), "");
    expectSameWarmStart(cache, oldState.warmStart, 3);
}

// parallelFor is deterministic by design: the same scene gives the same state on 1 and 2
// threads, bit for bit.
TEST(Determinism, OneAndTwoThreadsGiveTheSameWorld) {
    ThreadGuard guard;
    const SceneDef def = coarseShowcase(true);
    World one, two;
    setThreadCount(1);
    ASSERT_EQ(loadScene(def, &one), "");
    for (int s = 0; s < 30; ++s) one.step(def.timeStep);
    setThreadCount(2);
    ASSERT_EQ(loadScene(def, &two), "");
    for (int s = 0; s < 30; ++s) two.step(def.timeStep);
    expectSameState(one, two, "30 steps");
}

}  // namespace
}  // namespace corrode
