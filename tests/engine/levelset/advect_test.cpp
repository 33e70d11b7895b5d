#include <gtest/gtest.h>

#include <cmath>

#include "levelset/advect.h"
#include "levelset/diagnostics.h"
#include "levelset/reinit.h"
#include "level_set_test_util.h"

namespace corrode {
namespace {

using namespace testutil;

constexpr int kN = 40;
constexpr float kH = 1.0f / kN;
// Off-centre so that the sphere is not symmetric on the grid.
const Vec3 kCentre(0.5f + 0.17f * kH, 0.5f - 0.23f * kH, 0.5f + 0.31f * kH);

const char* schemeName(AdvectScheme s) { return s == AdvectScheme::Upwind1 ? "Upwind1" : "Weno5Rk3"; }

// Runs the corrosion pipeline (advect, reinitialize) with a constant speed F for `travelCells`
// cells of normal travel, in outer steps of `stepCells` cells each. Returns the measured radius
// minus the exact one, in cells.
double sphereRadiusError(AdvectScheme scheme, float r0Cells, float travelCells, float stepCells,
                         float speed, AdvectResult* lastResult = nullptr) {
    LevelSet ls = makeSphere(kN, kH, kCentre, r0Cells * kH);
    ScalarGrid F(ls.shape(), speed);
    AdvectSettings settings;
    settings.scheme = scheme;
    const float dt = stepCells * kH / std::abs(speed);
    const int steps = int(std::lround(travelCells / stepCells));
    for (int s = 0; s < steps; ++s) {
        const AdvectResult res = advectNormal(F, dt, settings, &ls);
        if (lastResult) *lastResult = res;
        reinitialize(&ls);
    }
    EXPECT_EQ(checkLevelSet(ls), "") << schemeName(scheme);
    // Positive speed removes material: the radius shrinks by the travel distance.
    const double expected = (r0Cells - (speed > 0 ? 1.0 : -1.0) * travelCells) * kH;
    return (crossingRadius(ls.phi, kCentre) - expected) / kH;
}

TEST(Advect, ShrinkingSphereUpwind1) {
    const double err = sphereRadiusError(AdvectScheme::Upwind1, 16.0f, 10.0f, 0.5f, 0.1f);
    std::printf("Upwind1 shrink 16 -> 6 cells: radius error %+.4f cells\n", err);
    EXPECT_LT(std::abs(err), 0.5);  // the brief's bound: half a voxel after 10 voxels of travel
}

TEST(Advect, ShrinkingSphereWeno5Rk3) {
    const double err = sphereRadiusError(AdvectScheme::Weno5Rk3, 16.0f, 10.0f, 0.5f, 0.1f);
    std::printf("Weno5Rk3 shrink 16 -> 6 cells: radius error %+.4f cells\n", err);
    EXPECT_LT(std::abs(err), 0.5);  // the brief's bound: half a voxel after 10 voxels of travel
}

TEST(Advect, GrowingSphereBothSchemes) {
    // Negative speed deposits material: the sphere grows from 6 to 14 cells.
    for (AdvectScheme s : {AdvectScheme::Upwind1, AdvectScheme::Weno5Rk3}) {
        const double err = sphereRadiusError(s, 6.0f, 8.0f, 0.5f, -0.1f);
        std::printf("%s grow 6 -> 14 cells: radius error %+.4f cells\n", schemeName(s), err);
        EXPECT_LT(std::abs(err), 0.5) << schemeName(s);
    }
}

TEST(Advect, SeveralSubstepsPerCallRetrackTheBand) {
    // 3 cells per call = 6 sub-steps at cfl 0.5: the band is re-tracked between sub-steps.
    AdvectResult res;
    const double err = sphereRadiusError(AdvectScheme::Weno5Rk3, 16.0f, 9.0f, 3.0f, 0.1f, &res);
    std::printf("Weno5Rk3 3-cell calls: %d substeps, %d retracks, radius error %+.4f cells\n",
                res.substeps, res.retracks, err);
    EXPECT_EQ(res.substeps, 6);
    EXPECT_GT(res.retracks, 0);
    EXPECT_FALSE(res.capHit);
    EXPECT_LT(std::abs(err), 0.5);
}

TEST(Advect, SubstepCapIsReported) {
    LevelSet ls = makeSphere(kN, kH, kCentre, 14.0f * kH);
    ScalarGrid F(ls.shape(), 0.1f);
    AdvectSettings settings;
    settings.maxSubsteps = 3;
    const float dt = 4.0f * kH / 0.1f;  // 4 cells = 8 sub-steps wanted
    const AdvectResult res = advectNormal(F, dt, settings, &ls);
    EXPECT_TRUE(res.capHit);
    EXPECT_EQ(res.substeps, 3);
    // Each capped sub-step keeps its CFL size: 3 * 0.5 cells of travel.
    EXPECT_NEAR(res.timeAdvanced, 1.5f * kH / 0.1f, 1e-6f);
}

TEST(Advect, ZeroSpeedLeavesPhiBitwiseUnchanged) {
    for (AdvectScheme s : {AdvectScheme::Upwind1, AdvectScheme::Weno5Rk3}) {
        LevelSet ls = makeSphere(kN, kH, kCentre, 12.0f * kH);
        ls.bricks.clearAll(BrickMask::Dirty);
        const ScalarGrid before = ls.phi;
        ScalarGrid F(ls.shape(), 0.0f);
        AdvectSettings settings;
        settings.scheme = s;
        const AdvectResult res = advectNormal(F, 0.01f, settings, &ls);
        EXPECT_EQ(res.substeps, 0);
        EXPECT_TRUE(bitwiseEqual(before, ls.phi)) << schemeName(s);
        EXPECT_EQ(ls.bricks.count(BrickMask::Dirty), 0) << schemeName(s);
    }
}

TEST(Advect, DirtyBricksOnlyWhereTheSurfaceMoves) {
    for (AdvectScheme s : {AdvectScheme::Upwind1, AdvectScheme::Weno5Rk3}) {
        LevelSet ls = makeSphere(kN, kH, kCentre, 12.0f * kH);
        ls.bricks.clearAll(BrickMask::Dirty);
        // Speed only on the +x half: bricks entirely in the -x half (beyond the 3-cell stencil)
        // must stay clean, as must every brick away from the surface.
        ScalarGrid F(ls.shape(), 0.0f);
        const int half = kN / 2;
        for (int k = 0; k < kN; ++k)
            for (int j = 0; j < kN; ++j)
                for (int i = half; i < kN; ++i) F.at(i, j, k) = 0.05f;
        const ScalarGrid before = ls.phi;
        AdvectSettings settings;
        settings.scheme = s;
        advectNormal(F, 0.5f * kH / 0.05f, settings, &ls);
        int64_t dirty = 0;
        for (int64_t b = 0; b < ls.bricks.brickCount(); ++b) {
            if (!ls.bricks.dirty(b)) continue;
            ++dirty;
            EXPECT_TRUE(ls.bricks.active(b)) << "dirty brick away from the surface: " << b;
            Vec3i lo, hi;
            ls.bricks.cellRange(b, &lo, &hi);
            EXPECT_GE(hi.x, half) << "dirty brick where F = 0: " << b;
        }
        EXPECT_GT(dirty, 0);
        // Cells with F = 0 keep their exact values.
        for (int k = 0; k < kN; ++k)
            for (int j = 0; j < kN; ++j)
                for (int i = 0; i < half; ++i)
                    ASSERT_EQ(before.at(i, j, k), ls.phi.at(i, j, k)) << schemeName(s);
    }
}

TEST(Advect, IdenticalForOneAndTwoThreads) {
    ThreadGuard guard;
    for (AdvectScheme scheme : {AdvectScheme::Upwind1, AdvectScheme::Weno5Rk3}) {
        auto run = [&](int threads) {
            setThreadCount(threads);
            LevelSet ls = makeSphere(48, 1.0f / 48, Vec3(0.51f, 0.48f, 0.5f), 0.33f);
            ScalarGrid F(ls.shape(), 0.0f);
            AdvectSettings settings;
            settings.scheme = scheme;
            for (int step = 0; step < 4; ++step) {
                // A spatially varying speed on the surface, extended over the band.
                for (int k = 0; k < 48; ++k)
                    for (int j = 0; j < 48; ++j)
                        for (int i = 0; i < 48; ++i) {
                            const Vec3 p = ls.shape().cellCenter(i, j, k);
                            F.at(i, j, k) = 0.1f * (1.0f + 0.6f * std::sin(11.0f * p.x + 5.0f * p.y));
                        }
                extendSpeed(ls, &F);
                advectNormal(F, 0.015f / 48 / 0.1f * 48, settings, &ls);  // ~1.5 cells: 3 sub-steps
                reinitialize(&ls);
            }
            return ls;
        };
        const LevelSet a = run(1);
        const LevelSet b = run(2);
        EXPECT_TRUE(bitwiseEqual(a.phi, b.phi)) << schemeName(scheme);
        EXPECT_EQ(brickFlags(a.bricks), brickFlags(b.bricks)) << schemeName(scheme);
    }
}

TEST(Advect, ExtendSpeedConstantStaysConstant) {
    LevelSet ls = makeSphere(kN, kH, kCentre, 12.0f * kH);
    ScalarGrid F(ls.shape(), -7.0f);  // garbage away from the surface
    for (int64_t n = 0; n < F.cellCount(); ++n)
        if (std::abs(ls.phi[n]) < kH) F[n] = 2.5f;
    extendSpeed(ls, &F);
    int64_t band = 0;
    for (int64_t n = 0; n < F.cellCount(); ++n) {
        if (std::abs(ls.phi[n]) >= ls.bandWidth()) continue;
        ++band;
        ASSERT_EQ(F[n], 2.5f) << "cell " << n;  // equal upwind values are kept exactly
    }
    EXPECT_GT(band, 1000);
}

TEST(Advect, ExtendSpeedIsConstantAlongNormals) {
    // F on the surface = the direction cosine y / r, which is constant along the sphere's normals.
    LevelSet ls = makeSphere(kN, kH, kCentre, 12.0f * kH);
    auto f = [&](const Vec3& p) { const Vec3 d = p - kCentre; return d.y / glm::length(d); };
    ScalarGrid F(ls.shape(), 0.0f);
    for (int k = 0; k < kN; ++k)
        for (int j = 0; j < kN; ++j)
            for (int i = 0; i < kN; ++i)
                if (std::abs(ls.phi.at(i, j, k)) < kH) F.at(i, j, k) = f(ls.shape().cellCenter(i, j, k));
    extendSpeed(ls, &F);
    double worst = 0;
    for (int k = 0; k < kN; ++k)
        for (int j = 0; j < kN; ++j)
            for (int i = 0; i < kN; ++i)
                if (std::abs(ls.phi.at(i, j, k)) < ls.bandWidth())
                    worst = std::max(worst, double(std::abs(F.at(i, j, k) - f(ls.shape().cellCenter(i, j, k)))));
    std::printf("extended y/r: max error %.4f\n", worst);
    // F changes by about 1/r = 1/12 per cell along the surface, so an error e means the value
    // came from e * 12 cells sideways. Observed 0.03 (a third of a cell at the band edge, from
    // first-order upwind averaging); 0.05 keeps that below two thirds of a cell.
    EXPECT_LT(worst, 0.05);
}

}  // namespace
}  // namespace corrode
