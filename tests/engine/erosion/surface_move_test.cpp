// The erosion and deposition surface step (erosion/surface_move.h) with the speed sources of
// erosion/surface_speed.h on analytic flows: the measured mass is what the liquid receives or
// gives, the body's own measured mass follows it, deposits grow at flux / rho_ground, protected
// regions of a tau_c map keep their phi bitwise, the eroded depth converges in h and dt, and
// results do not depend on the thread count.

#include "erosion/surface_move.h"

#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <cstring>
#include <vector>

#include "chem/chemistry.h"
#include "body/measures.h"
#include "erosion/critical_shear.h"
#include "erosion/surface_speed.h"
#include "erosion_test_util.h"
#include "model/density.h"
#include "model/sdf.h"

namespace corrode {
namespace {

using namespace erosiontest;

struct Solid {
    LevelSet ls;
    ScalarGrid density;
    ScalarGrid speed;
    RigidBody body;
    SurfaceMoveState state;
    SurfaceMoveScratch scratch;
    SurfaceSpeedScratch speedScratch;
};

// A uniform flow: tangential shear |v_t| / l wherever the surface is not normal to it.
LiquidSampler uniformFlow(const Vec3& v, float l) {
    LiquidSampler s;
    s.velocity = [v](const Vec3&) { return v; };
    s.cellSize = l;
    return s;
}

struct Exchange {
    double handed = 0.0;  // kg given to the liquid (addSediment)
    double taken = 0.0;   // kg taken from it (takeSediment)
    int handedCalls = 0;
    std::vector<Vec3> where;
};

// One erosion step: speed, move, hand the measured masses to the liquid.
SurfaceMoveResult erodeStep(const ErosionMaterial& mat, const LiquidSampler& liquid,
                            const ScalarGrid* tauC, float dt, Solid* s, Exchange* ex,
                            float redistanceCells = 0.5f, bool normalShift = false) {
    computeErosionSpeed(mat, s->ls, s->body, liquid, tauC, SpeedWrite::Overwrite, &s->speed,
                        &s->speedScratch);
    const SurfaceMoveResult r = moveSurface(s->density, dt, AdvectSettings{}, redistanceCells,
                                            &s->state, &s->ls, &s->speed, &s->scratch, nullptr, nullptr,
                                            nullptr, normalShift);
    EXPECT_FALSE(r.untracked);
    ex->handed += spreadSurfaceMass(s->scratch, SurfaceSiteKind::Erosion, r.erodedMass,
                                    s->body.pose, liquid.cellSize,
                                    [&](const Vec3& p, double kg) {
                                        EXPECT_GT(kg, 0.0);
                                        ++ex->handedCalls;
                                        ex->where.push_back(p);
                                    });
    // The sink above only counts; the sums are taken from the return values (the same numbers).
    ex->taken += spreadSurfaceMass(s->scratch, SurfaceSiteKind::Deposition, r.depositedMass,
                                   s->body.pose, liquid.cellSize, [](const Vec3&, double) {});
    return r;
}

double bodyMass(const Solid& s) {
    return computeMassProperties(s.ls, s.density, VolumeMethod::SubCell).mass;
}

Solid sphereSolid(int n, float h, float radius) {
    Solid s;
    const Vec3 c(0.5f * float(n) * h);
    s.ls = makeLevelSet(gridOf(Vec3i(n), h), [&](const Vec3& p) { return glm::length(p - c) - radius; });
    DensityDef layers;
    layers.kind = DensityKind::Layers;
    layers.axis = Vec3(1.0f, 0.0f, 0.0f);
    layers.thickness = 3.0f * h;
    layers.layerValues = {1500.0f, 2500.0f};
    fillDensity(layers, s.ls.shape(), &s.density);
    return s;
}

ErosionMaterial sand() {
    ErosionMaterial mat;
    mat.K = 1.0f;
    mat.m = 0.5f;
    mat.k = 1.0e-2f;
    mat.a = 1.0f;
    mat.criticalShearStress = 2.0f;
    return mat;
}

// F == 0 everywhere (the flow is below tau_c): the solid is bitwise untouched.
TEST(SurfaceMove, ZeroSpeedLeavesTheSolidBitwise) {
    Solid s = sphereSolid(24, 0.01f, 7.0f * 0.01f);
    const LevelSet before = s.ls;
    // theta = 0.03 / 0.01 = 3 /s, tau = 1.73 Pa < tau_c = 2 Pa.
    const LiquidSampler liquid = uniformFlow(Vec3(0.03f, 0.0f, 0.0f), 0.01f);
    Exchange ex;
    const SurfaceMoveResult r = erodeStep(sand(), liquid, nullptr, 0.05f, &s, &ex, 0.0f);
    EXPECT_FALSE(r.moved);
    EXPECT_EQ(r.erodedMass, 0.0);
    EXPECT_EQ(ex.handedCalls, 0);
    EXPECT_EQ(std::memcmp(before.phi.data().data(), s.ls.phi.data().data(),
                          sizeof(float) * size_t(before.phi.cellCount())),
              0);
    for (int64_t b = 0; b < before.bricks.brickCount(); ++b)
        EXPECT_EQ(before.bricks.flags(b), s.ls.bricks.flags(b));
}

// A sphere (layered density) under a uniform flow erodes around its equator; the measured mass
// goes to the liquid exactly, and the body's measured mass drops by the same amount.
TEST(SurfaceMove, ErosionRemovesTheMassHandedToTheLiquid) {
    const float h = 0.01f;
    Solid s = sphereSolid(32, h, 10.0f * h);
    const double mass0 = bodyMass(s);
    const LiquidSampler liquid = uniformFlow(Vec3(1.0f, 0.0f, 0.0f), 0.01f);
    Exchange ex;
    double eroded = 0.0, deposited = 0.0, predicted = 0.0;
    int redistanced = 0;
    for (int step = 0; step < 15; ++step) {
        const SurfaceMoveResult r = erodeStep(sand(), liquid, nullptr, 0.02f, &s, &ex);
        EXPECT_TRUE(r.moved);
        eroded += r.erodedMass;
        deposited += r.depositedMass;
        predicted += r.predictedMass;
        redistanced += r.redistanced;
    }
    const double mass1 = bodyMass(s);
    const double drop = mass0 - mass1;
    const double handedErr = std::abs(ex.handed - eroded) / eroded;
    const double bodyErr = std::abs(drop - (eroded - deposited)) / (eroded - deposited);
    std::printf("sphere erosion, 15 steps: measured eroded %.6e kg (first-order estimate %.6e), "
                "deposited (redistancing) %.3e kg, %d redistancings\n"
                "  handed to the liquid %.9e kg (rel diff %.2e, tolerance 1e-9) over %d calls; "
                "body mass drop %.6e kg of %.4f (rel diff %.2e, tolerance 5e-3)\n",
                eroded, predicted, deposited, redistanced, ex.handed, handedErr, ex.handedCalls,
                drop, mass0, bodyErr);
    EXPECT_GT(eroded, 0.01 * mass0);
    EXPECT_LT(handedErr, 1e-9);
    EXPECT_NEAR(ex.taken, deposited, 1e-9 * eroded);
    EXPECT_LT(bodyErr, 5e-3);
    EXPECT_NEAR(s.state.total.erodedMass, eroded, 1e-12 * eroded);
    // The sediment enters the liquid outside the solid.
    for (const Vec3& p : ex.where) EXPECT_GT(s.ls.phi.sample(p), 0.0f);
}

// reserveSurfaceMove maps the buffers the moves and redistancings grow as the erosion spreads:
// after it, fifteen eroding steps (a redistancing in each) allocate none of them again (their
// data pointers stay), and the solid is bit for bit the one a scratch without the reserve gives.
TEST(SurfaceMove, ReservedScratchGrowsNothingAndChangesNothing) {
    const float h = 0.01f;
    Solid plain = sphereSolid(32, h, 10.0f * h), reserved = sphereSolid(32, h, 10.0f * h);
    int64_t surfaceCells = 0;
    for (float v : reserved.ls.phi.data()) surfaceCells += std::abs(v) < h ? 1 : 0;
    reserveSurfaceMove(reserved.ls, 1.5f, &reserved.scratch);
    const SurfaceMoveScratch& rs = reserved.scratch;
    const void* at[6] = {rs.reinit.old.data(), rs.reinit.out.data(), rs.reinit.fixed.data(),
                         rs.reinit.ifaceValue.data(), rs.reinit.dirty.data(), rs.sites.data()};
    const size_t siteRoom = rs.sites.capacity();
    EXPECT_GE(siteRoom, size_t(surfaceCells));
    const LiquidSampler liquid = uniformFlow(Vec3(1.0f, 0.0f, 0.0f), 0.01f);
    Exchange ea, eb;
    int redistanced = 0;
    size_t mostSites = 0;
    for (int step = 0; step < 15; ++step) {
        const SurfaceMoveResult a = erodeStep(sand(), liquid, nullptr, 0.02f, &plain, &ea, 0.0f);
        const SurfaceMoveResult b = erodeStep(sand(), liquid, nullptr, 0.02f, &reserved, &eb, 0.0f);
        EXPECT_EQ(std::memcmp(&a.erodedMass, &b.erodedMass, sizeof(double)), 0);
        redistanced += b.redistanced;
        mostSites = std::max(mostSites, rs.sites.size());
    }
    std::printf("reserved scratch: %d redistancings, at most %zu moving sites (room %zu)\n", redistanced,
                mostSites, siteRoom);
    EXPECT_EQ(redistanced, 15);
    EXPECT_GT(mostSites, size_t(0));
    const void* now[6] = {rs.reinit.old.data(), rs.reinit.out.data(), rs.reinit.fixed.data(),
                          rs.reinit.ifaceValue.data(), rs.reinit.dirty.data(), rs.sites.data()};
    for (int i = 0; i < 6; ++i) EXPECT_EQ(at[i], now[i]) << "buffer " << i << " was allocated again";
    EXPECT_EQ(std::memcmp(plain.ls.phi.data().data(), reserved.ls.phi.data().data(),
                          sizeof(float) * size_t(plain.ls.phi.cellCount())),
              0);
}

// A flat ground under a constant sediment concentration grows by the deposited mass, at
// flux / rho_ground; the density is filled where it grows.
TEST(SurfaceMove, DepositionGrowsTheGround) {
    const float h = 0.01f;
    const Vec3i n(16, 24, 16);
    const float y0 = 8.3f * h, rhoGround = 1600.0f;
    Solid s;
    s.ls = makeLevelSet(gridOf(n, h), [&](const Vec3& p) { return p.y - y0; });
    // The ground's density inside and in the smoothing layer (phi < 1.5 h); nothing (0) where the
    // cells weigh nothing yet, so the growth must find the density fillDepositDensity writes.
    s.density.reset(s.ls.shape(), 0.0f);
    for (int64_t c = 0; c < s.density.cellCount(); ++c)
        if (s.ls.phi[c] < kOccupancyWidthCells * h) s.density[c] = rhoGround;
    const double mass0 = bodyMass(s);
    const double volume0 = computeVolume(s.ls, VolumeMethod::SubCell);
    SedimentSettings sed;
    SettlingFluid fluid;
    const float conc = 200.0f;
    SedimentSampler sampler;
    sampler.concentration = [&](const Vec3&) { return conc; };
    sampler.cellSize = 0.02f;
    const Vec3 gravity(0.0f, -9.81f, 0.0f);
    const float dt = 0.25f;
    const int steps = 20;
    double deposited = 0.0, eroded = 0.0, taken = 0.0;
    int64_t filled = 0;
    for (int step = 0; step < steps; ++step) {
        filled += fillDepositDensity(s.ls, rhoGround, &s.density);
        computeDepositionSpeed(sed, fluid, gravity, rhoGround, s.ls, s.body.pose, sampler,
                               SpeedWrite::Overwrite, &s.speed, &s.speedScratch);
        const SurfaceMoveResult r = moveSurface(s.density, dt, AdvectSettings{}, 0.5f, &s.state,
                                                &s.ls, &s.speed, &s.scratch);
        EXPECT_TRUE(r.moved);
        EXPECT_FALSE(r.untracked);
        deposited += r.depositedMass;
        eroded += r.erodedMass;
        taken += spreadSurfaceMass(s.scratch, SurfaceSiteKind::Deposition, r.depositedMass,
                                   s.body.pose, sampler.cellSize, [&](const Vec3& p, double kg) {
                                       EXPECT_GT(kg, 0.0);
                                       EXPECT_GT(p.y, y0);  // out of the liquid above
                                   });
    }
    const double mass1 = bodyMass(s);
    const double area = double(n.x) * h * double(n.z) * h;
    const double growth = (computeVolume(s.ls, VolumeMethod::SubCell) - volume0) / area;
    const float us = stokesSettlingSpeed(sed, fluid, 9.81f);
    const double flux = conc * us * hinderedSettling(sed, conc / sed.particleDensity);
    const double expectedGrowth = flux / rhoGround * dt * steps;
    const double massErr = std::abs((mass1 - mass0) - (deposited - eroded)) / deposited;
    const double growthErr = std::abs(growth - expectedGrowth) / expectedGrowth;
    const double fluxMassErr = std::abs(deposited - eroded - flux * area * dt * steps) /
                               (flux * area * dt * steps);
    std::printf("deposition, %d steps of %.2f s: deposited %.6e kg (eroded by redistancing "
                "%.2e), body mass growth %.6e kg (rel diff %.2e, tolerance 5e-3)\n"
                "  height growth %.6f m vs flux / rho_ground * t = %.6f m (rel diff %.2e, "
                "tolerance 3e-2); mass vs flux * area * t rel diff %.2e; taken from the liquid "
                "%.9e kg; %lld density cells filled\n",
                steps, dt, deposited, eroded, mass1 - mass0, massErr, growth, expectedGrowth,
                growthErr, fluxMassErr, taken, (long long)filled);
    EXPECT_LT(massErr, 5e-3);
    EXPECT_LT(growthErr, 3e-2);
    EXPECT_LT(fluxMassErr, 3e-2);
    EXPECT_NEAR(taken, deposited, 1e-9 * deposited);
    EXPECT_GT(filled, 0);
}

// A cylinder along x under a flow along its axis; the tau_c map protects x >= 20 h. The phi of
// every cell two bricks past the region's edge (x >= 40 h, bricks neither moving nor next to a
// moving one) stays bitwise; so does every cell between a band width past the edge and there
// (24 h <= x < 40 h, in moving bricks but with F == 0: the redistancing holds them, no rounding of
// the crossings by it), and the step books no mass from cells with F == 0; the unprotected part
// erodes.
TEST(SurfaceMove, ProtectedRegionKeepsItsShape) {
    const float h = 0.01f;
    const Vec3i n(64, 16, 16);
    const float radius = 5.0f * h;
    const Vec3 axis(0.0f, 8.0f * h, 8.0f * h);
    Solid s;
    s.ls = makeLevelSet(gridOf(n, h), [&](const Vec3& p) {
        const float side = glm::length(Vec3(0.0f, p.y, p.z) - axis) - radius;
        const float caps = std::abs(p.x - 32.0f * h) - 27.5f * h;
        return std::max(side, caps);
    });
    s.density.reset(s.ls.shape(), 1800.0f);
    CriticalShearDef def;
    CriticalShearRegion region;
    region.shape = translate(box(Vec3(1.0f)), Vec3(20.0f * h + 1.0f, 0.0f, 0.0f));  // x >= 20 h
    region.value = 1.0e6f;
    def.regions.push_back(region);
    ASSERT_EQ(validateCriticalShear(def), "");
    ScalarGrid tauC;
    buildCriticalShearMap(def, s.ls.shape(), &tauC);
    const LevelSet initial = s.ls;
    const LiquidSampler liquid = uniformFlow(Vec3(1.0f, 0.0f, 0.0f), 0.01f);
    Exchange ex;
    int redistanced = 0;
    for (int step = 0; step < 12; ++step)
        redistanced += erodeStep(sand(), liquid, &tauC, 0.02f, &s, &ex).redistanced;
    int64_t farChanged = 0, farCells = 0, nearChanged = 0, nearCells = 0;
    float nearChange = 0.0f, erodedDepth = 0.0f;
    float profile[64] = {};
    for (int k = 0; k < n.z; ++k)
        for (int j = 0; j < n.y; ++j)
            for (int i = 0; i < n.x; ++i) {
                const float p0 = initial.phi.at(i, j, k), p1 = s.ls.phi.at(i, j, k);
                profile[i] = std::max(profile[i], std::abs(p1 - p0) / h);
                if (i >= 40) {
                    ++farCells;
                    farChanged += std::memcmp(&p0, &p1, sizeof(float)) != 0;
                } else if (i >= 24) {
                    ++nearCells;
                    nearChanged += std::memcmp(&p0, &p1, sizeof(float)) != 0;
                    if (std::abs(p0) < 1.5f * h) nearChange = std::max(nearChange, std::abs(p1 - p0));
                } else if (i >= 8 && i < 16 && std::abs(p0) < 1.5f * h) {
                    erodedDepth = std::max(erodedDepth, p1 - p0);
                }
            }
    std::printf("protected region: %d redistancings; %lld of %lld cells at x >= 40 h changed "
                "(expected 0); %lld of %lld cells at 24 h <= x < 40 h changed (expected 0), largest "
                "change of a surface cell (|phi| < 1.5 h) there %.2e cells (expected 0); "
                "eroded depth in 8 h <= x < 16 h %.3f cells; %.4e kg handed to the liquid, "
                "%.3e kg of it from cells with F == 0 (expected 0)\n",
                redistanced, (long long)farChanged, (long long)farCells, (long long)nearChanged,
                (long long)nearCells, nearChange / h, erodedDepth / h, ex.handed, s.state.total.unmovedMass);
    std::printf("  largest |change| (cells) per x column:");
    for (int i = 0; i < 64; ++i) std::printf("%s %.1e", i % 8 == 0 ? "\n   " : "", profile[i]);
    std::printf("\n");
    EXPECT_GT(redistanced, 0);
    EXPECT_EQ(farChanged, 0);
    for (int64_t b = 0; b < initial.bricks.brickCount(); ++b) {
        if (initial.bricks.brickCoord(b).x < 5) continue;
        EXPECT_EQ(initial.bricks.active(b), s.ls.bricks.active(b));
    }
    EXPECT_GT(erodedDepth, 1.0f * h);
    // Before the cells with F == 0 were held, the first redistancing of the analytic field
    // rescaled the interface cells of this thin cylinder (radius 5 cells) by 0.05 cells here.
    EXPECT_EQ(nearChanged, 0);
    EXPECT_EQ(nearChange, 0.0f);
    EXPECT_EQ(s.state.total.unmovedMass, 0.0);
}

// A slab under a constant shear erodes at the constant rate F: the eroded depth after 0.6 s
// agrees with F t (and across two resolutions and two time steps) within 2 %.
TEST(SurfaceMove, ErodedDepthConvergesInSpaceAndTime) {
    ErosionMaterial mat = sand();
    mat.k = 1.25e-3f;  // theta = 1 / 0.01 = 100 /s, tau = 10 Pa, F = 1.25e-3 * 8 = 0.01 m/s
    const LiquidSampler liquid = uniformFlow(Vec3(1.0f, 0.0f, 0.0f), 0.01f);
    const float T = 0.6f, F = 0.01f;
    const float hs[] = {1.0e-3f, 0.5e-3f};
    const float dts[] = {0.1f, 0.05f};
    std::printf("eroded depth of a slab after %.2f s at F = %.3f m/s (exact %.4f mm):\n", T, F,
                F * T * 1e3f);
    std::printf("   h (mm)   dt (s)   depth (mm)   rel error   mass to liquid / measured - 1\n");
    double depths[2][2];
    for (int a = 0; a < 2; ++a)
        for (int b = 0; b < 2; ++b) {
            const float h = hs[a];
            const Vec3i n(16, 24, 16);
            const Vec3i size = a == 0 ? n : n * 2;
            Solid s;
            const float y0 = 15.3e-3f;
            s.ls = makeLevelSet(gridOf(size, h), [&](const Vec3& p) { return p.y - y0; });
            s.density.reset(s.ls.shape(), 2000.0f);
            const double v0 = computeVolume(s.ls, VolumeMethod::SubCell);
            Exchange ex;
            double eroded = 0.0;
            const int steps = int(std::lround(T / dts[b]));
            for (int step = 0; step < steps; ++step)
                eroded += erodeStep(mat, liquid, nullptr, dts[b], &s, &ex).erodedMass;
            const double area = double(size.x) * h * double(size.z) * h;
            const double depth = (v0 - computeVolume(s.ls, VolumeMethod::SubCell)) / area;
            depths[a][b] = depth;
            const double err = depth / (F * T) - 1.0;
            std::printf("   %6.2f   %6.3f   %10.5f   %+9.2e   %+9.2e\n", h * 1e3f, dts[b],
                        depth * 1e3, err, ex.handed / eroded - 1.0);
            EXPECT_LT(std::abs(err), 2e-2);
        }
    for (int a = 0; a < 2; ++a)
        for (int b = 0; b < 2; ++b) EXPECT_NEAR(depths[a][b], depths[0][0], 2e-2 * depths[0][0]);
}

// The World's erosion moves shift phi by F dt in one pass (moveSurface's normalShift,
// AdvectScheme::NormalShift) instead of WENO5 / RK3: on the slab the eroded depth is F t within
// 2% (as the scheme's) and within 0.5% of the scheme's; on the sphere under a uniform flow the
// measured mass goes to the liquid exactly, the body's measured mass drops by it, and the eroded
// mass is within 2% of the scheme's.
TEST(SurfaceMove, TheNormalShiftErodesAsTheScheme) {
    ErosionMaterial mat = sand();
    mat.k = 1.25e-3f;  // F = 0.01 m/s on the slab (as above)
    const LiquidSampler liquid = uniformFlow(Vec3(1.0f, 0.0f, 0.0f), 0.01f);
    const float T = 0.6f, F = 0.01f, h = 1.0e-3f, dt = 0.05f;
    double depth[2], sphereEroded[2];
    for (int shift = 0; shift < 2; ++shift) {
        Solid s;
        s.ls = makeLevelSet(gridOf(Vec3i(16, 24, 16), h), [&](const Vec3& p) { return p.y - 15.3e-3f; });
        s.density.reset(s.ls.shape(), 2000.0f);
        const double v0 = computeVolume(s.ls, VolumeMethod::SubCell);
        Exchange ex;
        for (int step = 0; step < int(std::lround(T / dt)); ++step)
            erodeStep(mat, liquid, nullptr, dt, &s, &ex, 1.0f, shift == 1);
        depth[shift] = (v0 - computeVolume(s.ls, VolumeMethod::SubCell)) / (16.0 * h * 16.0 * h);
        EXPECT_NEAR(depth[shift], F * T, 2e-2 * F * T) << (shift ? "normal shift" : "scheme");
        // The sphere: 15 steps of 0.02 s, redistanced every cell of motion.
        const float hs = 0.01f;
        Solid b = sphereSolid(32, hs, 10.0f * hs);
        const double mass0 = bodyMass(b);
        Exchange bx;
        double eroded = 0.0, deposited = 0.0;
        for (int step = 0; step < 15; ++step) {
            const SurfaceMoveResult r = erodeStep(sand(), uniformFlow(Vec3(1.0f, 0.0f, 0.0f), 0.01f), nullptr,
                                                  0.02f, &b, &bx, 1.0f, shift == 1);
            eroded += r.erodedMass;
            deposited += r.depositedMass;
        }
        sphereEroded[shift] = eroded;
        EXPECT_NEAR(bx.handed, eroded, 1e-9 * eroded);
        EXPECT_NEAR(mass0 - bodyMass(b), eroded - deposited, 5e-3 * (eroded - deposited));
    }
    std::printf("slab after %.2f s at F = %.3f m/s: eroded depth %.5f mm (scheme), %.5f mm (normal shift), exact "
                "%.5f mm; sphere, 15 steps: eroded %.6e kg (scheme), %.6e kg (normal shift, %+.3f%%)\n",
                T, F, depth[0] * 1e3, depth[1] * 1e3, F * T * 1e3, sphereEroded[0], sphereEroded[1],
                100.0 * (sphereEroded[1] / sphereEroded[0] - 1.0));
    EXPECT_NEAR(depth[1], depth[0], 5e-3 * depth[0]);
    EXPECT_NEAR(sphereEroded[1], sphereEroded[0], 2e-2 * sphereEroded[0]);
}

// The shore: one ground erodes upstream (a flow over x < 0.1 m) and receives sediment downstream
// (x > 0.2 m) in the same steps (SpeedWrite::Add). Each kind's measured mass follows its own
// rate, their difference is the body's mass change, and each goes to (or comes from) the liquid.
TEST(SurfaceMove, ErosionAndDepositionOnOneSolid) {
    const float h = 0.01f;
    const Vec3i n(32, 16, 16);
    const float y0 = 8.3f * h, rho = 1600.0f;
    Solid s;
    s.ls = makeLevelSet(gridOf(n, h), [&](const Vec3& p) { return p.y - y0; });
    s.density.reset(s.ls.shape(), rho);
    const double mass0 = bodyMass(s);
    ErosionMaterial mat = sand();
    mat.k = 1.25e-3f;  // F = 0.01 m/s under the flow
    LiquidSampler liquid;
    liquid.velocity = [](const Vec3& q) {
        return q.x < 0.1f ? Vec3(1.0f, 0.0f, 0.0f) : Vec3(0.0f);
    };
    liquid.cellSize = 0.01f;
    SedimentSettings sed;
    SettlingFluid fluid;
    SedimentSampler sampler;
    sampler.concentration = [](const Vec3& q) { return q.x > 0.2f ? 200.0f : 0.0f; };
    sampler.cellSize = 0.01f;
    const float dt = 0.1f;
    const int steps = 10;
    double eroded = 0.0, deposited = 0.0, handed = 0.0, taken = 0.0;
    for (int step = 0; step < steps; ++step) {
        fillDepositDensity(s.ls, rho, &s.density);
        computeErosionSpeed(mat, s.ls, s.body, liquid, nullptr, SpeedWrite::Overwrite, &s.speed,
                            &s.speedScratch);
        computeDepositionSpeed(sed, fluid, Vec3(0.0f, -9.81f, 0.0f), rho, s.ls, s.body.pose,
                               sampler, SpeedWrite::Add, &s.speed, &s.speedScratch);
        const SurfaceMoveResult r = moveSurface(s.density, dt, AdvectSettings{}, 0.5f, &s.state,
                                                &s.ls, &s.speed, &s.scratch);
        EXPECT_FALSE(r.untracked);
        eroded += r.erodedMass;
        deposited += r.depositedMass;
        handed += spreadSurfaceMass(s.scratch, SurfaceSiteKind::Erosion, r.erodedMass,
                                    s.body.pose, liquid.cellSize, [&](const Vec3& p, double) {
                                        EXPECT_LT(p.x, 0.12f);  // where the flow erodes
                                    });
        taken += spreadSurfaceMass(s.scratch, SurfaceSiteKind::Deposition, r.depositedMass,
                                   s.body.pose, sampler.cellSize, [&](const Vec3& p, double) {
                                       EXPECT_GT(p.x, 0.18f);  // where the sediment settles
                                   });
    }
    const double T = double(dt) * steps;
    const double depth = 0.01 * T;  // F t
    const double us = stokesSettlingSpeed(sed, fluid, 9.81f);
    const double growth = 200.0 * us * hinderedSettling(sed, 200.0f / sed.particleDensity) / rho * T;
    const double zArea = double(n.z) * h;
    const double erodedExpected = rho * depth * 0.1 * zArea;    // x < 0.1 m
    const double depositExpected = rho * growth * 0.12 * zArea;  // x > 0.2 m
    const double bodyErr = std::abs((mass0 - bodyMass(s)) - (eroded - deposited)) / eroded;
    std::printf("shore: eroded %.5f kg (F t rho area %.5f), deposited %.5f kg (flux t area %.5f); "
                "body mass change vs deposited - eroded rel diff %.2e (tolerance 1e-6); handed "
                "%.6f, taken %.6f\n",
                eroded, erodedExpected, deposited, depositExpected, bodyErr, handed, taken);
    // The patches' edges blur over about a cell (the speed extension, the WENO stencil) of the
    // 10-12 cell patches; measured 1.2 % and 0.4 %.
    EXPECT_NEAR(eroded, erodedExpected, 0.05 * erodedExpected);
    EXPECT_NEAR(deposited, depositExpected, 0.05 * depositExpected);
    EXPECT_LT(bodyErr, 1e-6);
    EXPECT_NEAR(handed, eroded, 1e-9 * eroded);
    EXPECT_NEAR(taken, deposited, 1e-9 * deposited);
}

// One and two threads give bitwise the same surface, masses and sediment hand-over.
TEST(SurfaceMove, ThreadCountDoesNotChangeTheResult) {
    ThreadGuard guard;
    struct Run {
        std::vector<float> phi;
        double eroded = 0.0;
        std::vector<Vec3> where;
        std::vector<double> kg;
    };
    auto run = [](int threads) {
        setThreadCount(threads);
        Solid s = sphereSolid(32, 0.01f, 10.0f * 0.01f);
        const LiquidSampler liquid = uniformFlow(Vec3(0.7f, 0.0f, 0.7f), 0.01f);
        Run out;
        for (int step = 0; step < 6; ++step) {
            computeErosionSpeed(sand(), s.ls, s.body, liquid, nullptr, SpeedWrite::Overwrite,
                                &s.speed, &s.speedScratch);
            const SurfaceMoveResult r = moveSurface(s.density, 0.02f, AdvectSettings{}, 0.5f,
                                                    &s.state, &s.ls, &s.speed, &s.scratch);
            out.eroded += r.erodedMass;
            spreadSurfaceMass(s.scratch, SurfaceSiteKind::Erosion, r.erodedMass, s.body.pose,
                              0.01f, [&](const Vec3& p, double kg) {
                                  out.where.push_back(p);
                                  out.kg.push_back(kg);
                              });
        }
        out.phi = s.ls.phi.data();
        return out;
    };
    const Run one = run(1), two = run(2);
    std::printf("threads 1 vs 2: eroded %.17g vs %.17g kg, %zu vs %zu sediment calls\n", one.eroded,
                two.eroded, one.kg.size(), two.kg.size());
    EXPECT_EQ(one.eroded, two.eroded);
    ASSERT_EQ(one.phi.size(), two.phi.size());
    EXPECT_EQ(std::memcmp(one.phi.data(), two.phi.data(), one.phi.size() * sizeof(float)), 0);
    ASSERT_EQ(one.kg.size(), two.kg.size());
    for (size_t i = 0; i < one.kg.size(); ++i) {
        EXPECT_EQ(one.kg[i], two.kg[i]);
        EXPECT_EQ(one.where[i], two.where[i]);
    }
}

// SurfaceSpeedScratch::sources handed to moveSurface (its first scan skips the bricks where no
// nonzero F was stored) gives bitwise the same surface, masses and sites as without it, with a
// flow that reaches only part of the sphere (so bricks are skipped).
TEST(SurfaceMove, SourceBricksGiveTheSameResult) {
    const LiquidSampler liquid = [] {
        LiquidSampler s;
        s.velocity = [](const Vec3& q) { return q.x < 0.12f ? Vec3(0.7f, 0.0f, 0.7f) : Vec3(0.0f); };
        s.cellSize = 0.01f;
        return s;
    }();
    Solid a = sphereSolid(32, 0.01f, 10.0f * 0.01f), b = sphereSolid(32, 0.01f, 10.0f * 0.01f);
    double erodedA = 0.0, erodedB = 0.0;
    size_t sitesA = 0, sitesB = 0;
    int64_t skipped = 0, kept = 0;
    for (int step = 0; step < 6; ++step) {
        computeErosionSpeed(sand(), a.ls, a.body, liquid, nullptr, SpeedWrite::Overwrite, &a.speed,
                            &a.speedScratch);
        computeErosionSpeed(sand(), b.ls, b.body, liquid, nullptr, SpeedWrite::Overwrite, &b.speed,
                            &b.speedScratch);
        for (int64_t q = 0; q < a.ls.bricks.brickCount(); ++q)
            if (a.ls.bricks.active(q)) (a.speedScratch.sources[size_t(q)] ? kept : skipped) += 1;
        const SurfaceMoveResult ra = moveSurface(a.density, 0.02f, AdvectSettings{}, 0.5f, &a.state,
                                                 &a.ls, &a.speed, &a.scratch, nullptr,
                                                 &a.speedScratch.sources);
        const SurfaceMoveResult rb = moveSurface(b.density, 0.02f, AdvectSettings{}, 0.5f, &b.state,
                                                 &b.ls, &b.speed, &b.scratch);
        EXPECT_EQ(ra.maxSpeed, rb.maxSpeed);
        EXPECT_EQ(ra.movingBricks, rb.movingBricks);
        erodedA += ra.erodedMass;
        erodedB += rb.erodedMass;
        sitesA += a.scratch.sites.size();
        sitesB += b.scratch.sites.size();
    }
    std::printf("sources: eroded %.17g vs %.17g kg, %zu vs %zu sites; active bricks with a source "
                "%lld, skipped %lld (over 6 steps)\n",
                erodedA, erodedB, sitesA, sitesB, (long long)kept, (long long)skipped);
    EXPECT_GT(erodedA, 0.0);
    EXPECT_GT(skipped, 0);
    EXPECT_GT(kept, 0);
    EXPECT_EQ(erodedA, erodedB);
    EXPECT_EQ(sitesA, sitesB);
    ASSERT_EQ(a.ls.phi.data().size(), b.ls.phi.data().size());
    EXPECT_EQ(std::memcmp(a.ls.phi.data().data(), b.ls.phi.data().data(),
                          a.ls.phi.data().size() * sizeof(float)),
              0);
}

// The move's sites (step 3) and its restore of the F == 0 band cells (step 5) against a plain
// per-cell pass over the same inputs: every cell of the entry's Active bricks, brick by brick
// and x-fastest within one, with F != 0 (the extended F the move leaves in *speed) and
// |phi| < 1.5 h before the move is a site, bit for bit its point, normal and share
// rho max(delta, 0) F h^3 dt, in that order; and every band cell of a moving brick whose F is 0
// holds its entry phi bitwise. (moveSurface finds them eight cells of a row at a time.) A sphere
// eroded on one side, over steps that redistance and that do not, the grid's last bricks short
// (30 cells: bricks of 8, 8, 8 and 6).
TEST(SurfaceMove, TheSitesAreThePlainCellPassBitwise) {
    const float h = 0.01f;
    Solid s = sphereSolid(30, h, 9.0f * h);
    const LiquidSampler liquid = [] {
        LiquidSampler l;
        l.velocity = [](const Vec3& q) { return q.x < 0.14f ? Vec3(0.9f, 0.0f, 0.6f) : Vec3(0.0f); };
        l.cellSize = 0.01f;
        return l;
    }();
    const float dt = 0.02f;
    int64_t sitesSeen = 0, restored = 0;
    for (int step = 0; step < 4; ++step) {
        computeErosionSpeed(sand(), s.ls, s.body, liquid, nullptr, SpeedWrite::Overwrite, &s.speed,
                            &s.speedScratch);
        const LevelSet before = s.ls;
        const SurfaceMoveResult r = moveSurface(s.density, dt, AdvectSettings{}, step % 2 ? 0.0f : 1e9f,
                                                &s.state, &s.ls, &s.speed, &s.scratch, nullptr, nullptr,
                                                nullptr, true);
        ASSERT_TRUE(r.moved);
        const ScalarGrid& F = s.speed;
        const ScalarGrid& phi0 = before.phi;
        const GridShape& shape = phi0.shape();
        const float occ = kOccupancyWidthCells * h, w = before.bandWidth();
        const float shareScale = float(double(h) * h * h) * dt;
        std::vector<SurfaceSite> expected;
        for (int64_t b = 0; b < before.bricks.brickCount(); ++b) {
            if (!before.bricks.active(b)) continue;
            Vec3i lo, hi;
            before.bricks.cellRange(b, &lo, &hi);
            bool moving = false;
            for (int k = lo.z; k < hi.z; ++k)
                for (int j = lo.y; j < hi.y; ++j)
                    for (int i = lo.x; i < hi.x; ++i) {
                        const int64_t c = phi0.index(i, j, k);
                        moving |= F[c] != 0.0f && std::abs(phi0[c]) < w;
                        if (!(F[c] != 0.0f && std::abs(phi0[c]) < occ)) continue;
                        const int64_t sy = shape.size.x, sz = int64_t(shape.size.x) * shape.size.y;
                        const float inv = 1.0f / (2.0f * h);
                        const Vec3 g((phi0[c + 1] - phi0[c - 1]) * inv, (phi0[c + sy] - phi0[c - sy]) * inv,
                                     (phi0[c + sz] - phi0[c - sz]) * inv);
                        const float len = glm::length(g);
                        SurfaceSite site;
                        site.normal = len > 1e-12f ? g / len : Vec3(0.0f, 1.0f, 0.0f);
                        site.point = shape.cellCenter(i, j, k) - phi0[c] * site.normal;
                        const float d = surfaceDelta(phi0[c], h);
                        site.share = d > 0.0f ? s.density[c] * d * F[c] * shareScale : 0.0f;
                        expected.push_back(site);
                    }
            if (!moving) continue;
            for (int k = lo.z; k < hi.z; ++k)
                for (int j = lo.y; j < hi.y; ++j)
                    for (int i = lo.x; i < hi.x; ++i) {
                        const int64_t c = phi0.index(i, j, k);
                        if (F[c] == 0.0f && std::abs(phi0[c]) < w) {
                            EXPECT_EQ(std::memcmp(&phi0[c], &s.ls.phi[c], sizeof(float)), 0) << i << " " << j << " " << k;
                            ++restored;
                        }
                    }
        }
        ASSERT_EQ(expected.size(), s.scratch.sites.size()) << "step " << step;
        for (size_t q = 0; q < expected.size(); ++q) {
            const SurfaceSite& a = expected[q];
            const SurfaceSite& b = s.scratch.sites[q];
            EXPECT_TRUE(std::memcmp(&a.point, &b.point, sizeof(Vec3)) == 0 &&
                        std::memcmp(&a.normal, &b.normal, sizeof(Vec3)) == 0 &&
                        std::memcmp(&a.share, &b.share, sizeof(float)) == 0)
                << "step " << step << " site " << q;
        }
        sitesSeen += int64_t(expected.size());
    }
    std::printf("sites %lld over 4 moves, %lld F == 0 band cells of moving bricks kept\n", (long long)sitesSeen,
                (long long)restored);
    EXPECT_GT(sitesSeen, 200);
    EXPECT_GT(restored, 200);
}

}  // namespace
}  // namespace corrode

