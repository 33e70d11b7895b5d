// The fluid's samples of the solids (fluid.h updateSolids, world_fluid.cpp): after a surface step
// World::stepFluidStage has the fluid sample a body again only around the bricks that changed
// since its last samples (FluidSolidView::changed). The samples must be bitwise those of a whole
// re-sample: each step, the fluid's cached samples are compared with a fresh sample of every
// body through the same views (the plain reference: sampleSolid over the whole node box).
#include <gtest/gtest.h>

#include <cstdio>
#include <cstring>
#include <string>

#include "bundled_scene.h"
#include "core/parallel.h"
#include "world.h"

namespace corrode {
namespace {

struct SampleCheck {
    int64_t checks = 0, differing = 0;    // bodies compared, and those not bitwise the same
    int64_t sampledNodes = 0, boxNodes = 0;  // over the calls that re-sampled something
};

// Installs a probe that, at each sub-step's "solids" stage, samples every external solid again
// from scratch (a cache whose versions all differ: updateSolids' whole re-sample) and compares.
void watchSamples(World* w, SampleCheck* out) {
    w->fluid().state.stageProbe = [out](const char* stage, const FluidState& st) {
        if (std::strcmp(stage, "solids") != 0) return;
        FluidState fresh;
        fresh.cells = st.cells;
        fresh.steps = 1;  // no compose on the first call
        fresh.solidCache = st.solidCache;
        for (FluidSolidSamples& c : fresh.solidCache) c.version ^= 1;
        updateSolids(st.views, &fresh);
        ASSERT_EQ(fresh.solidCache.size(), st.solidCache.size());
        for (size_t n = 0; n < st.solidCache.size(); ++n) {
            const FluidSolidSamples &a = st.solidCache[n], &b = fresh.solidCache[n];
            ++out->checks;
            const bool same = a.lo == b.lo && a.hi == b.hi && a.phi.size() == b.phi.size() &&
                              a.velocity.size() == b.velocity.size() &&
                              std::memcmp(a.phi.data(), b.phi.data(), a.phi.size() * sizeof(float)) == 0 &&
                              std::memcmp(a.velocity.data(), b.velocity.data(), a.velocity.size() * sizeof(Vec3)) == 0;
            out->differing += !same;
        }
    };
}

void runScene(const std::string& name, int steps, int threads, SampleCheck* check, World* w, SceneDef* def) {
    setThreadCount(threads);
    ASSERT_EQ(buildBundledScene(name, def, w), "");
    watchSamples(w, check);
    for (int i = 0; i < steps; ++i) {
        w->step(def->timeStep);
        const FluidState& fs = w->fluid().state;
        int64_t box = 0;
        for (const FluidSolidSamples& c : fs.solidCache) box += int64_t(c.phi.size());
        if (fs.solidNodesSampled > 0 && fs.solidNodesSampled < box) {
            check->sampledNodes += fs.solidNodesSampled;
            check->boxNodes += box;
        }
    }
    w->fluid().state.stageProbe = nullptr;
    setThreadCount(2);
}

TEST(WorldFluidSamples, TheCastlesChangedBricksResampleBitwiseAsTheWholeBody) {
    SampleCheck check;
    World w;
    SceneDef def;
    runScene("sand_castle", 60, 2, &check, &w, &def);
    std::printf("sand_castle, 60 steps: %lld of %lld sampled bodies differ from a whole re-sample (expected 0); "
                "partial re-samples sampled %lld of %lld nodes (%.1f%%)\n",
                (long long)check.differing, (long long)check.checks, (long long)check.sampledNodes,
                (long long)check.boxNodes, 100.0 * double(check.sampledNodes) / double(std::max<int64_t>(check.boxNodes, 1)));
    EXPECT_GT(check.checks, 50);
    EXPECT_EQ(check.differing, 0);
    EXPECT_GT(check.boxNodes, 0) << "the surface steps should re-sample only their bricks";
    EXPECT_LT(check.sampledNodes, check.boxNodes / 2);
}

// The statue breaks (pieces fall, dynamic: sampled whole as they move) while its resting part
// keeps eroding: every body's samples stay bitwise, with one thread and two alike.
TEST(WorldFluidSamples, TheStatuesPiecesResampleBitwiseForOneAndTwoThreads) {
    SampleCheck one, two;
    World w1, w2;
    SceneDef d1, d2;
    runScene("statue", 40, 1, &one, &w1, &d1);
    runScene("statue", 40, 2, &two, &w2, &d2);
    const FluidState &a = w1.fluid().state, &b = w2.fluid().state;
    const bool same = a.solidNodePhi.data() == b.solidNodePhi.data();
    std::printf("statue, 40 steps: %lld of %lld and %lld of %lld sampled bodies differ (1 and 2 threads, expected "
                "0); %zu bodies; node phi of 1 and 2 threads %s; partial re-samples sampled %lld of %lld nodes\n",
                (long long)one.differing, (long long)one.checks, (long long)two.differing, (long long)two.checks,
                w1.bodies().size(), same ? "the same" : "DIFFER", (long long)one.sampledNodes,
                (long long)one.boxNodes);
    EXPECT_EQ(one.differing, 0);
    EXPECT_EQ(two.differing, 0);
    EXPECT_GT(one.checks, 30);
    EXPECT_TRUE(same);
}

}  // namespace
}  // namespace corrode
