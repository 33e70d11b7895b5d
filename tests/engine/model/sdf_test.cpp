#include <gtest/gtest.h>

#include <cmath>
#include <random>

#include "core/parallel.h"
#include "model/build.h"
#include "model/sdf.h"

namespace corrode {
namespace {

// Primitive distances are closed-form float expressions of O(1) values: a few ulps.
constexpr float kExact = 1e-5f;

using ThreadGuard = ScopedThreadCount;  // restores the thread count on exit

TEST(Sdf, SphereIsExactDistance) {
    const Sdf s = sphere(1.0f);
    EXPECT_NEAR(s.eval(Vec3(0.0f)), -1.0f, kExact);
    EXPECT_NEAR(s.eval(Vec3(2.0f, 0.0f, 0.0f)), 1.0f, kExact);
    EXPECT_NEAR(s.eval(Vec3(0.0f, 0.5f, 0.0f)), -0.5f, kExact);
    EXPECT_NEAR(s.eval(Vec3(1.0f, 1.0f, 1.0f)), std::sqrt(3.0f) - 1.0f, kExact);
}

TEST(Sdf, BoxIsExactInsideAndOutside) {
    const Sdf b = box(Vec3(1.0f, 2.0f, 3.0f));
    EXPECT_NEAR(b.eval(Vec3(0.0f)), -1.0f, kExact);                 // nearest face x = 1
    EXPECT_NEAR(b.eval(Vec3(0.5f, 1.8f, 0.0f)), -0.2f, kExact);     // nearest face y = 2
    EXPECT_NEAR(b.eval(Vec3(2.0f, 0.0f, 0.0f)), 1.0f, kExact);      // face
    EXPECT_NEAR(b.eval(Vec3(2.0f, 3.0f, 0.0f)), std::sqrt(2.0f), kExact);  // edge
    EXPECT_NEAR(b.eval(Vec3(2.0f, 3.0f, 4.0f)), std::sqrt(3.0f), kExact);  // corner
    EXPECT_NEAR(b.eval(Vec3(1.0f, 2.0f, 3.0f)), 0.0f, kExact);
}

TEST(Sdf, RoundBoxRoundsEdgesOnly) {
    const Sdf b = roundBox(Vec3(1.0f), 0.25f);
    EXPECT_NEAR(b.eval(Vec3(0.0f)), -1.0f, kExact);
    EXPECT_NEAR(b.eval(Vec3(2.0f, 0.0f, 0.0f)), 1.0f, kExact);  // flat face still at x = 1
    // Corner sphere of radius 0.25 centred at (0.75, 0.75, 0.75).
    const Vec3 p(1.25f);
    EXPECT_NEAR(b.eval(p), glm::length(p - Vec3(0.75f)) - 0.25f, kExact);
    EXPECT_GT(b.eval(Vec3(0.99f)), 0.0f);  // the sharp corner is cut away
}

TEST(Sdf, CylinderIsCappedAlongY) {
    const Sdf c = cylinder(1.0f, 2.0f);
    EXPECT_NEAR(c.eval(Vec3(0.0f)), -1.0f, kExact);
    EXPECT_NEAR(c.eval(Vec3(0.0f, 1.5f, 0.0f)), -0.5f, kExact);  // near the cap
    EXPECT_NEAR(c.eval(Vec3(0.0f, 3.0f, 0.0f)), 1.0f, kExact);   // above the cap
    EXPECT_NEAR(c.eval(Vec3(0.0f, 0.0f, 2.0f)), 1.0f, kExact);   // beside the side
    EXPECT_NEAR(c.eval(Vec3(2.0f, 3.0f, 0.0f)), std::sqrt(2.0f), kExact);  // rim
}

TEST(Sdf, CapsuleIsSegmentDistanceMinusRadius) {
    const Sdf c = capsule(Vec3(0.0f, -1.0f, 0.0f), Vec3(0.0f, 1.0f, 0.0f), 0.5f);
    EXPECT_NEAR(c.eval(Vec3(0.0f)), -0.5f, kExact);
    EXPECT_NEAR(c.eval(Vec3(1.0f, 0.3f, 0.0f)), 0.5f, kExact);
    EXPECT_NEAR(c.eval(Vec3(0.0f, 2.0f, 0.0f)), 0.5f, kExact);
    EXPECT_NEAR(c.eval(Vec3(0.0f, -1.0f, 1.5f)), 1.0f, kExact);
    // Degenerate segment: a sphere.
    EXPECT_NEAR(capsule(Vec3(1.0f), Vec3(1.0f), 0.5f).eval(Vec3(1.0f, 1.0f, 2.0f)), 0.5f, kExact);
}

TEST(Sdf, TorusAroundY) {
    const Sdf t = torus(2.0f, 0.5f);
    EXPECT_NEAR(t.eval(Vec3(2.0f, 0.0f, 0.0f)), -0.5f, kExact);  // tube centre
    EXPECT_NEAR(t.eval(Vec3(0.0f, 0.0f, -2.0f)), -0.5f, kExact);
    EXPECT_NEAR(t.eval(Vec3(0.0f)), 1.5f, kExact);               // the hole
    EXPECT_NEAR(t.eval(Vec3(0.0f, 0.0f, 2.5f)), 0.0f, kExact);
    EXPECT_NEAR(t.eval(Vec3(2.0f, 1.0f, 0.0f)), 0.5f, kExact);   // above the tube
}

TEST(Sdf, HalfSpaceNormalisesItsNormal) {
    const Sdf p = halfSpace(Vec3(0.0f, 2.0f, 0.0f), 1.0f);  // y <= 1
    EXPECT_NEAR(p.eval(Vec3(5.0f, 3.0f, -7.0f)), 2.0f, kExact);
    EXPECT_NEAR(p.eval(Vec3(0.0f)), -1.0f, kExact);
    EXPECT_FALSE(p.bounds().finite());
    EXPECT_EQ(p.bounds().max.y, 1.0f);
    // Clipping a box with it gives finite bounds.
    const Sdf cut = intersect(box(Vec3(2.0f)), p);
    EXPECT_TRUE(cut.bounds().finite());
    EXPECT_EQ(cut.bounds().max.y, 1.0f);
}

TEST(Sdf, TransformsMoveRotateAndScaleTheShape) {
    EXPECT_NEAR(translate(sphere(1.0f), Vec3(3.0f, 0.0f, 0.0f)).eval(Vec3(3.0f, 0.0f, 0.0f)), -1.0f,
                kExact);
    // 90 degrees about z: the box's x half extent (1) now lies along y, its y (2) along x.
    const Quat q = glm::angleAxis(float(kPi / 2), Vec3(0.0f, 0.0f, 1.0f));
    const Sdf r = rotate(box(Vec3(1.0f, 2.0f, 3.0f)), q);
    EXPECT_NEAR(r.eval(Vec3(2.5f, 0.0f, 0.0f)), 0.5f, kExact);
    EXPECT_NEAR(r.eval(Vec3(0.0f, 1.5f, 0.0f)), 0.5f, kExact);
    // Uniform scale keeps an exact distance.
    EXPECT_NEAR(scale(sphere(1.0f), 2.0f).eval(Vec3(3.0f, 0.0f, 0.0f)), 1.0f, kExact);
    const Aabb b = r.bounds();
    EXPECT_NEAR(b.max.x, 2.0f, kExact);
    EXPECT_NEAR(b.max.y, 1.0f, kExact);
}

TEST(Csg, UnionDifferenceIntersectionAreMinMax) {
    const Sdf a = sphere(1.0f);
    const Sdf b = translate(sphere(1.0f), Vec3(1.0f, 0.0f, 0.0f));
    const Sdf u = unite(a, b), d = subtract(a, b), i = intersect(a, b);
    std::mt19937 rng(7);
    std::uniform_real_distribution<float> U(-2.5f, 3.5f);
    for (int n = 0; n < 200; ++n) {
        const Vec3 p(U(rng), U(rng), U(rng));
        const float da = a.eval(p), db = b.eval(p);
        EXPECT_EQ(u.eval(p), std::min(da, db));
        EXPECT_EQ(d.eval(p), std::max(da, -db));
        EXPECT_EQ(i.eval(p), std::max(da, db));
    }
    EXPECT_LT(u.eval(Vec3(1.8f, 0.0f, 0.0f)), 0.0f);   // only in b
    EXPECT_GT(d.eval(Vec3(0.5f, 0.0f, 0.0f)), 0.0f);   // in both: removed
    EXPECT_LT(d.eval(Vec3(-0.5f, 0.0f, 0.0f)), 0.0f);  // only in a: kept
    EXPECT_GT(i.eval(Vec3(-0.5f, 0.0f, 0.0f)), 0.0f);
    EXPECT_LT(i.eval(Vec3(0.5f, 0.0f, 0.0f)), 0.0f);
}

TEST(Csg, SmoothUnionBlendsOnlyNearTheSeam) {
    const float k = 0.4f;
    const Sdf a = translate(sphere(1.0f), Vec3(-1.05f, 0.0f, 0.0f));
    const Sdf b = translate(sphere(1.0f), Vec3(1.05f, 0.0f, 0.0f));
    const Sdf s = smoothUnite(a, b, k);
    // Far from the seam (|a - b| >= k) it is the plain union.
    const Vec3 far(-2.5f, 0.0f, 0.0f);
    EXPECT_NEAR(s.eval(far), std::min(a.eval(far), b.eval(far)), kExact);
    // On the mid plane a = b, and the blend dips by exactly k/4.
    const Vec3 mid(0.0f, 0.3f, 0.0f);
    EXPECT_NEAR(s.eval(mid), a.eval(mid) - 0.25f * k, kExact);
    // The two spheres 0.1 apart are bridged (k/4 = 0.1 > half the gap): the gap's centre is inside.
    EXPECT_GT(unite(a, b).eval(Vec3(0.0f)), 0.0f);
    EXPECT_LT(s.eval(Vec3(0.0f)), 0.0f);
}

TEST(Csg, BoundsHoldEveryInsidePoint) {
    // A tree using every kind; random samples with phi < 0 must lie inside bounds().
    const Quat q = glm::angleAxis(0.7f, glm::normalize(Vec3(1.0f, 2.0f, 0.5f)));
    Sdf s = smoothUnite(roundBox(Vec3(0.5f, 0.3f, 0.4f), 0.1f),
                        translate(cylinder(0.2f, 0.6f), Vec3(0.4f, 0.0f, 0.0f)), 0.15f);
    s = unite(s, translate(rotate(torus(0.4f, 0.1f), q), Vec3(0.0f, 0.6f, 0.0f)));
    s = subtract(s, capsule(Vec3(-0.6f, 0.0f, 0.0f), Vec3(0.6f, 0.0f, 0.0f), 0.08f));
    s = intersect(s, halfSpace(Vec3(0.0f, 0.0f, 1.0f), 0.3f));
    s = scale(translate(s, Vec3(0.1f, -0.2f, 0.05f)), 1.5f);
    const Aabb b = s.bounds();
    ASSERT_TRUE(b.finite());
    EXPECT_NEAR(b.max.z, 1.5f * (0.3f + 0.05f), kExact);  // clipped by the half-space
    std::mt19937 rng(3);
    const Aabb big = b.padded(1.0f);
    int inside = 0;
    for (int n = 0; n < 20000; ++n) {
        std::uniform_real_distribution<float> ux(big.min.x, big.max.x), uy(big.min.y, big.max.y),
            uz(big.min.z, big.max.z);
        const Vec3 p(ux(rng), uy(rng), uz(rng));
        if (s.eval(p) < 0.0f) {
            ++inside;
            ASSERT_TRUE(b.contains(p)) << p.x << " " << p.y << " " << p.z;
        }
    }
    EXPECT_GT(inside, 100);  // the test saw the solid
}

TEST(Sdf, FromNodesValidatesData) {
    // Nodes as a scene loader would write them: sphere, translate, box, union.
    std::vector<SdfNode> nodes(4);
    nodes[0].kind = SdfKind::Sphere;
    nodes[0].radius = 0.5f;
    nodes[1].kind = SdfKind::Translate;
    nodes[1].vec = Vec3(1.0f, 0.0f, 0.0f);
    nodes[1].a = 0;
    nodes[2].kind = SdfKind::Box;
    nodes[2].vec = Vec3(0.25f);
    nodes[3].kind = SdfKind::Union;
    nodes[3].a = 1;
    nodes[3].b = 2;
    std::string err;
    const std::optional<Sdf> s = Sdf::fromNodes(nodes, &err);
    ASSERT_TRUE(s.has_value()) << err;
    const Sdf ref = unite(translate(sphere(0.5f), Vec3(1.0f, 0.0f, 0.0f)), box(Vec3(0.25f)));
    for (const Vec3& p : {Vec3(0.0f), Vec3(1.0f, 0.2f, 0.0f), Vec3(0.6f, -0.3f, 0.1f)})
        EXPECT_EQ(s->eval(p), ref.eval(p));

    nodes[3].b = 3;  // a cycle onto itself
    EXPECT_FALSE(Sdf::fromNodes(nodes, &err).has_value());
    EXPECT_NE(err.find("sdf node 3"), std::string::npos) << err;
    EXPECT_NE(err.find("child b"), std::string::npos) << err;
    nodes[3].b = 2;
    nodes[0].radius = -1.0f;
    EXPECT_FALSE(Sdf::fromNodes(nodes, &err).has_value());
    EXPECT_NE(err.find("sdf node 0: radius must be a positive"), std::string::npos) << err;
}

TEST(SdfBuild, FitGridShapePadsAndCentres) {
    const Aabb b{Vec3(-1.0f, 0.0f, 2.0f), Vec3(1.0f, 0.5f, 2.4f)};
    const GridShape s = fitGridShape(b, 64, 4.0f);
    const int pad = paddingCells(4.0f);
    EXPECT_EQ(pad, 5);
    EXPECT_EQ(s.size.x, 64);  // longest axis gets exactly `resolution`
    EXPECT_FLOAT_EQ(s.spacing, 2.0f / 54.0f);
    for (int ax = 0; ax < 3; ++ax) {
        // At least `pad` whole cells between the bounds and each side of the grid (1e-4 cell
        // slack for float rounding of the origin).
        EXPECT_GE((b.min[ax] - s.origin[ax]) / s.spacing, float(pad) - 1e-4f) << ax;
        EXPECT_GE((s.origin[ax] + s.extent()[ax] - b.max[ax]) / s.spacing, float(pad) - 1e-4f) << ax;
        EXPECT_NEAR(s.origin[ax] + 0.5f * s.extent()[ax], b.center()[ax], 1e-5f) << ax;
    }
}

TEST(SdfBuild, LevelSetIsClampedDistanceWithOutsideBorder) {
    const Sdf shape = unite(sphere(0.4f), translate(box(Vec3(0.2f)), Vec3(0.4f, 0.0f, 0.0f)));
    const GridShape gs = fitGridShape(shape.bounds(), 32, 4.0f);
    LevelSet ls;
    buildLevelSet(shape, gs, 4.0f, &ls);
    const float w = ls.bandWidth();
    int64_t inside = 0, active = 0;
    for (int k = 0; k < gs.size.z; ++k)
        for (int j = 0; j < gs.size.y; ++j)
            for (int i = 0; i < gs.size.x; ++i) {
                const float v = ls.phi.at(i, j, k);
                EXPECT_EQ(v, std::clamp(shape.eval(gs.cellCenter(i, j, k)), -w, w));
                if (v < 0.0f) ++inside;
                const bool border = i == 0 || j == 0 || k == 0 || i == gs.size.x - 1 ||
                                    j == gs.size.y - 1 || k == gs.size.z - 1;
                if (border) {
                    EXPECT_GT(v, 0.0f);
                }
            }
    for (int64_t b = 0; b < ls.bricks.brickCount(); ++b) active += ls.bricks.active(b);
    EXPECT_GT(inside, 0);
    EXPECT_GT(active, 0);
    EXPECT_LT(active, ls.bricks.brickCount());
}

TEST(SdfBuild, IdenticalForOneAndTwoThreads) {
    ThreadGuard guard;
    const Sdf shape = smoothUnite(torus(0.5f, 0.15f), cylinder(0.1f, 0.5f), 0.1f);
    const GridShape gs = fitGridShape(shape.bounds(), 40, 3.0f);
    LevelSet one, two;
    setThreadCount(1);
    buildLevelSet(shape, gs, 3.0f, &one);
    setThreadCount(2);
    buildLevelSet(shape, gs, 3.0f, &two);
    EXPECT_EQ(one.phi.data(), two.phi.data());
    for (int64_t b = 0; b < one.bricks.brickCount(); ++b)
        EXPECT_EQ(one.bricks.flags(b), two.bricks.flags(b));
}

}  // namespace
}  // namespace corrode
