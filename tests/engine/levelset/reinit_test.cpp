#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>

#include "levelset/diagnostics.h"
#include "levelset/reinit.h"
#include "level_set_test_util.h"

namespace corrode {
namespace {

using namespace testutil;

// Thickness of a plate {|(p - c) . n| < halfThickness} measured from the zero crossings along
// grid columns in y: thickness = (y_top - y_bottom) * n.y. Only interior columns, `margin` cells
// from the x/z border. Returns the largest deviation from `expected` in cells.
double plateThicknessError(const LevelSet& ls, const Vec3& normal, double expected, int margin,
                           double* meanThickness) {
    const ScalarGrid& phi = ls.phi;
    const Vec3i n = phi.size();
    const float h = phi.spacing();
    double worst = 0, sum = 0;
    int count = 0;
    for (int k = margin; k < n.z - margin; ++k)
        for (int i = margin; i < n.x - margin; ++i) {
            std::vector<double> ys;
            for (int j = 0; j + 1 < n.y; ++j) {
                const float a = phi.at(i, j, k), b = phi.at(i, j + 1, k);
                if ((a < 0.0f) == (b < 0.0f)) continue;
                ys.push_back((j + 0.5 + a / (a - b)) * h);
            }
            if (ys.size() != 2) return 1e9;  // the plate broke or split
            const double t = (ys[1] - ys[0]) * normal.y;
            worst = std::max(worst, std::abs(t - expected) / h);
            sum += t;
            ++count;
        }
    *meanThickness = sum / count;
    return worst;
}

void plateSurvives(const Vec3& dir) {
    const int n = 32;
    const float h = 1.0f / n;
    const Vec3 nrm = glm::normalize(dir);
    const Vec3 c(0.5f, 0.5f + 0.3f * h, 0.5f);
    LevelSet ls(cubeShape(n, h));
    fillFromSdf([&](const Vec3& p) { return std::abs(glm::dot(p - c, nrm)) - h; }, &ls);
    double mean = 0;
    const double before = plateThicknessError(ls, nrm, 2.0 * h, 4, &mean);
    for (int it = 0; it < 100; ++it) reinitialize(&ls);
    const double after = plateThicknessError(ls, nrm, 2.0 * h, 4, &mean);
    ::testing::Test::RecordProperty("maxThicknessErrorBefore", std::to_string(before));
    ::testing::Test::RecordProperty("maxThicknessErrorAfter", std::to_string(after));
    // The brief's bound: a 2-voxel plate keeps its thickness within 0.25 voxel over 100 passes.
    EXPECT_LT(after, 0.25) << "mean thickness " << mean / h << " cells, before " << before;
    std::printf("plate dir (%g %g %g): max error before %.4f after %.4f cells, mean %.4f\n", dir.x,
                dir.y, dir.z, before, after, mean / h);
}

TEST(Reinit, AxisAlignedPlateKeepsThicknessOver100Passes) { plateSurvives(Vec3(0, 1, 0)); }

TEST(Reinit, TiltedPlateKeepsThicknessOver100Passes) { plateSurvives(Vec3(0.3f, 1.0f, 0.2f)); }

TEST(Reinit, SphereZeroCrossingDoesNotMove) {
    const int n = 40;
    const float h = 1.0f / n;
    const Vec3 c(0.5f + 0.13f * h, 0.5f - 0.21f * h, 0.5f + 0.07f * h);
    const float r = 12.0f * h;
    LevelSet ls = makeSphere(n, h, c, r);
    const std::vector<Vec3> before = zeroCrossings(ls.phi);
    // Radial motion of each edge crossing, in cells (motion along an edge that is nearly tangent
    // to the sphere overstates how far the surface moved).
    auto radialShift = [&](const std::vector<Vec3>& after, double* mean) {
        double worst = 0, sum = 0;
        for (size_t e = 0; e < before.size(); ++e) {
            const double d = (glm::length(after[e] - c) - glm::length(before[e] - c)) / h;
            worst = std::max(worst, std::abs(d));
            sum += d;
        }
        *mean = sum / double(before.size());
        return worst;
    };
    reinitialize(&ls);
    std::vector<Vec3> after = zeroCrossings(ls.phi);
    ASSERT_EQ(before.size(), after.size());  // no cell changes sign, so the same edges cross
    double mean1 = 0, mean100 = 0;
    const double shift1 = radialShift(after, &mean1);
    for (int it = 0; it < 99; ++it) reinitialize(&ls);
    after = zeroCrossings(ls.phi);
    ASSERT_EQ(before.size(), after.size());
    const double shift100 = radialShift(after, &mean100);
    std::printf("sphere radial crossing shift: 1 pass max %.5f mean %+.5f; 100 passes max %.5f "
                "mean %+.5f cells\n",
                shift1, mean1, shift100, mean100);
    // One pass: the interface estimate is second order, O(h^2 curvature); observed 0.012 cell
    // at r = 12 cells. 100 passes: the per-edge scale factors of neighbouring cells differ
    // slightly, so crossings wander (observed max 0.09, mean -0.013 cell).
    EXPECT_LT(shift1, 0.02);
    EXPECT_LT(std::abs(mean1), 0.005);
    EXPECT_LT(shift100, 0.15);
    EXPECT_LT(std::abs(mean100), 0.03);
    EXPECT_EQ(checkLevelSet(ls, 0.1f), "");  // observed |grad phi| 0.93 .. 1.06
}

TEST(Reinit, RestoresSignedDistanceFromDistortedField) {
    const int n = 40;
    const float h = 1.0f / n;
    const Vec3 c(0.5f + 0.13f * h, 0.5f, 0.5f - 0.3f * h);
    const float r = 11.0f * h;
    LevelSet ls(cubeShape(n, h));
    // Monotone distortion of the distance: same zero set, |grad phi| between 0.6 and 2.4.
    fillFromSdf(
        [&](const Vec3& p) {
            const float d = glm::length(p - c) - r;
            return d * (1.5f + 0.9f * std::sin(7.0f * p.x + 3.0f * p.z));
        },
        &ls);
    EXPECT_NE(checkLevelSet(ls), "");
    reinitialize(&ls);
    EXPECT_EQ(checkLevelSet(ls, 0.1f), "");  // observed |grad phi| 0.93 .. 1.06
    double worst = 0;
    const float w = ls.bandWidth();
    for (int k = 0; k < n; ++k)
        for (int j = 0; j < n; ++j)
            for (int i = 0; i < n; ++i) {
                const float exact = glm::length(ls.shape().cellCenter(i, j, k) - c) - r;
                if (std::abs(exact) > w - 1.5f * h) continue;  // band edge is clamped
                worst = std::max(worst, double(std::abs(ls.phi.at(i, j, k) - exact)) / h);
            }
    std::printf("distorted sphere: max |phi - sdf| in band %.4f cells\n", worst);
    // First-order eikonal solution from interface values estimated by linear interpolation of a
    // distorted field: O(h) errors; 0.25 cell is a generous bound for this radius (11 cells).
    EXPECT_LT(worst, 0.25);
}

TEST(Reinit, ExactSphereStaysCloseToAnalyticDistance) {
    const int n = 40;
    const float h = 1.0f / n;
    const Vec3 c(0.5f + 0.13f * h, 0.5f - 0.2f * h, 0.5f + 0.4f * h);
    const float r = 12.0f * h;
    LevelSet ls = makeSphere(n, h, c, r);
    reinitialize(&ls);
    double worst = 0;
    const float w = ls.bandWidth();
    for (int k = 0; k < n; ++k)
        for (int j = 0; j < n; ++j)
            for (int i = 0; i < n; ++i) {
                const float exact = glm::length(ls.shape().cellCenter(i, j, k) - c) - r;
                const float v = ls.phi.at(i, j, k);
                if (std::abs(exact) > w + h) {
                    ASSERT_EQ(std::abs(v), w);  // clamped beyond the band
                    ASSERT_EQ(v < 0.0f, exact < 0.0f);
                    continue;
                }
                if (std::abs(exact) > w - 1.5f * h) continue;
                worst = std::max(worst, double(std::abs(v - exact)) / h);
            }
    std::printf("exact sphere: max |phi - sdf| in band %.4f cells\n", worst);
    // First-order Godunov marching: error O(h) growing with distance; 0.15 cell observed bound.
    EXPECT_LT(worst, 0.15);
}

TEST(Reinit, ActiveFlagsMatchUpdateActiveBricksAndDirtyFollowsChanges) {
    const int n = 48;
    const float h = 1.0f / n;
    const Vec3 c(0.45f, 0.52f, 0.5f);
    LevelSet ls = makeSphere(n, h, c, 14.0f * h);
    // Grow the sphere by 1.3 cells inside the Active bricks only, as advection would, leaving the
    // Active flags of the old band.
    const LevelSet grown = makeSphere(n, h, c, 15.3f * h);
    for (int64_t b = 0; b < ls.bricks.brickCount(); ++b) {
        if (!ls.bricks.active(b)) continue;
        Vec3i lo, hi;
        ls.bricks.cellRange(b, &lo, &hi);
        for (int k = lo.z; k < hi.z; ++k)
            for (int j = lo.y; j < hi.y; ++j)
                for (int i = lo.x; i < hi.x; ++i) ls.phi.at(i, j, k) = grown.phi.at(i, j, k);
    }
    // Dirty exactly on the bricks holding a cell whose value changed.
    auto expectDirtyWhereChanged = [](const LevelSet& after, const ScalarGrid& before) {
        for (int64_t b = 0; b < after.bricks.brickCount(); ++b) {
            Vec3i lo, hi;
            after.bricks.cellRange(b, &lo, &hi);
            bool changed = false;
            for (int k = lo.z; k < hi.z; ++k)
                for (int j = lo.y; j < hi.y; ++j)
                    for (int i = lo.x; i < hi.x; ++i)
                        changed |= after.phi.at(i, j, k) != before.at(i, j, k);
            ASSERT_EQ(after.bricks.dirty(b), changed) << "brick " << b;
        }
    };
    ls.bricks.clearAll(BrickMask::Dirty);
    const ScalarGrid entry = ls.phi;
    reinitialize(&ls);
    LevelSet ref = ls;
    ref.updateActiveBricks();
    for (int64_t b = 0; b < ls.bricks.brickCount(); ++b)
        ASSERT_EQ(ls.bricks.active(b), ref.bricks.active(b)) << "brick " << b;
    EXPECT_GT(ls.bricks.count(BrickMask::Dirty), 0);
    expectDirtyWhereChanged(ls, entry);
    // A second pass over an already reinitialized field changes almost nothing.
    ls.bricks.clearAll(BrickMask::Dirty);
    const ScalarGrid once = ls.phi;
    reinitialize(&ls);
    expectDirtyWhereChanged(ls, once);
    double maxChange = 0, maxNearChange = 0;
    for (size_t e = 0; e < once.data().size(); ++e) {
        const double change = double(std::abs(once.data()[e] - ls.phi.data()[e])) / h;
        maxChange = std::max(maxChange, change);
        // Within bandCells - 1 of the surface the first pass had settled before it stopped.
        if (std::abs(once.data()[e]) < ls.bandWidth() - h) maxNearChange = std::max(maxNearChange, change);
    }
    std::printf("second pass: max change %.4f cells, %.4f within bandCells - 1\n", maxChange,
                maxNearChange);
    EXPECT_LT(maxChange, 0.05);  // the interface estimate is (nearly) a fixed point
    EXPECT_LT(maxNearChange, 0.02);
    EXPECT_EQ(checkLevelSet(ls, 0.1f), "");  // observed |grad phi| 0.93 .. 1.06
}

// A brick that the band spills into is swept in full from the sweep after it is added, also when
// nothing else moves (there is then no neighbour's change to pull its rows in). A plane's exact
// distance, with one brick below the interface wiped to -w and not Active, as a surface that moved
// toward it would leave it: its top cell layer lies within the band and must come back.
TEST(Reinit, BrickTheBandSpillsIntoIsSweptInFull) {
    const int n = 32;
    const float h = 1.0f / n;
    const float y0 = 0.5f + 2.3f * h;  // cells j = 15 sit 2.8 cells below the plane
    LevelSet ls(cubeShape(n, h), 3.0f);
    fillFromSdf([&](const Vec3& p) { return p.y - y0; }, &ls);
    const float w = ls.bandWidth();
    const int64_t brick = ls.bricks.brickIndex(1, 1, 1);  // cells 8..15 on every axis
    for (int k = 8; k < 16; ++k)
        for (int j = 8; j < 16; ++j)
            for (int i = 8; i < 16; ++i) ls.phi.at(i, j, k) = -w;
    ls.bricks.clear(brick, BrickMask::Active);
    reinitialize(&ls);
    EXPECT_TRUE(ls.bricks.active(brick));
    double worst = 0;
    for (int k = 8; k < 16; ++k)
        for (int i = 8; i < 16; ++i)
            worst = std::max(worst, double(std::abs(ls.phi.at(i, 15, k) - (-2.8f * h))) / h);
    std::printf("spilled brick: max error of its band cells %.4f cells\n", worst);
    EXPECT_LT(worst, 0.01);
    EXPECT_EQ(checkLevelSet(ls, 0.1f), "");  // observed |grad phi| 0.93 .. 1.06
}

// A distorted sphere (|grad phi| from 0.8 to 1.8) on 48^3 cells, reinitialized, shifted by 0.7
// cells and reinitialized again.
LevelSet reinitializedTwice(const Vec3& centre, float radius) {
    const int n = 48;
    const float h = 1.0f / n;
    LevelSet ls(cubeShape(n, h));
    fillFromSdf(
        [&](const Vec3& p) {
            const float d = glm::length(p - centre) - radius;
            return d * (1.3f + 0.5f * std::sin(9.0f * p.y));
        },
        &ls);
    reinitialize(&ls);
    for (float& v : ls.phi.data()) v = std::clamp(v + 0.7f * h, -ls.bandWidth(), ls.bandWidth());
    reinitialize(&ls);
    return ls;
}

TEST(Reinit, IdenticalForOneAndTwoThreads) {
    ThreadGuard guard;
    setThreadCount(1);
    const LevelSet a = reinitializedTwice(Vec3(0.5f, 0.47f, 0.52f), 0.3f);
    setThreadCount(2);
    const LevelSet b = reinitializedTwice(Vec3(0.5f, 0.47f, 0.52f), 0.3f);
    EXPECT_TRUE(bitwiseEqual(a.phi, b.phi));
    EXPECT_EQ(brickFlags(a.bricks), brickFlags(b.bricks));
}

// The 16-lane Jacobi sweeps (AVX-512, kernels.h) against the 8-lane ones, on a field far from a
// distance (the sweeps run to convergence and spill into new bricks; the band reaches the grid's
// border bricks): bit for bit the same.
TEST(Reinit, WideKernelsMatchNarrow) {
    if (!wideKernelsSupported()) GTEST_SKIP() << "this CPU has no AVX-512 (x86-64-v4)";
    WideKernelsGuard guard;
    setWideKernels(false);
    const LevelSet narrow = reinitializedTwice(Vec3(0.45f, 0.47f, 0.52f), 0.38f);
    setWideKernels(true);
    const LevelSet wide = reinitializedTwice(Vec3(0.45f, 0.47f, 0.52f), 0.38f);
    EXPECT_TRUE(bitwiseEqual(narrow.phi, wide.phi));
    EXPECT_EQ(brickFlags(narrow.bricks), brickFlags(wide.bricks));
}

}  // namespace
}  // namespace corrode