namespace corrode {
namespace {

// A body with two speed sources in one step (World::stepSurfaces, chem/corrosion.h
// moveSharedSurface): moveSurface with an acid share moves once with the summed F and splits the
// one measured change. The ledgers close on the body's measured mass, the acid takes about what
// it adds to erosion alone, and erosion books about what it books alone (not the acid's).
TEST(SurfaceMove, AcidShareSplitsTheMeasuredMass) {
    const float h = 0.01f, dt = 0.02f;
    const LiquidSampler liquid = uniformFlow(Vec3(1.0f, 0.0f, 0.0f), 0.01f);
    const Vec3 centre(0.5f * 32.0f * h);
    // The acid: 0.02 m/s on the interface cells of the +x cap (facing the flow).
    auto acidOn = [&](const Solid& s, ScalarGrid* acid) {
        acid->reset(s.ls.shape(), 0.0f);
        for (int k = 0; k < 32; ++k)
            for (int j = 0; j < 32; ++j)
                for (int i = 0; i < 32; ++i)
                    if (std::abs(s.ls.phi.at(i, j, k)) < h &&
                        s.ls.shape().cellCenter(i, j, k).x > centre.x + 5.0f * h)
                        acid->at(i, j, k) = 0.02f;
    };
    // Erosion alone, for its mass.
    Solid alone = sphereSolid(32, h, 10.0f * h);
    computeErosionSpeed(sand(), alone.ls, alone.body, liquid, nullptr, SpeedWrite::Overwrite, &alone.speed,
                        &alone.speedScratch);
    const SurfaceMoveResult ra = moveSurface(alone.density, dt, AdvectSettings{}, 0.5f, &alone.state, &alone.ls,
                                             &alone.speed, &alone.scratch);
    // Both: each share extended on its own, summed.
    Solid s = sphereSolid(32, h, 10.0f * h);
    const double mass0 = bodyMass(s);
    computeErosionSpeed(sand(), s.ls, s.body, liquid, nullptr, SpeedWrite::Overwrite, &s.speed, &s.speedScratch);
    ScalarGrid acid;
    acidOn(s, &acid);
    extendSpeed(s.ls, &acid);
    extendSpeed(s.ls, &s.speed);
    double acidFirst = 0.0;
    for (int64_t c = 0; c < acid.cellCount(); ++c) {
        const float d = surfaceDelta(s.ls.phi[c], h);
        if (d > 0.0f) acidFirst += double(s.density[c]) * d * acid[c] * h * h * h * dt;
        s.speed[c] += acid[c];
    }
    const SurfaceMoveResult r = moveSurface(s.density, dt, AdvectSettings{}, 0.5f, &s.state, &s.ls, &s.speed,
                                            &s.scratch, nullptr, nullptr, &acid);
    const double drop = mass0 - bodyMass(s);
    const double booked = r.acidMass + r.erodedMass - r.depositedMass;
    std::printf("one move, two sources: body mass drop %.6e kg, booked %.6e (acid %.6e, first order %.6e; "
                "eroded %.6e, alone %.6e; deposited %.3e)\n",
                drop, booked, r.acidMass, acidFirst, r.erodedMass, ra.erodedMass, r.depositedMass);
    ASSERT_TRUE(r.moved);
    ASSERT_GT(acidFirst, 0.0);
    ASSERT_GT(ra.erodedMass, 0.0);
    EXPECT_NEAR(booked, drop, 1e-3 * drop) << "the ledgers close on the measured mass";
    // What the acid's share took off beyond erosion alone (0.0257 kg) is what it is booked (0.0259);
    // both sources' first-order estimates are ~10 % above the measured change here, alike.
    const double acidOwn = drop - ra.erodedMass;
    EXPECT_NEAR(r.acidMass, acidOwn, 0.05 * acidOwn) << "the acid takes its own share";
    EXPECT_NEAR(r.acidMass, acidFirst, 0.15 * acidFirst) << "about its first-order share";
    EXPECT_NEAR(r.erodedMass, ra.erodedMass, 0.01 * ra.erodedMass) << "erosion books what it moved";
    EXPECT_NEAR(s.state.step.erodedMass, r.erodedMass, 0.0);
}

}  // namespace
}  // namespace corrode
