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

// ReinitScratch::held (a partial redistancing, as moveSurface and the acid's restricted steps
// run it): a tilted plane distorted (|grad phi| 1.6) on the bricks x < 16 only, the band's other
// bricks held and not Active. The held bricks keep their phi and flags bitwise, are never
// visited nor spilled into (without held the band spills into 15 bricks there), and the swept
// half, reading the held half's values across the face, comes back to the plane's distance.
TEST(Reinit, HeldBricksAreReadButNeverWrittenOrSpilledInto) {
    const int n = 32;
    const float h = 1.0f / n;
    const Vec3 normal = glm::normalize(Vec3(0.15f, 1.0f, 0.1f));
    const float d0 = 0.5f + 0.3f * h;
    auto plane = [&](const Vec3& p) { return glm::dot(normal, p) - d0; };
    for (int hold = 0; hold < 2; ++hold) {
        LevelSet ls(cubeShape(n, h), 3.0f);
        fillFromSdf(plane, &ls);
        ls.updateActiveBricks();
        for (int k = 0; k < n; ++k)
            for (int j = 0; j < n; ++j)
                for (int i = 0; i < 16; ++i) ls.phi.at(i, j, k) *= 1.6f;
        const ScalarGrid entry = ls.phi;
        ReinitScratch scratch;
        scratch.held.assign(size_t(ls.bricks.brickCount()), 0);
        int64_t heldCount = 0;
        for (int64_t b = 0; b < ls.bricks.brickCount(); ++b) {
            if (!ls.bricks.active(b) || ls.bricks.brickCoord(b).x < 2) continue;
            ls.bricks.clear(b, BrickMask::Active | BrickMask::Dirty);
            scratch.held[size_t(b)] = uint8_t(hold);
            ++heldCount;
        }
        const BrickMask flags = ls.bricks;
        reinitialize(&ls, &scratch);
        int64_t visited = 0;  // bricks x >= 16 the sweeps visited
        for (int64_t b : scratch.bricks) visited += ls.bricks.brickCoord(b).x >= 2;
        int64_t changed = 0;  // cells x >= 16 whose phi changed
        double worst = 0.0, seam = 0.0;  // cells x < 13 / 13..15 within 2 cells of the plane: error, cells
        for (int k = 0; k < n; ++k)
            for (int j = 0; j < n; ++j)
                for (int i = 0; i < n; ++i) {
                    const float v = ls.phi.at(i, j, k);
                    if (i >= 16) {
                        changed += v != entry.at(i, j, k);
                        continue;
                    }
                    const float d = plane(ls.shape().cellCenter(i, j, k));
                    if (std::abs(d) < 2.0f * h && i > 0 && k > 0 && k < n - 1) {
                        double& e = i < 13 ? worst : seam;
                        e = std::max(e, double(std::abs(v - d)) / h);
                    }
                }
        std::printf("held %d: %lld band bricks x >= 16, %lld visited, %lld cells changed there; "
                    "swept half's largest error within 2 cells %.4f cells (x < 13), %.4f (x 13..15)\n",
                    hold, (long long)heldCount, (long long)visited, (long long)changed, worst, seam);
        if (hold) {
            // (At the seam the interface cells' gradients straddle the distortion's step.)
            EXPECT_LT(worst, 0.01);
            EXPECT_LT(seam, 0.15);
            EXPECT_EQ(visited, 0);
            EXPECT_EQ(changed, 0);
            for (int64_t b = 0; b < ls.bricks.brickCount(); ++b) {
                if (ls.bricks.brickCoord(b).x >= 2) {
                    ASSERT_EQ(ls.bricks.flags(b), flags.flags(b)) << b;
                }
            }
        } else {
            EXPECT_GT(visited, 0);  // what held prevents: the band spills into them
        }
    }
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

namespace corrode {
namespace {

// A plain scalar reference of reinitialize() (reinit.h steps 1 and 2), written from the header's
// description over the whole grid, cell by cell, with none of the brick, row or lane machinery:
// the interface cells' distance estimates and common edge scale factors, then Jacobi sweeps of
// the second-order Godunov update (monotone after ceil(bandCells) sweeps) run to convergence.
// The vectorized kernels are checked against it.
ScalarGrid plainReinit(const LevelSet& ls) {
    const ScalarGrid& phi = ls.phi;
    const Vec3i n = phi.size();
    const float h = ls.spacing(), w = ls.bandWidth();
    auto at = [&](const ScalarGrid& g, int i, int j, int k) {
        return g.at(std::clamp(i, 0, n.x - 1), std::clamp(j, 0, n.y - 1), std::clamp(k, 0, n.z - 1));
    };
    const int off[6][3] = {{-1, 0, 0}, {1, 0, 0}, {0, -1, 0}, {0, 1, 0}, {0, 0, -1}, {0, 0, 1}};
    // Step 1: d = |phi| h / sqrt(sum over axes of the steeper one-sided descent toward the
    // interface, squared), on interface cells.
    ScalarGrid d(phi.shape(), 0.0f);
    std::vector<uint8_t> iface(size_t(phi.cellCount()), 0);
    for (int k = 0; k < n.z; ++k)
        for (int j = 0; j < n.y; ++j)
            for (int i = 0; i < n.x; ++i) {
                const float pc = phi.at(i, j, k), ac = std::abs(pc);
                const bool inside = pc < 0.0f;
                float g2 = 0.0f;
                bool cross = false;
                for (int a = 0; a < 3; ++a) {
                    const float pm = at(phi, i - (a == 0), j - (a == 1), k - (a == 2));
                    const float pp = at(phi, i + (a == 0), j + (a == 1), k + (a == 2));
                    const bool om = (pm < 0.0f) != inside, op = (pp < 0.0f) != inside;
                    const float dm = om ? ac + std::abs(pm) : ac - std::abs(pm);
                    const float dp = op ? ac + std::abs(pp) : ac - std::abs(pp);
                    const float best = std::max(std::max(dm, dp), 0.0f);
                    g2 += best * best;
                    cross = cross || om || op;
                }
                if (!cross) continue;
                iface[size_t(phi.index(i, j, k))] = 1;
                d.at(i, j, k) = g2 > 0.0f ? ac * h / std::sqrt(g2) : 0.0f;
            }
    ScalarGrid out = phi;
    for (int k = 0; k < n.z; ++k)
        for (int j = 0; j < n.y; ++j)
            for (int i = 0; i < n.x; ++i) {
                if (!iface[size_t(phi.index(i, j, k))]) {
                    const float v = std::min(std::abs(phi.at(i, j, k)), w);
                    out.at(i, j, k) = phi.at(i, j, k) < 0.0f ? -v : v;
                    continue;
                }
                const float pc = phi.at(i, j, k), ac = std::abs(pc);
                float sum = 0.0f, count = 0.0f;
                for (const auto& o : off) {
                    const int a = i + o[0], b = j + o[1], c = k + o[2];
                    const float pn = at(phi, a, b, c);
                    if ((pn < 0.0f) == (pc < 0.0f)) continue;
                    const float den = ac + std::abs(pn);
                    sum += (d.at(i, j, k) + at(d, a, b, c)) / (den > 0.0f ? den : 1.0f);
                    count += 1.0f;
                }
                const float v = std::min(ac * sum / std::max(count, 1.0f), w);
                out.at(i, j, k) = pc < 0.0f ? -v : v;
            }
    // Step 2: Jacobi sweeps of sum_a alpha_a (u - beta_a)^2 = h^2 over the upwind axes, u = |phi|.
    const int monotoneAfter = int(std::ceil(ls.bandCells));
    for (int sweep = 0; sweep < 1000; ++sweep) {
        ScalarGrid next = out;
        float moved = 0.0f;
        for (int k = 0; k < n.z; ++k)
            for (int j = 0; j < n.y; ++j)
                for (int i = 0; i < n.x; ++i) {
                    if (iface[size_t(phi.index(i, j, k))]) continue;
                    const float pc = out.at(i, j, k);
                    const float s = pc < 0.0f ? -1.0f : 1.0f;
                    float alpha[3], beta[3];
                    for (int a = 0; a < 3; ++a) {
                        const int di = a == 0, dj = a == 1, dk = a == 2;
                        const float m1 = s * at(out, i - di, j - dj, k - dk), p1 = s * at(out, i + di, j + dj, k + dk);
                        const float m2 = s * at(out, i - 2 * di, j - 2 * dj, k - 2 * dk);
                        const float p2 = s * at(out, i + 2 * di, j + 2 * dj, k + 2 * dk);
                        const float u1 = m1 <= p1 ? m1 : p1, u2 = m1 <= p1 ? m2 : p2;
                        const bool second = u2 <= u1;
                        alpha[a] = second ? 2.25f : 1.0f;
                        beta[a] = second ? (4.0f * u1 - u2) / 3.0f : u1;
                    }
                    // Sort the axes by beta, then add them while the root stays above the next.
                    int order[3] = {0, 1, 2};
                    std::sort(order, order + 3, [&](int x, int y) { return beta[x] < beta[y]; });
                    double A = 0.0, B = 0.0, C = -double(h) * h, u = 0.0;
                    for (int m = 0; m < 3; ++m) {
                        const int a = order[m];
                        A += alpha[a];
                        B += double(alpha[a]) * beta[a];
                        C += double(alpha[a]) * beta[a] * beta[a];
                        u = (B + std::sqrt(std::max(B * B - A * C, 0.0))) / A;
                        if (m == 2 || u <= beta[order[m + 1]]) break;
                    }
                    float v = std::min(float(u), w);
                    if (sweep >= monotoneAfter) v = std::min(v, s * pc);
                    next.at(i, j, k) = s * v;
                    moved = std::max(moved, std::abs(s * v - pc));
                }
        out = next;
        if (moved < 1e-6f * h) break;
    }
    return out;
}

TEST(Reinit, MatchesAPlainScalarReference) {
    // A distorted, off-centre sphere (|grad phi| 0.6 .. 2.4, same zero set) and a box: smooth and
    // sharp features.
    const int n = 32;
    const float h = 1.0f / n;
    const Vec3 c(0.5f + 0.13f * h, 0.5f - 0.2f * h, 0.5f + 0.3f * h);
    for (int shape = 0; shape < 2; ++shape) {
        LevelSet ls(cubeShape(n, h), 3.0f);
        fillFromSdf(
            [&](const Vec3& p) {
                if (shape == 0)
                    return (glm::length(p - c) - 9.0f * h) * (1.5f + 0.9f * std::sin(7.0f * p.x + 3.0f * p.z));
                const Vec3 q = glm::abs(p - c) - Vec3(7.3f * h, 5.6f * h, 8.2f * h);
                return glm::length(glm::max(q, Vec3(0.0f))) + std::min(std::max(q.x, std::max(q.y, q.z)), 0.0f);
            },
            &ls);
        const ScalarGrid ref = plainReinit(ls);
        reinitialize(&ls);
        const float w = ls.bandWidth();
        // Differences (cells) by the reference's distance: within a cell (the interface cells,
        // fixed by step 1, and their neighbours), 1 to 1.5 cells, 1.5 cells to w - h.
        double worst[3] = {0, 0, 0}, sum[3] = {0, 0, 0};
        int64_t count[3] = {0, 0, 0}, off[3] = {0, 0, 0};
        double lowest = 0.0;  // most negative engine - reference: the engine never nearer
        for (int k = 0; k < n; ++k)
            for (int j = 0; j < n; ++j)
                for (int i = 0; i < n; ++i) {
                    const float r = ref.at(i, j, k);
                    const float a = std::abs(r);
                    if (a >= w - h) continue;
                    const int layer = a < h ? 0 : a < 1.5f * h ? 1 : 2;
                    const double e = (std::abs(double(ls.phi.at(i, j, k))) - a) / h;
                    worst[layer] = std::max(worst[layer], std::abs(e));
                    sum[layer] += std::abs(e);
                    ++count[layer];
                    off[layer] += std::abs(e) > 0.05;
                    lowest = std::min(lowest, e);
                }
        const char* name = shape == 0 ? "distorted sphere" : "box";
        for (int l = 0; l < 3; ++l)
            std::printf("[reinit reference] %s, layer %d: %lld cells, mean |difference| %.2e cells, "
                        "largest %.2e, %lld off by more than 0.05\n",
                        name, l, (long long)count[l], sum[l] / double(std::max<int64_t>(count[l], 1)),
                        worst[l], (long long)off[l]);
        // Within a cell of the surface the kernels reproduce the reference to float rounding
        // (observed 2e-5 and 6e-4 cells).
        EXPECT_LT(worst[0], 2e-3) << name;
        EXPECT_LT(sum[1] / double(count[1]), 0.02) << name;
        // Farther out the engine and the converged reference part at convex edges and corners:
        // the engine's values there are farther than the reference's (never nearer by more than
        // 0.07 cell), by up to 1.1 cells 1.5-2 cells from the box's edges (16 % of that layer's
        // cells off by more than 0.05; the sphere 3 %). A second pass does not close it, so it
        // is not the early stop (kReinitSettleCells) but a different fixed point of the sweeps
        // near the band's edge: a known gap, bounded here so that it cannot grow unnoticed.
        EXPECT_GT(lowest, -0.1) << name;
        EXPECT_LT(double(off[1]), 0.08 * double(count[1])) << name;
        EXPECT_LT(double(off[2]), 0.25 * double(count[2])) << name;
        EXPECT_LT(worst[2], 1.5) << name;
    }
}

}  // namespace
}  // namespace corrode
