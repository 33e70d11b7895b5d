#include <gtest/gtest.h>

#include "grid/bricks.h"
#include "grid/grid3.h"
#include "grid/transform.h"

namespace corrode {
namespace {

TEST(Grid3, CellCentresAndIndexing) {
    GridShape s{Vec3i(4, 5, 6), Vec3(-1.0f, 0.0f, 2.0f), 0.5f};
    Grid3<float> g(s, 0.0f);
    EXPECT_EQ(g.cellCount(), 120);
    EXPECT_EQ(g.index(1, 2, 3), 1 + 4 * (2 + 5 * 3));
    const Vec3 c = s.cellCenter(0, 0, 0);
    EXPECT_FLOAT_EQ(c.x, -0.75f);
    EXPECT_FLOAT_EQ(c.y, 0.25f);
    EXPECT_FLOAT_EQ(c.z, 2.25f);
    const Vec3 idx = s.toIndex(s.cellCenter(3, 4, 5));
    EXPECT_NEAR(idx.x, 3.0f, 1e-5f);
    EXPECT_NEAR(idx.y, 4.0f, 1e-5f);
    EXPECT_NEAR(idx.z, 5.0f, 1e-5f);
}

TEST(Grid3, TrilinearReproducesLinearFunctionsAndGradient) {
    GridShape s{Vec3i(8, 8, 8), Vec3(0.0f), 0.25f};
    Grid3<float> g(s);
    auto f = [](Vec3 p) { return 2.0f * p.x - 3.0f * p.y + 0.5f * p.z + 1.0f; };
    for (int k = 0; k < 8; ++k)
        for (int j = 0; j < 8; ++j)
            for (int i = 0; i < 8; ++i) g.at(i, j, k) = f(s.cellCenter(i, j, k));
    const Vec3 p(0.9f, 1.1f, 0.77f);
    EXPECT_NEAR(g.sample(p), f(p), 1e-5f);  // trilinear is exact for linear functions
    const Vec3 grad = gradient(g, p);
    EXPECT_NEAR(grad.x, 2.0f, 1e-4f);
    EXPECT_NEAR(grad.y, -3.0f, 1e-4f);
    EXPECT_NEAR(grad.z, 0.5f, 1e-4f);
    const Vec3 gc = gradientAt(g, 3, 3, 3);
    EXPECT_NEAR(gc.x, 2.0f, 1e-4f);
}

TEST(Transform, RoundTripAndRotation) {
    Transform t;
    t.translation = Vec3(1, 2, 3);
    t.rotation = glm::angleAxis(glm::radians(90.0f), Vec3(0, 1, 0));
    t.scale = 2.0f;
    const Vec3 w = t.toWorld(Vec3(1, 0, 0));
    EXPECT_NEAR(w.x, 1.0f, 1e-5f);
    EXPECT_NEAR(w.z, 3.0f - 2.0f, 1e-5f);  // +X rotates to -Z about +Y (right-handed)
    const Vec3 back = t.toLocal(w);
    EXPECT_NEAR(back.x, 1.0f, 1e-5f);
    EXPECT_NEAR(back.y, 0.0f, 1e-5f);
    const glm::vec4 m = t.matrix() * glm::vec4(1, 0, 0, 1);
    EXPECT_NEAR(m.z, w.z, 1e-5f);
}

TEST(BrickMask, CoversGridAndMarksDirtyBricks) {
    BrickMask mask(Vec3i(20, 8, 9));
    EXPECT_EQ(mask.bricks(), Vec3i(3, 1, 2));
    Vec3i lo, hi;
    mask.cellRange(mask.brickIndex(2, 0, 1), &lo, &hi);
    EXPECT_EQ(lo, Vec3i(16, 0, 8));
    EXPECT_EQ(hi, Vec3i(20, 8, 9));
    mask.markDirtyCells(Vec3i(7, 0, 0), Vec3i(8, 0, 0));
    EXPECT_EQ(mask.count(BrickMask::Dirty), 2);
    mask.clearAll(BrickMask::Dirty);
    EXPECT_EQ(mask.count(BrickMask::Dirty), 0);
}

}  // namespace
}  // namespace corrode
