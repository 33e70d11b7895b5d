// Bubbles in the World (paper figure 1): acid on a magnesium block under water makes bubbles in
// proportion to the gas, they rise and pop; acid on a pillar above the water vents to the air.
// The gas ledger closes; a checkpoint resumes bit for bit; 1 and 2 threads agree.
#include <gtest/gtest.h>

#include <cmath>
#include <cstdio>
#include <filesystem>

#include "core/parallel.h"
#include "scene/checkpoint.h"
#include "world.h"

namespace corrode {
namespace {

constexpr float kDt = 1.0f / 60.0f;
constexpr float kLevel = 0.2f;  // m, the water's surface

void tankSettings(World* w) {
    w->settings.rigid.ground = true;
    w->settings.bubbles.molesPerBubble = 2e-7;
}

void tankFluid(World* w) {
    FluidConfig c;
    c.resolution = Vec3i(24, 24, 24);
    c.spacing = 0.3f / 24.0f;
    c.pose.translation = Vec3(-0.15f, 0.0f, -0.15f);
    FluidSettings s;
    s.faces[3].kind = FluidBoundary::Kind::Open;
    s.surface.particles = false;
    std::vector<Sdf> liquid = {translate(box(Vec3(0.2f, 0.5f * kLevel, 0.2f)), Vec3(0.0f, 0.5f * kLevel, 0.0f))};
    ASSERT_EQ(w->configureFluid(c, s, liquid, true), "");
}

// A block under the water and a pillar through its surface, both static magnesium.
void tankBodies(World* w, BodyId* block, BodyId* pillar) {
    BodyDef b;
    b.name = "block";
    b.shape = box(Vec3(0.05f, 0.03f, 0.05f));
    b.pose.translation = Vec3(-0.05f, 0.03f, 0.0f);
    b.resolution = 32;
    ASSERT_EQ(w->addBody(b, block), "");
    BodyDef p;
    p.name = "pillar";
    p.shape = box(Vec3(0.02f, 0.13f, 0.02f));
    p.pose.translation = Vec3(0.08f, 0.13f, 0.0f);
    p.resolution = 32;
    ASSERT_EQ(w->addBody(p, pillar), "");
}

void acid(World* w, BodyId block, BodyId pillar) {
    Body* b = w->findBody(block);
    ASSERT_GT(depositAcid(Vec3(0.0f, 0.03f, 0.0f), 0.02f, 3e-3, b->levelSet, &b->chem, &b->ledger), 0.0);
    Body* p = w->findBody(pillar);
    ASSERT_GT(depositAcid(Vec3(0.0f, 0.13f, 0.0f), 0.015f, 1e-3, p->levelSet, &p->chem, &p->ledger), 0.0);
}

void build(World* w) {
    BodyId block = -1, pillar = -1;
    tankSettings(w);
    tankBodies(w, &block, &pillar);
    tankFluid(w);
    acid(w, block, pillar);
}

double ledgerResidual(const WorldTotals& t) {
    return t.gasProduced - (t.gasInFilms + t.gasInBubbles + t.gasPopped + t.gasToAir + t.gasDissolved);
}

void printLedger(const char* when, const WorldTotals& t) {
    std::printf("%s: produced %.6g mol = films %.6g + bubbles %.6g (%lld alive) + popped %.6g + to air %.6g + "
                "dissolved %.3g; residual %.3g (%.3g %%)\n",
                when, t.gasProduced, t.gasInFilms, t.gasInBubbles, (long long)t.bubbles, t.gasPopped, t.gasToAir,
                t.gasDissolved, ledgerResidual(t), t.gasProduced > 0 ? 100.0 * ledgerResidual(t) / t.gasProduced : 0.0);
}

TEST(WorldBubbles, GasUnderWaterBubblesUpAndPopsAboveItVentsAndTheLedgerCloses) {
    World w;
    build(&w);
    int64_t most = 0;
    for (int s = 0; s < 75; ++s) {
        w.step(kDt);
        most = std::max<int64_t>(most, w.bubbles().stats.count);
        const WorldTotals t = w.totals();
        ASSERT_LT(std::abs(ledgerResidual(t)), 0.005 * t.gasProduced + 1e-15) << "step " << s;
    }
    const WorldTotals t = w.totals();
    printLedger("after 1.25 s", t);
    const BubblePart& bp = w.bubbles();
    std::printf("bubbles: %lld spawned, %lld popped, at most %lld alive; %.3g ms the last step\n",
                (long long)bp.spawnedTotal, (long long)bp.poppedTotal, (long long)most, bp.stats.ms);
    EXPECT_GT(t.gasProduced, 0.5e-3) << "the acid should have reacted";
    EXPECT_GT(bp.spawnedTotal, 1000);
    EXPECT_GT(bp.poppedTotal, 100) << "bubbles reach the surface 14 cm up within a second";
    EXPECT_GT(t.gasToAir, 0.0) << "the pillar's top is above the water";
    // The number of bubbles is the gas vented under water over molesPerBubble.
    const double underWater = t.gasInBubbles + t.gasPopped;
    EXPECT_NEAR(double(bp.spawnedTotal) * double(float(2e-7)), underWater - bp.pendingGas(), 1e-9 * underWater);
    // The bubbles stay in the liquid, over the block (they rose from its top, 6 cm up).
    const Transform& frame = w.fluid().config.pose;
    for (size_t i = 0; i < bp.system.size(); ++i) {
        const Vec3 p = frame.toWorld(bp.system.position[i]);
        ASSERT_LT(p.y, kLevel + 0.02f);
        ASSERT_GT(p.y, 0.05f);
    }
    EXPECT_LT(std::abs(ledgerResidual(t)), 0.005 * t.gasProduced);
}

TEST(WorldBubbles, WithTheFluidOffAllTheGasGoesToTheAir) {
    World w;
    build(&w);
    w.setFluidEnabled(false);
    for (int s = 0; s < 30; ++s) w.step(kDt);
    const WorldTotals t = w.totals();
    printLedger("fluid off", t);
    EXPECT_EQ(t.bubbles, 0);
    EXPECT_EQ(t.gasPopped, 0.0);
    EXPECT_GT(t.gasToAir, 0.0);
    EXPECT_LT(std::abs(ledgerResidual(t)), 0.005 * t.gasProduced);
}

void expectSameBubbles(const World& a, const World& b, const std::string& when) {
    const BubbleSystem& x = a.bubbles().system;
    const BubbleSystem& y = b.bubbles().system;
    ASSERT_EQ(x.size(), y.size()) << when;
    EXPECT_TRUE(x.position == y.position) << when;
    EXPECT_TRUE(x.velocity == y.velocity) << when;
    EXPECT_TRUE(x.moles == y.moles) << when;
    const WorldTotals ta = a.totals(), tb = b.totals();
    EXPECT_EQ(ta.gasProduced, tb.gasProduced) << when;
    EXPECT_EQ(ta.gasInFilms, tb.gasInFilms) << when;
    EXPECT_EQ(ta.gasPopped, tb.gasPopped) << when;
    EXPECT_EQ(ta.gasToAir, tb.gasToAir) << when;
    EXPECT_EQ(ta.gasInBubbles, tb.gasInBubbles) << when;
    ASSERT_EQ(a.bodies().size(), b.bodies().size());
    for (size_t i = 0; i < a.bodies().size(); ++i)
        EXPECT_TRUE(a.bodies()[i].chem.gas.data() == b.bodies()[i].chem.gas.data()) << when << " body " << i;
}

TEST(WorldBubbles, ACheckpointWithBubblesResumesBitForBit) {
    World straight, first;
    build(&straight);
    build(&first);
    for (int s = 0; s < 40; ++s) {
        straight.step(kDt);
        first.step(kDt);
    }
    ASSERT_GT(first.bubbles().system.size(), 100u) << "the checkpoint should hold bubbles";
    const std::string path = (std::filesystem::path(::testing::TempDir()) / "bubbles.ckpt").string();
    CheckpointMeta meta;
    meta.sceneName = "bubbles test";
    ASSERT_EQ(writeCheckpoint(path, meta, first), "");
    CheckpointMeta back;
    std::vector<Body> bodies;
    World::State state;
    ASSERT_EQ(readCheckpoint(path, &back, &bodies, &state), "");
    World resumed;
    tankSettings(&resumed);
    ASSERT_EQ(restoreCheckpoint(std::move(bodies), std::move(state), &resumed,
                                [](World* w) {
                                    tankFluid(w);
                                    return std::string();
                                }),
              "");
    expectSameBubbles(straight, resumed, "after restore");
    for (int s = 0; s < 20; ++s) {
        straight.step(kDt);
        resumed.step(kDt);
    }
    expectSameBubbles(straight, resumed, "20 steps after restore");
    EXPECT_GT(straight.bubbles().poppedTotal, 0);
    // Format 5 (before bubbles) is still read: the bubbles are not in it.
    ASSERT_EQ(writeCheckpoint(path, meta, first, 5), "");
    ASSERT_EQ(readCheckpoint(path, &back, &bodies, &state), "");
    EXPECT_TRUE(state.bubbles.empty());
}

TEST(WorldBubbles, OneAndTwoThreadsGiveTheSameBubbles) {
    const int saved = threadCount();
    World w[2];
    for (int n = 1; n <= 2; ++n) {
        setThreadCount(n);
        build(&w[n - 1]);
        for (int s = 0; s < 30; ++s) w[n - 1].step(kDt);
    }
    setThreadCount(saved);
    EXPECT_GT(w[0].bubbles().system.size(), 100u);
    expectSameBubbles(w[0], w[1], "after 30 steps");
}

}  // namespace
}  // namespace corrode
