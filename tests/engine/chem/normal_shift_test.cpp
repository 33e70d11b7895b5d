// The corrosion step's surface motion without CFL sub-steps (issue 23 part 2,
// AdvectScheme::NormalShift in levelset/advect.h): phi += F dt is the exact solution of
// phi_t = F |grad phi| while phi is a distance and F is constant along the normals. A sphere
// shrinking at constant speed keeps the analytic radius R0 - v t within 1 % at 64, 128 and 256
// cells, in one pass per step where the WENO scheme needs F dt / (0.5 h) sub-steps of three
// stages each. (The WENO kernels keep their own reference tests in tests/engine/levelset.)
//
// Print the table: corrode_engine_tests --gtest_filter='NormalShift.*'

#include "levelset/advect.h"

#include <gtest/gtest.h>

#include <chrono>
#include <cmath>
#include <cstdio>

#include "chem_test_util.h"
#include "levelset/reinit.h"

namespace corrode {
namespace {

using namespace chemtest;

constexpr float kR0 = 0.1f;    // m
constexpr float kSpan = 0.25f; // m, the full sphere's grid (an octant is stored)

struct ShrinkRun {
    double radius = 0.0;  // m, from the sub-cell volume
    int substeps = 0;     // advection passes, all steps
    double ms = 0.0;      // advection + redistancing, all steps
};

ShrinkRun shrink(int resolution, AdvectScheme scheme, float speed, float dt, int steps,
                 ScalarGrid* phiOut = nullptr) {
    const float h = kSpan / float(resolution);
    LevelSet ls = makeLevelSet(cube(resolution / 2 + 2, h), [](const Vec3& p) { return glm::length(p) - kR0; });
    ScalarGrid f(ls.shape(), speed);  // constant: already extended along the normals
    AdvectSettings adv;
    adv.scheme = scheme;
    AdvectScratch scratch;
    ReinitScratch reinit;
    ShrinkRun r;
    const auto t0 = std::chrono::steady_clock::now();
    for (int s = 0; s < steps; ++s) {
        r.substeps += advectNormal(f, dt, adv, &ls, &scratch).substeps;
        reinitialize(&ls, &reinit);
    }
    r.ms = std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - t0).count();
    if (phiOut) *phiOut = ls.phi;
    const double volume = 8.0 * subCellVolume(ls);
    r.radius = std::cbrt(3.0 * volume / (4.0 * kPi));
    return r;
}

TEST(NormalShift, ShrinkingSphereKeepsTheAnalyticRadius) {
    const float speed = 0.3f;  // m/s: 5 mm per step of 1/60 s, 1.3 to 5 cells
    const float dt = 1.0f / 60.0f;
    const int steps = 6;       // 0.1 s: the radius goes from 0.1 to 0.07 m
    const double expected = kR0 - double(speed) * dt * steps;
    std::printf("sphere shrinking at %.2f m/s for %d steps of 1/60 s: radius (m), analytic %.5f\n", speed,
                steps, expected);
    std::printf("  %-5s %-8s %-10s %-9s %-7s %-9s\n", "res", "h (mm)", "scheme", "radius", "error", "passes");
    for (int res : {64, 128, 256}) {
        const ShrinkRun shift = shrink(res, AdvectScheme::NormalShift, speed, dt, steps);
        std::printf("  %-5d %-8.3f %-10s %-9.5f %+6.2f%% %-9d\n", res, 1e3 * kSpan / res, "shift", shift.radius,
                    100.0 * (shift.radius / expected - 1.0), shift.substeps);
        EXPECT_NEAR(shift.radius, expected, 0.01 * expected) << "resolution " << res;
        // One pass per step while a step moves less than the band (4 cells) minus 1.5 cells.
        const float cells = speed * dt / (kSpan / res);
        if (cells < 2.5f) {
            EXPECT_EQ(shift.substeps, steps) << "resolution " << res;
        }
        if (res <= 128) {  // the WENO scheme for comparison (at 256 it is the slow case)
            const ShrinkRun weno = shrink(res, AdvectScheme::Weno5Rk3, speed, dt, steps);
            std::printf("  %-5d %-8.3f %-10s %-9.5f %+6.2f%% %-9d\n", res, 1e3 * kSpan / res, "weno5rk3",
                        weno.radius, 100.0 * (weno.radius / expected - 1.0), weno.substeps);
        }
    }
}

// A step that moves the surface farther than the band (here 10 cells in one call, five shifts of
// 2.5 cells with a re-track between) with F given only on the interface cells and extended once:
// without `reextend` the later shifts find F only in the band of the surface the step started
// from, so the surface stops ~bandCells short; with it (advectNormal's reextend, F extended again
// after each re-track: ChemistrySettings::maxSurfaceSpeed's steps) it lands on the analytic radius.
TEST(NormalShift, AMotionBeyondTheBandNeedsTheSpeedExtendedAgain) {
    const int res = 128;
    const float h = kSpan / float(res);
    const float speed = 1.2f, dt = 1.0f / 60.0f;  // 2 cm: 10.2 cells
    const double expected = kR0 - double(speed) * dt;
    double radius[2];
    int passes[2];
    for (int again = 0; again < 2; ++again) {
        LevelSet ls = makeLevelSet(cube(res / 2 + 2, h), [](const Vec3& p) { return glm::length(p) - kR0; });
        ScalarGrid f(ls.shape(), 0.0f);
        for (int64_t c = 0; c < ls.shape().cellCount(); ++c)
            if (std::abs(ls.phi[c]) < h) f[c] = speed;
        ReinitScratch reinit;
        extendSpeed(ls, &f, &reinit);
        AdvectSettings adv;
        adv.scheme = AdvectScheme::NormalShift;
        AdvectScratch scratch;
        passes[again] = advectNormal(f, dt, adv, &ls, &scratch, again ? &f : nullptr).substeps;
        reinitialize(&ls, &reinit);
        radius[again] = std::cbrt(3.0 * 8.0 * subCellVolume(ls) / (4.0 * kPi));
    }
    std::printf("sphere moved %.1f cells in one call (%d shifts): radius %.5f m extended once, %.5f extended "
                "after each re-track, analytic %.5f\n", speed * dt / h, passes[1], radius[0], radius[1], expected);
    EXPECT_EQ(passes[0], 5);
    EXPECT_EQ(passes[1], 5);
    EXPECT_NEAR(radius[1], expected, 0.01 * expected);
    EXPECT_GT(radius[0] - expected, 2.0 * h) << "extended once, the surface should stop short";
}

// Bitwise the same on 1 and 2 threads, with the split into passes and re-tracks (5 cells a step).
TEST(NormalShift, OneAndTwoThreadsIdentical) {
    ThreadGuard guard;
    ScalarGrid phi[2];
    for (int threads : {1, 2}) {
        setThreadCount(threads);
        shrink(128, AdvectScheme::NormalShift, 0.6f, 1.0f / 60.0f, 3, &phi[threads - 1]);
    }
    EXPECT_TRUE(bitwiseEqual(phi[0], phi[1]));
}

}  // namespace
}  // namespace corrode
