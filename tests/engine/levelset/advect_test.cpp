#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <cstring>
#include <type_traits>
#include <vector>

#include "levelset/advect.h"
#include "levelset/brick_kernels.h"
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
    // WENO5's own bound (observed -0.14 cell); first-order upwind misses by -0.45 and fails it.
    EXPECT_LT(std::abs(err), 0.2);
}

TEST(Advect, GrowingSphereBothSchemes) {
    // Negative speed deposits material: the sphere grows from 6 to 14 cells.
    for (AdvectScheme s : {AdvectScheme::Upwind1, AdvectScheme::Weno5Rk3}) {
        const double err = sphereRadiusError(s, 6.0f, 8.0f, 0.5f, -0.1f);
        std::printf("%s grow 6 -> 14 cells: radius error %+.4f cells\n", schemeName(s), err);
        // Observed -0.37 (upwind) and -0.10 (WENO5): each scheme its own bound.
        EXPECT_LT(std::abs(err), s == AdvectScheme::Upwind1 ? 0.5 : 0.2) << schemeName(s);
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
    EXPECT_LT(std::abs(err), 0.2);  // observed -0.07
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

// A textbook scalar version of one Weno5Rk3 sub-step (Osher-Fedkiw eqs. 3.28-3.35 with the
// weights omega_k = alpha_k / sum alpha, alpha_k = c_k / (S_k + eps)^2; Shu-Osher RK3 with each
// stage clamped to the band; only cells with |phi0| < w move; constant extrapolation past the
// grid). The engine's kernels reorder the arithmetic; they must agree up to rounding.
namespace reference {

float weno5(float v1, float v2, float v3, float v4, float v5) {
    const double p1 = v1 / 3.0 - 7.0 * v2 / 6.0 + 11.0 * v3 / 6.0;
    const double p2 = -v2 / 6.0 + 5.0 * v3 / 6.0 + v4 / 3.0;
    const double p3 = v3 / 3.0 + 5.0 * v4 / 6.0 - v5 / 6.0;
    const double s1 = 13.0 / 12.0 * (v1 - 2.0 * v2 + v3) * (v1 - 2.0 * v2 + v3) +
                      0.25 * (v1 - 4.0 * v2 + 3.0 * v3) * (v1 - 4.0 * v2 + 3.0 * v3);
    const double s2 = 13.0 / 12.0 * (v2 - 2.0 * v3 + v4) * (v2 - 2.0 * v3 + v4) +
                      0.25 * (v2 - v4) * (v2 - v4);
    const double s3 = 13.0 / 12.0 * (v3 - 2.0 * v4 + v5) * (v3 - 2.0 * v4 + v5) +
                      0.25 * (3.0 * v3 - 4.0 * v4 + v5) * (3.0 * v3 - 4.0 * v4 + v5);
    const double eps = 1e-6;
    const double a1 = 0.1 / ((s1 + eps) * (s1 + eps)), a2 = 0.6 / ((s2 + eps) * (s2 + eps)),
                 a3 = 0.3 / ((s3 + eps) * (s3 + eps));
    return float((a1 * p1 + a2 * p2 + a3 * p3) / (a1 + a2 + a3));
}

// F |grad phi| at (i, j, k) with the Godunov Hamiltonian.
float rate(const ScalarGrid& phi, const ScalarGrid& F, int i, int j, int k) {
    const float h = phi.spacing();
    const float f = F.at(i, j, k);
    double g2 = 0.0;
    for (int axis = 0; axis < 3; ++axis) {
        float v[7];
        for (int o = -3; o <= 3; ++o) {
            Vec3i c(i, j, k);
            c[axis] += o;
            v[o + 3] = phi.clamped(c.x, c.y, c.z);
        }
        float e[6];
        for (int m = 0; m < 6; ++m) e[m] = (v[m + 1] - v[m]) / h;  // slopes
        const double dm = weno5(e[0], e[1], e[2], e[3], e[4]);
        const double dp = weno5(e[5], e[4], e[3], e[2], e[1]);
        if (f > 0.0f)
            g2 += std::max(std::pow(std::min(dm, 0.0), 2), std::pow(std::max(dp, 0.0), 2));
        else
            g2 += std::max(std::pow(std::max(dm, 0.0), 2), std::pow(std::min(dp, 0.0), 2));
    }
    return float(f * std::sqrt(g2));
}

void substep(const ScalarGrid& F, float dt, float w, ScalarGrid* phi) {
    const ScalarGrid phi0 = *phi;
    const Vec3i n = phi->size();
    ScalarGrid cur = phi0;
    for (int stage = 0; stage < 3; ++stage) {
        ScalarGrid next = cur;
        for (int k = 0; k < n.z; ++k)
            for (int j = 0; j < n.y; ++j)
                for (int i = 0; i < n.x; ++i) {
                    const float base = phi0.at(i, j, k);
                    if (!(std::abs(base) < w)) continue;
                    const double kk = double(dt) * rate(cur, F, i, j, k);
                    const double now = cur.at(i, j, k);
                    double v;
                    if (stage == 0) v = base + kk;
                    else if (stage == 1) v = 0.75 * base + 0.25 * (now + kk);
                    else v = base / 3.0 + 2.0 / 3.0 * (now + kk);
                    next.at(i, j, k) = float(std::clamp(v, double(-w), double(w)));
                }
        cur = next;
    }
    *phi = cur;
}

}  // namespace reference

// A bumpy sphere (not a distance, with cusps where the bumps meet the clamp) cut by a plane, on
// a grid that is not a whole number of bricks, reaching the grid border, and a speed that
// removes material on one side and deposits it on the other. Lengths scale with h (cells).
struct BumpyCase {
    LevelSet ls;
    ScalarGrid F;
    float dt = 0;  // one sub-step at the default CFL number 0.5
};
BumpyCase makeBumpyCase(float h) {
    constexpr int kNx = 29, kNy = 22, kNz = 25;
    BumpyCase c;
    c.ls.reset(GridShape{Vec3i(kNx, kNy, kNz), Vec3(0.0f), h}, 3.0f);
    const float w = c.ls.bandWidth();
    c.F.reset(c.ls.shape(), 0.0f);
    float maxF = 0.0f;
    for (int k = 0; k < kNz; ++k)
        for (int j = 0; j < kNy; ++j)
            for (int i = 0; i < kNx; ++i) {
                const Vec3 p = c.ls.shape().cellCenter(i, j, k) / h;  // in cells
                const float ball = glm::length(p - Vec3(13.7f, 10.5f, 12.5f)) - 8.2f +
                                   0.5f * std::sin(0.9f * p.x) * std::sin(0.7f * p.y + 0.1f * p.z);
                const float d = std::max(ball, 5.0f - p.z) * h;  // cut by the plane z = 5 cells
                c.ls.phi.at(i, j, k) = std::clamp(d, -w, w);
                // Speed in cells per second times h: the same motion in cells at every scale.
                const float f = 0.1f * (0.3f + std::sin(0.36f * p.x - 0.16f * p.y)) * h;
                c.F.at(i, j, k) = f;
                if (std::abs(d) < w) maxF = std::max(maxF, std::abs(f));
            }
    c.ls.updateActiveBricks();
    c.dt = 0.45f * h / maxF;
    return c;
}

TEST(Advect, Weno5Rk3MatchesATextbookScalarStep) {
    constexpr float h = 0.04f;
    BumpyCase c = makeBumpyCase(h);
    const ScalarGrid start = c.ls.phi;
    ScalarGrid expected = start;
    reference::substep(c.F, c.dt, c.ls.bandWidth(), &expected);
    AdvectSettings settings;
    settings.scheme = AdvectScheme::Weno5Rk3;
    const AdvectResult res = advectNormal(c.F, c.dt, settings, &c.ls);
    ASSERT_EQ(res.substeps, 1);
    double worst = 0.0, moved = 0.0;
    const std::vector<float>& got = c.ls.phi.data();
    const std::vector<float>& want = expected.data();
    for (size_t i = 0; i < got.size(); ++i) {
        worst = std::max(worst, double(std::abs(got[i] - want[i])));
        moved = std::max(moved, double(std::abs(want[i] - start.data()[i])));
    }
    std::printf("Weno5Rk3 against the scalar reference: max difference %.3g cells (largest move %.3f cells)\n",
                worst / h, moved / h);
    EXPECT_GT(moved, 0.3 * h);  // the step does move the surface
    EXPECT_LT(worst, 1e-5 * h);
}

TEST(Advect, RowsWhoseBandHoldsNoSpeedAreLeftOutAndStayBitwise) {
    // Erosion's speed is 0 on most of a band (under tau_c, dry): the rows whose band cells all
    // hold F == 0 are left out of the stages (gatherBand). They must stay bitwise as they were,
    // and the rest still match the textbook step (which visits every band cell), over two
    // sub-steps (the second reads F from the slots) on a grid cut by its border.
    constexpr float h = 0.04f;
    BumpyCase c = makeBumpyCase(h);
    const Vec3i n = c.ls.phi.size();
    int64_t zeroRows = 0, liveRows = 0;
    for (int k = 0; k < n.z; ++k)
        for (int j = 0; j < n.y; ++j) {
            // F == 0 on x < 14 (whole rows of bricks) and on every third y-row
            for (int i = 0; i < n.x; ++i)
                if (i < 14 || j % 3 == 0) c.F.at(i, j, k) = 0.0f;
            (j % 3 == 0 ? zeroRows : liveRows) += 1;
        }
    const ScalarGrid start = c.ls.phi;
    ScalarGrid expected = start;
    for (int sub = 0; sub < 2; ++sub) reference::substep(c.F, c.dt, c.ls.bandWidth(), &expected);
    AdvectSettings settings;
    settings.scheme = AdvectScheme::Weno5Rk3;
    settings.retrackCells = 0.0f;  // the two sub-steps on one band, as the reference
    const AdvectResult res = advectNormal(c.F, 2.0f * c.dt, settings, &c.ls);
    ASSERT_EQ(res.substeps, 2);
    const float w = c.ls.bandWidth();
    double worst = 0.0, moved = 0.0;
    int64_t heldCells = 0, heldChanged = 0;
    for (int k = 0; k < n.z; ++k)
        for (int j = 0; j < n.y; ++j)
            for (int i = 0; i < n.x; ++i) {
                const float got = c.ls.phi.at(i, j, k), was = start.at(i, j, k);
                if (c.F.at(i, j, k) == 0.0f && std::abs(was) < w) {
                    ++heldCells;
                    heldChanged += std::memcmp(&got, &was, sizeof(float)) != 0;
                }
                worst = std::max(worst, double(std::abs(got - expected.at(i, j, k))));
                moved = std::max(moved, double(std::abs(got - was)));
            }
    std::printf("F == 0 on %lld of %lld y-rows and x < 14: %lld band cells with F == 0, %lld changed; "
                "max difference to the scalar reference %.3g cells (largest move %.3f cells)\n",
                (long long)zeroRows, (long long)(zeroRows + liveRows), (long long)heldCells,
                (long long)heldChanged, worst / h, moved / h);
    EXPECT_GT(heldCells, 1000);
    EXPECT_EQ(heldChanged, 0);
    EXPECT_GT(moved, 0.3 * h);
    EXPECT_LT(worst, 1e-5 * h);
}

TEST(Advect, Weno5Rk3DoesNotDependOnTheUnitOfLength) {
    // The same shape and motion in cells, with voxels of 4 cm and of 0.1 mm: the results in cells
    // agree up to rounding (WENO's epsilon scales with the voxel).
    AdvectSettings settings;
    settings.scheme = AdvectScheme::Weno5Rk3;
    BumpyCase big = makeBumpyCase(0.04f), small = makeBumpyCase(1e-4f);
    advectNormal(big.F, big.dt, settings, &big.ls);
    advectNormal(small.F, small.dt, settings, &small.ls);
    double worst = 0.0;
    for (size_t i = 0; i < big.ls.phi.data().size(); ++i)
        worst = std::max(worst, std::abs(double(big.ls.phi.data()[i]) / 0.04 -
                                         double(small.ls.phi.data()[i]) / 1e-4));
    std::printf("Weno5Rk3 at 4 cm and 0.1 mm voxels: max difference %.3g cells\n", worst);
    EXPECT_LT(worst, 1e-4);
}

// A sphere on 48^3 cells corroded for `steps` steps at a spatially varying speed (extended over
// the band), each moving the surface by up to about 1.2 cells in 3 sub-steps, and reinitialized
// after each.
LevelSet corrodedSphere(AdvectScheme scheme, const Vec3& centre, float radius, int steps) {
    LevelSet ls = makeSphere(48, 1.0f / 48, centre, radius);
    ScalarGrid F(ls.shape(), 0.0f);
    AdvectSettings settings;
    settings.scheme = scheme;
    for (int step = 0; step < steps; ++step) {
        for (int k = 0; k < 48; ++k)
            for (int j = 0; j < 48; ++j)
                for (int i = 0; i < 48; ++i) {
                    const Vec3 p = ls.shape().cellCenter(i, j, k);
                    F.at(i, j, k) = 0.1f * (1.0f + 0.6f * std::sin(11.0f * p.x + 5.0f * p.y));
                }
        extendSpeed(ls, &F);
        advectNormal(F, 0.15f, settings, &ls);
        reinitialize(&ls);
    }
    return ls;
}

TEST(Advect, IdenticalForOneAndTwoThreads) {
    ThreadGuard guard;
    for (AdvectScheme scheme : {AdvectScheme::Upwind1, AdvectScheme::Weno5Rk3}) {
        setThreadCount(1);
        const LevelSet a = corrodedSphere(scheme, Vec3(0.51f, 0.48f, 0.5f), 0.33f, 4);
        setThreadCount(2);
        const LevelSet b = corrodedSphere(scheme, Vec3(0.51f, 0.48f, 0.5f), 0.33f, 4);
        EXPECT_TRUE(bitwiseEqual(a.phi, b.phi)) << schemeName(scheme);
        EXPECT_EQ(brickFlags(a.bricks), brickFlags(b.bricks)) << schemeName(scheme);
    }
}

// The 16-lane kernels (AVX-512, kernels.h) against the 8-lane ones, advection and
// reinitialization together: every lane does the same arithmetic, so the fields agree bit for bit.
TEST(Advect, WideKernelsMatchNarrow) {
    if (!wideKernelsSupported()) GTEST_SKIP() << "this CPU has no AVX-512 (x86-64-v4)";
    WideKernelsGuard guard;
    for (AdvectScheme scheme : {AdvectScheme::Upwind1, AdvectScheme::Weno5Rk3}) {
        // Off-centre, so that the band reaches the grid's border bricks (gathered tiles).
        setWideKernels(false);
        const LevelSet narrow = corrodedSphere(scheme, Vec3(0.46f, 0.52f, 0.5f), 0.4f, 3);
        setWideKernels(true);
        const LevelSet wide = corrodedSphere(scheme, Vec3(0.46f, 0.52f, 0.5f), 0.4f, 3);
        EXPECT_TRUE(bitwiseEqual(narrow.phi, wide.phi)) << schemeName(scheme);
        EXPECT_EQ(brickFlags(narrow.bricks), brickFlags(wide.bricks)) << schemeName(scheme);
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

namespace corrode {
namespace {

// Order of accuracy on a smooth problem (issue 30): a signed-distance sphere moved by a constant
// normal speed stays a signed distance, phi(x, t) = phi0(x) + F t (F > 0 removes material), with
// no re-tracking (retrackCells 0) so only the scheme's error is measured. The max error over the
// cells within 1.5 h of the surface falls by the scheme's order when h halves: ~2 for first-order
// upwind, much more for WENO5 + RK3 (5th order in space, 3rd in time at a fixed CFL).
double smoothSphereError(AdvectScheme scheme, int n) {
    const float h = 1.0f / float(n);
    const Vec3 c(0.5f + 0.13f * h, 0.5f - 0.21f * h, 0.5f + 0.07f * h);
    const float r0 = 0.2f, speed = 0.1f, time = 0.4f;  // 4 cm of travel, radius 20 -> 16 cm
    LevelSet ls = makeSphere(n, h, c, r0, 6.0f);
    ScalarGrid F(ls.shape(), speed);
    AdvectSettings settings;
    settings.scheme = scheme;
    settings.cfl = 0.5f;
    settings.maxSubsteps = 1000;
    settings.retrackCells = 0.0f;
    const AdvectResult res = advectNormal(F, time, settings, &ls);
    EXPECT_FALSE(res.capHit);
    double worst = 0.0;
    const GridShape& s = ls.shape();
    for (int k = 0; k < s.size.z; ++k)
        for (int j = 0; j < s.size.y; ++j)
            for (int i = 0; i < s.size.x; ++i) {
                const Vec3 p = s.cellCenter(i, j, k);
                const double exact = double(glm::length(p - c)) - r0 + double(speed) * time;
                if (std::abs(exact) > 1.5 * h) continue;
                worst = std::max(worst, std::abs(double(ls.phi.at(i, j, k)) - exact));
            }
    return worst;
}

TEST(Advect, OrderOfAccuracyOnASmoothSphere) {
    for (AdvectScheme scheme : {AdvectScheme::Upwind1, AdvectScheme::Weno5Rk3}) {
        const double e32 = smoothSphereError(scheme, 24), e64 = smoothSphereError(scheme, 48);  // 4.8 and 9.6 cells of radius
        const double order = std::log2(e32 / e64);
        std::printf("%s: max error near the surface %.3e m at 24 cells, %.3e m at 48; observed order %.2f\n",
                    schemeName(scheme), e32, e64, order);
        if (scheme == AdvectScheme::Upwind1) {
            EXPECT_GT(order, 0.7);
            EXPECT_LT(order, 1.5);
        } else {
            EXPECT_GT(order, 3.5) << "WENO5 + RK3 degraded towards first order";  // observed 4.95
        }
    }
}

}  // namespace
}  // namespace corrode

namespace corrode {
namespace {

// brickSource gathers the tiles of bricks next to the grid border row by row: the same tile as
// brickSourcePlain (cell by cell, clamped indices), bitwise, for both borders, both halos and
// every brick of grids whose sizes are and are not multiples of the brick (random values of
// both signs).
TEST(Advect, BrickSourceTilesMatchThePlainGather) {
    for (const Vec3i n : {Vec3i(16, 16, 16), Vec3i(13, 9, 21), Vec3i(8, 3, 17), Vec3i(27, 19, 18)}) {
        std::vector<float> phi(size_t(n.x) * n.y * n.z);
        uint32_t state = 12345u;
        for (float& v : phi) {
            state = state * 1664525u + 1013904223u;
            v = float(int32_t(state >> 8) - (1 << 23)) / float(1 << 20);
        }
        int bricks = 0, differ = 0;
        for (int bz = 0; bz * kBrickSize < n.z; ++bz)
            for (int by = 0; by * kBrickSize < n.y; ++by)
                for (int bx = 0; bx * kBrickSize < n.x; ++bx) {
                    const Vec3i lo = Vec3i(bx, by, bz) * kBrickSize;
                    for (TileBorder border : {TileBorder::Clamp, TileBorder::Far}) {
                        auto compare = [&](auto halo) {
                            constexpr int kH = decltype(halo)::value;
                            constexpr int kT = kBrickSize + 2 * kH;
                            float a[kT * kT * kT], b[kT * kT * kT];
                            int64_t ay, az, by2, bz2;
                            const float* pa = brickSource<kH>(phi.data(), n, lo, border, 9.0f, a, &ay, &az);
                            const float* pb = brickSourcePlain<kH>(phi.data(), n, lo, border, 9.0f, b, &by2, &bz2);
                            ++bricks;
                            for (int z = -kH; z < kBrickSize + kH; ++z)
                                for (int y = -kH; y < kBrickSize + kH; ++y)
                                    for (int x = -kH; x < kBrickSize + kH; ++x) {
                                        // Cells past the grid are read only from a gathered tile.
                                        const bool inside = lo.x + x >= 0 && lo.x + x < n.x &&
                                                            lo.y + y >= 0 && lo.y + y < n.y &&
                                                            lo.z + z >= 0 && lo.z + z < n.z;
                                        if (pa != a + kH + kT * (kH + kT * kH) && !inside) continue;
                                        const float va = pa[x + ay * y + az * z];
                                        const float vb = pb[x + by2 * y + bz2 * z];
                                        differ += std::memcmp(&va, &vb, sizeof(float)) != 0;
                                    }
                        };
                        compare(std::integral_constant<int, 2>{});
                        compare(std::integral_constant<int, 3>{});
                    }
                }
        std::printf("grid %d x %d x %d: %d tiles, %d cells differ\n", n.x, n.y, n.z, bricks, differ);
        EXPECT_EQ(differ, 0);
    }
}

// NormalShift's vector row move (brick_kernels.h, shiftRow) against its plain loop: random rows
// with cells at and past the band's edges, signed zeros, zero speeds and speeds that carry a
// cell past the band, every value and moved bit the same.
TEST(Advect, ShiftRowMatchesThePlainLoop) {
    uint32_t state = 987654u;
    auto next = [&] {
        state = state * 1664525u + 1013904223u;
        return float(int32_t(state >> 8) - (1 << 23)) / float(1 << 23);  // [-1, 1)
    };
    const float w = 0.3f;
    int rows = 0, differ = 0, movedCells = 0;
    for (int r = 0; r < 20000; ++r) {
        float p[kBrickSize], f[kBrickSize];
        for (int x = 0; x < kBrickSize; ++x) {
            const float u = next();
            p[x] = u * 0.4f;
            if (r % 7 == 0 && x % 3 == 0) p[x] = (u < 0.0f ? -w : w);
            if (r % 11 == 0 && x == 2) p[x] = -0.0f;
            f[x] = next();
            if (r % 5 == 0 && x % 2 == 0) f[x] = 0.0f;
        }
        const float dt = r % 3 == 0 ? 0.5f : 0.01f * float(1 + r % 13);
        float a[kBrickSize], b[kBrickSize];
        std::memcpy(a, p, sizeof(a));
        std::memcpy(b, p, sizeof(b));
        const uint32_t ma = shiftRow(a, f, dt, w), mb = shiftRowPlain(b, f, dt, w);
        ++rows;
        differ += std::memcmp(a, b, sizeof(a)) != 0 || ma != mb;
        movedCells += __builtin_popcount(mb);
    }
    std::printf("%d rows, %d cells moved, %d rows differ\n", rows, movedCells, differ);
    EXPECT_GT(movedCells, 10000);
    EXPECT_EQ(differ, 0);
}

// brickSource with tileRows (the redistancing gathers only the rows it reads): the rows asked
// for match the plain gather, and tileRowsRead marks every row a +-2 (the sweeps) or +-1 (the
// interface cells) stencil of the visited rows reads, no more (brute force over random masks).
TEST(Advect, BrickSourceGathersTheRowsASweepReads) {
    constexpr int kH = 2, kT = kBrickSize + 2 * kH;
    uint64_t state = 0x9e3779b97f4a7c15ull;
    auto next = [&] {
        state ^= state << 13;
        state ^= state >> 7;
        state ^= state << 17;
        return state;
    };
    int masks = 0, missing = 0, extra = 0;
    for (int m = 0; m < 2000; ++m) {
        uint64_t rows = next();
        if (m % 3 == 1) rows &= next() & next();  // sparse
        if (m % 7 == 0) rows = uint64_t(1) << (m % 64);
        for (int reach = 1; reach <= kH; ++reach) {  // the sweeps' +-2, step 1's +-1
            uint16_t tileRows[kT];
            if (reach == 1) tileRowsRead<kH, 1>(rows, tileRows);
            else tileRowsRead<kH>(rows, tileRows);
            bool need[kT][kT] = {};
            for (int r = 0; r < 64; ++r) {
                if (!((rows >> r) & 1)) continue;
                const int y = r % kBrickSize + kH, z = r / kBrickSize + kH;
                for (int d = -reach; d <= reach; ++d) {
                    need[z][y + d] = true;
                    need[z + d][y] = true;
                }
            }
            for (int z = 0; z < kT; ++z)
                for (int y = 0; y < kT; ++y) {
                    const bool marked = (tileRows[z] >> y) & 1;
                    missing += need[z][y] && !marked;
                    extra += marked && !need[z][y];
                }
            ++masks;
        }
    }
    std::printf("%d row masks: %d stencil rows not marked, %d marked beyond the stencil\n", masks,
                missing, extra);
    EXPECT_EQ(missing, 0);
    EXPECT_EQ(extra, 0);

    const Vec3i n(19, 13, 11);
    std::vector<float> phi(size_t(n.x) * n.y * n.z);
    uint32_t s32 = 777u;
    for (float& v : phi) {
        s32 = s32 * 1664525u + 1013904223u;
        v = float(int32_t(s32 >> 8) - (1 << 23)) / float(1 << 20);
    }
    int rowsCompared = 0, differ = 0;
    for (int bz = 0; bz * kBrickSize < n.z; ++bz)
        for (int by = 0; by * kBrickSize < n.y; ++by)
            for (int bx = 0; bx * kBrickSize < n.x; ++bx) {
                const Vec3i lo = Vec3i(bx, by, bz) * kBrickSize;
                const uint64_t rows = next() & next();
                uint16_t tileRows[kT];
                tileRowsRead<kH>(rows, tileRows);
                float a[kT * kT * kT], b[kT * kT * kT];
                int64_t ay, az, by2, bz2;
                const float* pa = brickSource<kH>(phi.data(), n, lo, TileBorder::Far, 9.0f, a, &ay, &az, tileRows);
                const float* pb = brickSourcePlain<kH>(phi.data(), n, lo, TileBorder::Far, 9.0f, b, &by2, &bz2);
                ASSERT_EQ(pa, a + kH + kT * (kH + kT * kH));  // every brick of this grid is a tile
                for (int z = 0; z < kT; ++z)
                    for (int y = 0; y < kT; ++y) {
                        if (!((tileRows[z] >> y) & 1)) continue;
                        ++rowsCompared;
                        differ += std::memcmp(pa + ay * (y - kH) + az * (z - kH) - kH,
                                              pb + by2 * (y - kH) + bz2 * (z - kH) - kH,
                                              sizeof(float) * kT) != 0;
                    }
            }
    std::printf("%d tile rows compared, %d differ\n", rowsCompared, differ);
    EXPECT_GT(rowsCompared, 100);
    EXPECT_EQ(differ, 0);
}

}  // namespace
}  // namespace corrode
