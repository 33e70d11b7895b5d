// The fluid's samples of the solids (fluid.h updateSolids, world_fluid.cpp): after a surface step
// World::stepFluidStage has the fluid sample a body again only around the bricks that changed
// since its last samples (FluidSolidView::changed). The samples must be bitwise those of a whole
// re-sample: each step, the fluid's cached samples are compared with a fresh sample of every
// body through the same views (the plain reference: sampleSolid over the whole node box).
#include <gtest/gtest.h>

#include <cstdio>
#include <cstring>
#include <string>

#include "body_view.h"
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

// BodyView::fluidBoxOfCells on its own: a grid of random values seen through a pose (axis-aligned,
// where the box is tight, and rotated) by a fluid about twice as fine as its cells; every cell of
// one brick changes (inner bricks and border bricks), and updateSolids with that brick's box as
// FluidSolidView::changed must give bitwise the samples of a whole re-sample (the plain
// reference), at far fewer nodes.
TEST(WorldFluidSamples, ABricksBoxCoversEveryNodeItsCellsReach) {
    for (const bool rotated : {false, true}) {
        ScalarGrid grid(GridShape{Vec3i(40, 32, 36), Vec3(-0.2f, -0.16f, -0.18f), 0.01f}, 0.0f);
        uint32_t seed = 12345u;
        auto rnd = [&seed]() {
            seed = seed * 1664525u + 1013904223u;
            return float(seed >> 8) / float(1u << 24);
        };
        for (float& v : grid.data()) v = 0.08f * rnd() - 0.04f;
        BrickMask mask;
        mask.reset(grid.size());
        RigidBody rigid;
        rigid.dynamic = false;
        rigid.pose.translation = Vec3(0.33f, 0.27f, 0.29f);
        if (rotated) rigid.pose.rotation = glm::angleAxis(0.7f, glm::normalize(Vec3(0.3f, 1.0f, -0.4f)));
        rigid.pose.scale = 1.3f;
        BodyView body;
        body.id = 0;
        body.phi = &grid;
        body.rigid = &rigid;
        body.localMin = grid.shape().origin;
        body.localMax = grid.shape().origin + grid.shape().extent();
        Transform frame;
        frame.translation = Vec3(0.01f, -0.02f, 0.015f);
        FluidState st;
        st.cells = GridShape{Vec3i(100, 90, 100), Vec3(0.0f), 0.006f};
        st.steps = 1;
        std::vector<FluidSolidView> views{body.fluidSolid(frame)};
        views[0].version = 1;
        updateSolids(views, &st);
        ASSERT_EQ(st.solidCache.size(), 1u);
        const int64_t boxNodes = int64_t(st.solidCache[0].phi.size());
        const float reach = 10.0f;
        int differing = 0, trials = 0;
        int64_t sampled = 0;
        for (int trial = 0; trial < 16; ++trial) {
            // Border bricks first (each side), then inner ones at random.
            Vec3i bc;
            const Vec3i nb = mask.bricks();
            if (trial < 6) {
                bc = nb / 2;
                bc[trial / 2] = trial % 2 ? nb[trial / 2] - 1 : 0;
            } else {
                for (int a = 0; a < 3; ++a) bc[a] = 1 + int(rnd() * float(nb[a] - 2)) % (nb[a] - 2);
            }
            const int64_t b = mask.brickIndex(bc.x, bc.y, bc.z);
            Vec3i lo, hi;
            mask.cellRange(b, &lo, &hi);
            for (int k = lo.z; k < hi.z; ++k)
                for (int j = lo.y; j < hi.y; ++j)
                    for (int i = lo.x; i < hi.x; ++i) grid.at(i, j, k) = 0.08f * rnd() - 0.04f;
            std::vector<std::pair<Vec3, Vec3>> boxes(1);
            body.fluidBoxOfCells(lo, hi, frame, reach, &boxes[0].first, &boxes[0].second);
            views[0].version = uint64_t(trial) + 2;
            views[0].baseVersion = uint64_t(trial) + 1;
            views[0].changed = &boxes;
            updateSolids(views, &st);
            sampled += st.solidNodesSampled;
            FluidState ref;
            ref.cells = st.cells;
            ref.steps = 1;
            views[0].changed = nullptr;
            updateSolids(views, &ref);
            const FluidSolidSamples &a = st.solidCache[0], &r = ref.solidCache[0];
            ++trials;
            differing += !(a.phi.size() == r.phi.size() &&
                           std::memcmp(a.phi.data(), r.phi.data(), a.phi.size() * sizeof(float)) == 0 &&
                           std::memcmp(a.velocity.data(), r.velocity.data(), a.velocity.size() * sizeof(Vec3)) == 0);
        }
        std::printf("%s pose, one brick changed at a time, %d trials: %d differ from a whole re-sample (expected 0); "
                    "%.2f%% of the %lld nodes sampled per trial\n",
                    rotated ? "rotated" : "axis-aligned", trials, differing,
                    100.0 * double(sampled) / double(trials) / double(boxNodes), (long long)boxNodes);
        EXPECT_EQ(differing, 0) << (rotated ? "rotated" : "axis-aligned");
        EXPECT_LT(sampled, int64_t(trials) * boxNodes / 4);
    }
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
