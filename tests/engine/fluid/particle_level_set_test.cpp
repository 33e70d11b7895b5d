// The particle level set inside the fluid step (issue 24's volume test, the resting tank with
// particles on, thin liquid left hanging after a dam break), with the volume ledger off
// (FluidSettings::conserveVolume = false: the methods' own drift, which the ledger would hide).
// Each run prints its numbers beside the goal; see the comments for what is asserted and why.

#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <string>
#include <vector>

#include "core/parallel.h"
#include "fluid/fluid.h"
#include "fluid/fluid_scenes.h"
#include "../bundled_scene.h"
#include "quick_tests.h"

namespace corrode {
namespace {

constexpr float kDt = 1.0f / 60.0f;

struct OneThread : ScopedThreadCount {
    OneThread() : ScopedThreadCount(1) {}
};

// A sloshing tank: a tilted surface released at rest (quasi-2D, 4 cells deep), as fluid_test.
FluidScene sloshScene(const Vec3i& res) {
    FluidScene sc = tankScene(res, 1.0f / float(res.x), 0.0f);
    const float H = float(res.y) / float(res.x);
    sc.liquid.clear();
    sc.liquid.push_back(
        [H](const Vec3& p) { return (p.y - (0.45f * H + 0.3f * H * (p.x - 0.5f))) * 0.95f; });
    return sc;
}

// ParticlesAirOnePhase: ParticlesAir with the escaped air particles deleted
// (LiquidSurfaceSettings::deleteEscapedAir, session 20).
// ParticlesAirBySide (session 24): ParticlesAir with the far-escape deletion by side: liquid
// particles kept to 1.25 cells into the air, air particles deleted past 0.3 cells into the
// liquid (LiquidSurfaceSettings::deleteEscapedAirCells).
enum class Mode { Plain, Particles, PlainAir, ParticlesAir, ParticlesAirOnePhase, ParticlesAirBySide };
void applyMode(Mode m, FluidSettings* s) {
    s->conserveVolume = false;
    const bool air =
        m == Mode::ParticlesAir || m == Mode::ParticlesAirOnePhase || m == Mode::ParticlesAirBySide;
    s->surface.particles = m == Mode::Particles || air;
    if (m == Mode::PlainAir || air) s->surface.airProjectionIterations = 30;
    if (air) s->surface.deleteEscapedCells = 0.5f;
    s->surface.deleteEscapedAir = m == Mode::ParticlesAirOnePhase;
    if (m == Mode::ParticlesAirBySide) {
        s->surface.deleteEscapedCells = 1.25f;
        s->surface.deleteEscapedAirCells = 0.3f;
    }
}

struct Drift {
    double worst = 0, last = 0;  // max |V / V0 - 1| over the run; V / V0 - 1 at its end
    double gain = 0;             // max (V / V0 - 1, 0) over the run
    double surfaceMs = 0;        // mean per frame
    // The volume's change over each surface stage summed over the run, over V0
    // (LiquidSurfaceStats::dv*): advection, correction, redistancing, correction after it.
    double advect = 0, correct = 0, redistance = 0, recorrect = 0;
    // Both corrections' change split by the side that won each cell (air particles: phi+,
    // liquid particles: phi-); the transport velocity's own change, sum f div(u) h^3 dt, over
    // the liquid cells and over the air cells holding part of a cell of liquid: the surface's
    // (after its own air projection) and, with fluidDiv, the fluid's (after
    // makeAirDivergenceFree; the air cells next to the liquid, airLayer 1, apart).
    double correctAir = 0, correctLiquid = 0;
    double transportLiquid = 0, transportAir = 0;
    double fluidLiquid = 0, fluidAir = 0, fluidAirLayer1 = 0;
    double rate[3] = {0, 0, 0}, rateTime = 0;  // the last sub-step's fluid rates, pending
    void flushRates(double t) {
        fluidLiquid += rate[0] * (t - rateTime);
        fluidAir += rate[1] * (t - rateTime);
        fluidAirLayer1 += rate[2] * (t - rateTime);
        rate[0] = rate[1] = rate[2] = 0;
    }
    int64_t escaped = 0, escapedDeleted = 0;  // over the run
};
Drift run(const FluidSettings& settings, int frames, FluidState* s, bool fluidDiv = false) {
    Drift d;
    const double v0 = s->surface.volume();
    s->surface.setMeasureStageVolumes(true);
    s->stageProbe = [&d, v0, fluidDiv](const char* stage, const FluidState& st) {
        if (fluidDiv && std::strcmp(stage, "extrapolate") == 0) {
            const Vec3i n = st.cells.size;
            const float h = st.cells.spacing;
            const ScalarGrid& phi = st.surface.phi();
            const bool layers = st.airLayer.size() == size_t(st.cells.cellCount());
            for (int k = 0; k < n.z; ++k)
                for (int j = 0; j < n.y; ++j)
                    for (int i = 0; i < n.x; ++i) {
                        const float p = phi.at(i, j, k);
                        const double f = std::clamp(0.5f - p / h, 0.0f, 1.0f);
                        if (!(f > 0.0)) continue;
                        const double div =
                            double(st.mac.u.at(i + 1, j, k) - st.mac.u.at(i, j, k) +
                                   st.mac.v.at(i, j + 1, k) - st.mac.v.at(i, j, k) +
                                   st.mac.w.at(i, j, k + 1) - st.mac.w.at(i, j, k)) *
                            h * h / v0;  // 1/s
                        d.rate[p < 0.0f ? 0 : 1] += f * div;
                        if (p >= 0.0f && layers && st.airLayer[size_t(phi.index(i, j, k))] == 1)
                            d.rate[2] += f * div;
                    }
            d.rateTime = st.time;
            return;
        }
        if (fluidDiv && std::strcmp(stage, "solids") == 0) d.flushRates(st.time);
        if (std::strcmp(stage, "surface") != 0) return;  // once per sub-step
        const LiquidSurfaceStats& ls = st.surface.stats();
        d.advect += ls.dvAdvectPhi / v0;
        d.correct += (ls.dvCorrect + ls.dvExtend) / v0;
        d.redistance += ls.dvRedistance / v0;
        d.recorrect += ls.dvRecorrect / v0;
        d.correctAir += ls.dvCorrectAir / v0;
        d.correctLiquid += ls.dvCorrectLiquid / v0;
        d.transportLiquid += ls.dvDivLiquid / v0;
        d.transportAir += ls.dvDivAir / v0;
        d.escaped += ls.escaped;
        d.escapedDeleted += ls.escapedDeleted;
    };
    for (int f = 0; f < frames; ++f) {
        const FluidStats st = stepFluid(settings, kDt, s);
        if (fluidDiv) d.flushRates(s->time);
        d.last = st.liquidVolume / v0 - 1;
        d.worst = std::max(d.worst, std::abs(d.last));
        d.gain = std::max(d.gain, d.last);
        d.surfaceMs += st.surfaceMs / frames;
    }
    s->stageProbe = nullptr;
    s->surface.setMeasureStageVolumes(false);
    return d;
}

// Liquid cells (phi < 0) outside the largest 6-connected liquid region, and liquid cells more
// than 2 cells above the level the liquid would have at rest (from its volume): the sheets and
// drops that hang in the air after the flow has settled.
struct Stray {
    int64_t detached = 0, high = 0, liquid = 0;
};
Stray strayLiquid(const FluidState& s) {
    const Vec3i n = s.cells.size;
    const ScalarGrid& phi = s.surface.phi();
    const int64_t cells = s.cells.cellCount();
    std::vector<int> label(size_t(cells), -1);
    std::vector<int64_t> sizes, stack;
    Stray r;
    for (int64_t c = 0; c < cells; ++c) {
        if (!(phi[c] < 0.0f) || label[size_t(c)] >= 0) continue;
        const int id = int(sizes.size());
        sizes.push_back(0);
        stack.assign(1, c);
        label[size_t(c)] = id;
        while (!stack.empty()) {
            const int64_t q = stack.back();
            stack.pop_back();
            ++sizes[size_t(id)];
            const int i = int(q % n.x), j = int((q / n.x) % n.y), k = int(q / (int64_t(n.x) * n.y));
            const int nb[6][3] = {{1, 0, 0}, {-1, 0, 0}, {0, 1, 0}, {0, -1, 0}, {0, 0, 1}, {0, 0, -1}};
            for (const auto& o : nb) {
                const int a = i + o[0], b = j + o[1], e = k + o[2];
                if (a < 0 || b < 0 || e < 0 || a >= n.x || b >= n.y || e >= n.z) continue;
                const int64_t m = phi.index(a, b, e);
                if (phi[m] < 0.0f && label[size_t(m)] < 0) {
                    label[size_t(m)] = id;
                    stack.push_back(m);
                }
            }
        }
    }
    int64_t largest = 0;
    for (const int64_t z : sizes) largest = std::max(largest, z);
    const float h = s.cells.spacing;
    const double level = s.surface.volume() / (double(n.x) * n.z * h * h);  // m
    for (int64_t c = 0; c < cells; ++c) {
        if (label[size_t(c)] < 0) continue;
        ++r.liquid;
        if (sizes[size_t(label[size_t(c)])] != largest) ++r.detached;
        const int j = int((c / n.x) % n.y);
        if ((j + 0.5) * h > level + 2.0 * h) ++r.high;
    }
    return r;
}

TEST(ParticleLevelSet, RestingTankStaysAtRestWithParticlesAndNoLedger) {
    // The hydrostatic tank of fluid_test (16^3, H = 0.5 m, 1000 steps of 1/60 s) with the
    // particle level set, the air projection and the far-escape deletion on, and no ledger:
    // max |u| below 1e-3 sqrt(g H), the volume within 1e-4, no particle escapes.
    OneThread one;
    FluidScene sc = tankScene(Vec3i(16), 1.0f / 16.0f, 0.5f);
    applyMode(Mode::ParticlesAir, &sc.settings);
    FluidState s;
    resetFluid(sc.config, sc.settings, sc.liquid, &s);
    const double v0 = s.surface.volume();
    double maxSpeed = 0, drift = 0;
    int64_t escaped = 0;
    const int steps = quickTestsSkipping("700 of the 1000 steps") ? 300 : 1000;
    for (int n = 0; n < steps; ++n) {
        const FluidStats st = stepFluid(sc.settings, kDt, &s);
        maxSpeed = std::max(maxSpeed, st.maxSpeed);
        drift = std::max(drift, std::abs(st.liquidVolume / v0 - 1));
        escaped += s.surface.stats().escaped;
    }
    const double limit = 1e-3 * std::sqrt(9.81 * 0.5);
    std::printf(
        "resting tank, particles on, no ledger: max |u| %.3g m/s (limit %.3g), volume drift "
        "%.2e (limit 1e-4), escaped particles %lld, particles %lld\n",
        maxSpeed, limit, drift, (long long)escaped, (long long)s.surface.particleCount());
    EXPECT_LT(maxSpeed, limit);
    EXPECT_LT(drift, 1e-4);
}

TEST(ParticleLevelSet, VolumeDriftOverTenSecondsSideBySide) {
    // Issue 24: "drift at most 1% over 10 s of dam break and of sloshing with particles on; the
    // plain level set measurably worse". No ledger (the methods' own drift). A table: the
    // sloshing tank and the dam break (a = 8 and 16 cells) at two resolutions, the plain and the
    // particle level set (with the far-escape deletion of the bundled scenes), each with the air
    // velocity as extrapolated (FluidSettings::airDivergenceLayers = 0, before session 19) and
    // made divergence-free (the default, 3 layers), and the bundled scenes' options (plus 30
    // sweeps of the surface's own air projection; session 18's best, with the air extrapolated:
    // sloshing +1.5%, dam break -25%).
    //  - Sessions 17-18 found the drift of the sloshing tank in the transporting velocity: the
    //    extrapolated air velocity is not divergence-free (~0.19 of the surface's speed per cell
    //    against ~1e-6 in the liquid) and compresses the liquid moved into those cells within
    //    the step (-5.3% at 24 cells, -4.8% at 48: not a spatial error). With the air cells made
    //    divergence-free by their outward faces (fluid.cpp, makeAirDivergenceFree) the worst
    //    drift is 0.56% at 24 and 0.25% at 48 (-0.40% and -0.04% at 10 s), nearly all in phi's
    //    advection (its own spatial error, shrinking with h; the particles' correction and
    //    reseeding change it by 0.02%: the +1.5% of session 18 was the surface's air projection,
    //    not a bias of the particles). Asserted: the particle level set within 1% at both
    //    resolutions (with the air projection too), and at most a quarter of the extrapolated
    //    air's drift.
    //  - The dam break still loses 29-30% at both resolutions with the bundled options, 47-49%
    //    without the air projection (not met): in bursts at the
    //    impact on the far wall and the plunging wave (0.5-0.8 s: advection -6%, redistancing
    //    -9% in 15 frames at a = 8, the same at a = 16), where the run-up sheet is thinner than
    //    a cell; without the far-escape deletion the particles and the redistancing fight
    //    (stranded liquid particles re-correct every step what the redistancing removes). What
    //    is asserted is the figure reached (chaotic: one run says little) and that the plain
    //    level set is worse.
    //  - Session 20 found the particles' own part of that loss: escaped air particles (the
    //    trapped air of the impact and the plunge, and air stuck in the corners) carve holes in
    //    the liquid that the one-phase fluid treats as p = 0 air, the liquid drains into them
    //    and the particles carve them again every step. With them deleted (the last variant,
    //    LiquidSurfaceSettings::deleteEscapedAir, off by default) the dam break's worst drift is
    //    14.4% at 24 cells and 9.6% at 48 (29.0% and 29.9% with the same options otherwise);
    //    what is left comes from sheets thinner than a cell (the run-up film on the far wall,
    //    one cell thick, and the plunging jet), which no correction on this grid can hold. The
    //    sloshing tank: 0.76% (0.72%). Not robust yet: nothing then takes back what the liquid
    //    particles add, and with more sub-steps (cfl 1) the dam break gains 50-110% instead
    //    (VolumeTimeSeries with PLS_MODE=4 PLS_CFL=1); at the default cfl 3 and at 2 the worst
    //    is 8-17% over reseedEvery 10..40 (the old correction 16-39%).
    //  - Session 22 (the last variant, the fair comparison): with the same options as the
    //    particles (divergence-free air and the surface's air projection) the plain level set
    //    loses no more than the particle level set: 27.5% against 29.0% worst at a = 8 (21.0%
    //    against 29.9% at a = 16, VolumeTimeSeries PLS_MODE=2 / 3 PLS_RES=2, sampled every 15
    //    frames, as are the figures of the changes tried below). The assertion
    //    below that the plain level set is worse compares against the plain level set without
    //    the air projection; the particles themselves add nothing in the dam break yet. Where
    //    the volume goes (VolumeTimeSeries, its new columns): the liquid and the air particles'
    //    corrections cancel (+18.4% and -18.4% of V0 in the first second at a = 8); the loss is
    //    in advection and redistancing, in bursts at 0.5-0.95 s (the plunging jet), and a part
    //    of it is the transport velocity's own divergence in the air cells that hold part of a
    //    cell of liquid (0 <= phi < h / 2): sum f div(u) h^3 dt = -4.2% of V0 over 0.5-0.75 s
    //    with the surface's air projection (advection -11.0% then), -9.7% with the fluid's
    //    velocity alone, all of it in the air cells next to the liquid (airLayer 1: cells with
    //    no face towards layer 2, which makeAirDivergenceFree leaves; the liquid cells 0.00%).
    //    Tried and not kept (each run is chaotic; +-3% between close variants is noise):
    //    phi traced through the MAC interpolant instead of the cell-centred velocity (plain
    //    without the air projection 52% -> 39%, particles 29% -> 32%), sub-cell cells (|phi| <
    //    h / 2, no neighbour of the other sign) kept through the redistancing (plain 27% -> 22%,
    //    particles 29% -> 31% at a = 8 and 30% -> 34% at a = 16), escaped air particles deleted
    //    only away from the largest or an open air region (29% -> 31%), and 100 / 300 sweeps of
    //    the surface's air projection instead of 30 (plain 16% / 21%, particles 24% / 22%).
    //  - Session 24 (the last row): the far-escape deletion by side, the method alone. The
    //    bundled 0.5 cells for both signs keeps the grid and the particles from fighting, but
    //    deletes the liquid particles of a sheet thinner than a cell as soon as it is half a
    //    cell gone; without any deletion the escaped air carves the pool (77% lost). With the
    //    liquid particles kept to 1.25 cells into the air and the air particles deleted past
    //    0.3 cells into the liquid (deleteEscapedAirCells): 16.6% worst at a = 8 (plain 27.5%)
    //    and 15.2% at a = 16 (plain 21.1%), the sloshing tank as before (0.72%, 0.34%); the
    //    stages show the price: the liquid particles re-correct (+20% and +39% of V0 summed)
    //    what the redistancing takes (-77%). Across cfl 1-3 and reseedEvery 10-40:
    //    FarEscapesBySideAcrossCflAndReseeding (mean 12.1% against the plain 22.1%). Tried and
    //    not kept: escaped air deleted only where its 3^3 or 5^3 cells are all liquid (trapped
    //    air: 29.0% -> 29.1%; none is that deep), the liquid particles never deleted (air 0.5:
    //    13.0% at cfl 3, but +34% at cfl 1), the air's distance 0.2-0.25 (gains of 9-95%).
    //    The volume control (a correction) on top: VolumeControlPutsTheDriftBackByTheFlow.
    OneThread one;
    const int frames = 600;
    struct Variant {
        const char* name;
        Mode mode;
        int airLayers;
    };
    const Variant variants[9] = {
        {"plain, air extrapolated", Mode::Plain, 0},
        {"particles, air extrapolated", Mode::Particles, 0},
        {"plain, air divergence-free", Mode::Plain, 3},
        {"particles, air divergence-free", Mode::Particles, 3},
        {"particles, air divergence-free + air projection", Mode::ParticlesAir, 3},
        {"particles, air extrapolated + air projection", Mode::ParticlesAir, 0},  // session 18
        {"particles, div-free + air proj., air escapes deleted", Mode::ParticlesAirOnePhase, 3},
        {"plain, air divergence-free + air projection", Mode::PlainAir, 3},  // session 22
        {"particles, div-free + air proj., far escapes by side", Mode::ParticlesAirBySide, 3},
    };
    struct Scene {
        const char* name;
        bool dam;
        int r;  // 1: 24 cells across, 2: 48
    };
    const Scene scenes[4] = {{"sloshing 24x16x4", false, 1},
                             {"sloshing 48x32x4", false, 2},
                             {"dam break a = 8 (24x24x4)", true, 1},
                             {"dam break a = 16 (48x48x4)", true, 2}};
    // At 48 cells only the particle level set with the air extrapolated, divergence-free, and
    // divergence-free with the bundled scenes' options.
    auto runs = [](const Scene& sc, int v) {
        return sc.r == 1 || v == 1 || v == 3 || v == 4 || v == 6 || v == 7 || v == 8;
    };
    const bool quick = quickTestsSkipping(
        "the 48-cell scenes, the far escapes by side (FarEscapesBySideAcrossCflAndReseeding "
        "keeps a dam break of it) and the printed-only rows (extrapolated air with the plain "
        "level set or the air projection, the plain level set with the air projection)");
    const auto printedOnly = [](int v) { return v == 0 || v == 5 || v == 7; };
    Drift d[4][9];
    std::printf("%-28s %-48s %9s %9s %8s %8s %8s %8s %8s\n", "scene", "surface, air velocity",
                "at 10 s", "worst", "advect", "correct", "redist", "recorr", "escapes");
    for (int c = 0; c < 4; ++c)
        for (int v = 0; v < 9; ++v) {
            if (!runs(scenes[c], v) || (quick && (scenes[c].r == 2 || v == 8 || printedOnly(v))))
                continue;
            const int r = scenes[c].r;
            FluidScene sc = scenes[c].dam ? damBreakScene(Vec3i(24 * r, 24 * r, 4), 8 * r, 0.1f)
                                          : sloshScene(Vec3i(24 * r, 16 * r, 4));
            applyMode(variants[v].mode, &sc.settings);
            if (variants[v].mode == Mode::Particles) sc.settings.surface.deleteEscapedCells = 0.5f;
            sc.settings.airDivergenceLayers = variants[v].airLayers;
            FluidState s;
            resetFluid(sc.config, sc.settings, sc.liquid, &s);
            d[c][v] = run(sc.settings, frames, &s);
            const Drift& x = d[c][v];
            std::printf("%-28s %-48s %+8.2f%% %8.2f%% %+7.2f%% %+7.2f%% %+7.2f%% %+7.2f%% %8lld\n",
                        scenes[c].name, variants[v].name, 100 * x.last, 100 * x.worst,
                        100 * x.advect, 100 * x.correct, 100 * x.redistance, 100 * x.recorrect,
                        (long long)x.escaped);
        }
    std::printf("(volume V / V0 - 1 at 10 s and worst |V / V0 - 1| over the run, no ledger; goal "
                "1%%; the stages' changes summed over the run)\n");
    for (int c = 0; c < 4; ++c) {
        if (quick && scenes[c].r == 2) continue;
        const Drift& p = d[c][3];
        if (!scenes[c].dam) {
            EXPECT_LT(p.worst, 0.01) << scenes[c].name;  // the goal: met (0.56%, 0.25%)
            EXPECT_LT(d[c][4].worst, 0.01) << scenes[c].name;
            EXPECT_LT(d[c][6].worst, 0.01) << scenes[c].name;
            if (!quick) {
                EXPECT_LT(d[c][8].worst, 0.01) << scenes[c].name;
            }
            EXPECT_LT(p.worst, 0.25 * d[c][1].worst) << scenes[c].name;
        } else {
            // Reached (goal 1%: not met): the bundled options 29% / 30%, as in session 18 with
            // the air projection alone (28% at 24 cells); without it the divergence-free air
            // loses about two thirds of what the extrapolated air lost (49% / 47% against
            // 77% / 74%).
            EXPECT_LT(d[c][4].worst, 0.35) << scenes[c].name;
            EXPECT_LT(p.worst, 0.75 * d[c][1].worst) << scenes[c].name;
            // Session 20: with the escaped air particles deleted as well (deleteEscapedAir),
            // 14.4% at 24 cells and 9.6% at 48 against 29.0% and 29.9% (still not the goal).
            EXPECT_LT(d[c][6].worst, 0.20) << scenes[c].name;
            EXPECT_LT(d[c][6].worst, 0.6 * d[c][4].worst) << scenes[c].name;
            // Session 24: the far escapes deleted by side, measurably better than the plain
            // level set with the same options (17.5% against 27.5% at a = 8, 15.2% against
            // 21.1% at a = 16); across cfl and reseeding in FarEscapesBySideAcrossCflAndReseeding.
            if (!quick) {
                EXPECT_LT(d[c][8].worst, 0.85 * d[c][7].worst) << scenes[c].name;
                EXPECT_LT(d[c][8].gain, 0.06) << scenes[c].name;
            }
        }
    }
    EXPECT_LT(d[0][2].worst, 0.01);           // the plain level set too (no escapes there)
    // The dam break: the plain level set worse than the particles with the air projection, when
    // it runs without it (d[2][7], with it, is printed: not worse, see above).
    EXPECT_LT(d[2][4].worst, d[2][2].worst);
}

TEST(ParticleLevelSet, FarEscapesBySideAcrossCflAndReseeding) {
    // Session 24 (issue 24: the particle level set measurably better than the plain one on the
    // dam break, without the ledger, robustly): the method alone, no correction. The far-escape
    // deletion by side (Mode::ParticlesAirBySide: liquid particles kept to 1.25 cells into the
    // air, air particles deleted past 0.3 cells into the liquid) against the plain level set
    // with the same options (divergence-free air, 3 layers; the surface's air projection, 30
    // sweeps), the dam break a = 8 at cfl 1, 2, 3 and reseedEvery 10, 20, 40 (the plain level
    // set has no reseeding: one run per cfl). Measured (Release, worst |V / V0 - 1| over 10 s):
    //   by side:  cfl 1: 7.0 8.2 6.0%, cfl 2: 11.1 11.7 14.5%, cfl 3: 14.4 16.6 19.8%
    //             (mean 12.1%, at most 19.8%; the largest gain at any time +4.7%, at 10 s +0.4%)
    //   plain:    cfl 1: 19.5%, cfl 2: 19.2%, cfl 3: 27.5% (mean 22.1%; it gains +17% and
    //             +19% for a while at cfl 1 and 2 before it loses)
    //   the bundled options (0.5 cells for both): mean 25.0%, at most 39.5%.
    // Asserted: the mean at most 0.7 of the plain level set's, the worst below the plain's worst,
    // no run gaining more than 6% at any time (session 20's deleteEscapedAir gained 50-110%). Still far from the 1% (see VolumeControlPutsTheDriftBackByTheFlow
    // for the correction that gets nearer).
    OneThread one;
    const bool quick = quickTestsSkipping("all but cfl 3 with reseedEvery 20");
    const float cfls[3] = {1.0f, 2.0f, 3.0f};
    const int reseeds[3] = {10, 20, 40};
    double sum = 0, worst = 0, gain = 0, plainSum = 0, plainWorst = 0;
    int runs = 0, plainRuns = 0;
    for (int c = 0; c < 3; ++c) {
        if (quick && c != 2) continue;
        for (int r = -1; r < 3; ++r) {  // -1: the plain level set
            if (quick && r == 0) continue;
            if (quick && r == 2) continue;
            FluidScene sc = damBreakScene(Vec3i(24, 24, 4), 8, 0.1f);
            applyMode(r < 0 ? Mode::PlainAir : Mode::ParticlesAirBySide, &sc.settings);
            sc.settings.airDivergenceLayers = 3;
            sc.settings.cfl = cfls[c];
            if (r >= 0) sc.settings.surface.reseedEvery = reseeds[r];
            FluidState s;
            resetFluid(sc.config, sc.settings, sc.liquid, &s);
            const Drift d = run(sc.settings, 600, &s);
            std::printf("dam break a = 8, cfl %.0f, %s: worst %.2f%%, at 10 s %+.2f%%, largest gain %+.2f%%\n",
                        cfls[c], r < 0 ? "plain level set" : ("by side, reseedEvery " + std::to_string(reseeds[r])).c_str(),
                        100 * d.worst, 100 * d.last, 100 * d.gain);
            if (r < 0) {
                plainSum += d.worst;
                plainWorst = std::max(plainWorst, d.worst);
                ++plainRuns;
            } else {
                sum += d.worst;
                worst = std::max(worst, d.worst);
                gain = std::max(gain, d.gain);
                ++runs;
            }
        }
    }
    std::printf("by side: mean %.2f%%, worst %.2f%%, largest gain %+.2f%%; plain: mean %.2f%%, worst %.2f%% "
                "(no ledger, the methods alone)\n",
                100 * sum / runs, 100 * worst, 100 * gain, 100 * plainSum / plainRuns, 100 * plainWorst);
    EXPECT_LT(sum / runs, 0.7 * plainSum / plainRuns);
    EXPECT_LT(worst, plainWorst);
    EXPECT_LT(gain, 0.06);
}

TEST(ParticleLevelSet, VolumeControlPutsTheDriftBackByTheFlow) {
    // Session 24: the volume control (FluidSettings::volumeControlRate; Kim, Liu, Llamas, Jiao,
    // Rossignac 2007): a CORRECTION, not the surface's method. The surface's own drift so far
    // (FluidState::volumeDrift) is asked back as a divergence source in every liquid cell of the
    // pressure projection (div u = min(rate, 1/dt) (-drift) / V), so the liquid is moved back
    // by the flow, not offset uniformly as the ledger does (the ledger is off here). The table:
    // the methods' own drift (rate 0, as VolumeDriftOverTenSecondsSideBySide) beside the drift
    // with the control at 60/s, for the plain and the particle level set with the bundled
    // options (divergence-free air, 3 layers, and the surface's air projection, 30 sweeps;
    // the particles with the far-escape deletion), at the default cfl 3 and at 2 and 1.
    // Measured (Release; worst |V / V0 - 1| over 10 s, then V / V0 - 1 at 10 s):
    //   sloshing 24x16x4:      plain 0.76% -> 0.06%, particles 0.72% -> 0.06%
    //   dam break a = 8, cfl 3: plain 27.5% -> 4.9%, particles 29.0% -> 4.5% (at 10 s -0.09 / +0.01%)
    //   cfl 2:                 plain 19.2% -> 4.1%, particles 25.9% -> 7.1%
    //   cfl 1:                 plain 19.5% -> 2.9%, particles 22.4% -> 1.6%
    //   a = 16 (48x48x4):      plain 21.0% -> 2.2%, particles 29.9% -> 1.7%
    // What is left of the worst are single sub-steps' bursts (the impact on the far wall at
    // 0.2 s, the plunging jet at 0.7 s: -2 to -3% of V0 in one sub-step's advance), which the
    // control puts back over the next sub-steps: the volume at 10 s is within 0.1% everywhere.
    // The 1% over the whole run is met by the sloshing tank, not by the dam break (nor by
    // the methods themselves, see VolumeDriftOverTenSecondsSideBySide).
    OneThread one;
    struct Case {
        const char* name;
        bool dam;
        int r;
        float cfl;
    };
    const Case cases[5] = {{"sloshing 24x16x4", false, 1, 3.0f},
                           {"dam break a = 8, cfl 3", true, 1, 3.0f},
                           {"dam break a = 8, cfl 2", true, 1, 2.0f},
                           {"dam break a = 8, cfl 1", true, 1, 1.0f},
                           {"dam break a = 16, cfl 3", true, 2, 3.0f}};
    const char* methods[2] = {"plain level set", "particle level set"};
    const bool quick = quickTestsSkipping("all but the dam break a = 8 at cfl 3, with the control");
    std::printf("%-26s %-20s %14s %14s %14s %14s\n", "scene", "surface", "own worst", "own at 10 s",
                "control worst", "at 10 s");
    for (int c = 0; c < 5; ++c)
        for (int m = 0; m < 2; ++m) {
            if (quick && c != 1) continue;
            Drift d[2];
            for (int k = 0; k < 2; ++k) {
                if (quick && k == 0) continue;
                const int r = cases[c].r;
                FluidScene sc = cases[c].dam ? damBreakScene(Vec3i(24 * r, 24 * r, 4), 8 * r, 0.1f)
                                             : sloshScene(Vec3i(24 * r, 16 * r, 4));
                applyMode(m ? Mode::ParticlesAir : Mode::PlainAir, &sc.settings);
                sc.settings.airDivergenceLayers = 3;
                sc.settings.cfl = cases[c].cfl;
                sc.settings.volumeControlRate = k ? 60.0f : 0.0f;
                FluidState s;
                resetFluid(sc.config, sc.settings, sc.liquid, &s);
                d[k] = run(sc.settings, 600, &s);
            }
            std::printf("%-26s %-20s %13.2f%% %+13.2f%% %13.2f%% %+13.2f%%\n", cases[c].name,
                        methods[m], 100 * d[0].worst, 100 * d[0].last, 100 * d[1].worst,
                        100 * d[1].last);
            EXPECT_LT(std::abs(d[1].last), 0.005) << cases[c].name << ", " << methods[m];
            EXPECT_LT(d[1].worst, cases[c].dam ? 0.10 : 0.005) << cases[c].name << ", " << methods[m];
            if (!quick) {
                EXPECT_LT(d[1].worst, 0.35 * d[0].worst) << cases[c].name << ", " << methods[m];
            }
        }
    std::printf("(no ledger; own: the method alone; control: the volume control at 60/s, a "
                "correction)\n");
}

// The bundled dam break (assets/scenes/dam_break.json: a column hitting a block, the volume
// ledger on as the scenes run) at fluid.resolution = 32, 3.5 s: with the default
// particle level set, escaped liquid particles stranded in the air keep correcting phi every
// step (thousands of escapes a step, growing), so thin liquid stays in the air and the tank does
// not calm down; with deleteEscapedCells = 0.5 and the air projection the escapes fall to about
// a hundred a step, the liquid is one pool and the kinetic energy follows the plain level set's.
// Asserted on the second: no liquid cell outside the largest connected region nor more than 2
// cells above the level at rest, and the kinetic energy at most twice the plain run's.
struct BundledRun {
    Stray stray;
    double ke = 0;
    int64_t escapes = 0;  // escaped particles in the last step
    double particleMs = 0;
};
BundledRun runBundledDamBreak(int mode, int frames) {
    SceneDef def;
    World w;
    // Mode 2 is the scene as bundled (particles, delete_escaped_cells 0.5, 30 sweeps of the air
    // projection); 0 and 1 turn the two options off.
    std::vector<std::string> over = {"fluid.resolution=32"};
    if (mode == 3) {  // session 24: the far escapes deleted by side
        over.push_back("fluid.surface.delete_escaped_cells=1.25");
        over.push_back("fluid.surface.delete_escaped_air_cells=0.3");
    }
    if (mode < 2) {
        over.push_back(std::string("fluid.surface.particles=") + (mode == 0 ? "false" : "true"));
        over.push_back("fluid.surface.delete_escaped_cells=0");
        over.push_back("fluid.surface.air_projection_iterations=0");
    }
    BundledRun r;
    EXPECT_EQ(buildBundledScene("dam_break", &def, &w, over), "");
    const LiquidSurfaceSettings& ss = w.fluid().state.surface.settings();
    EXPECT_EQ(ss.particles, mode > 0);
    EXPECT_EQ(ss.airProjectionIterations, mode >= 2 ? 30 : 0);
    EXPECT_EQ(ss.deleteEscapedCells, mode == 3 ? 1.25f : mode == 2 ? 0.5f : 0.0f);
    for (int f = 0; f < frames; ++f) {
        w.step(def.timeStep);
        const LiquidSurfaceStats& ls = w.fluid().state.surface.stats();
        r.particleMs += (ls.advectParticles + ls.correct + ls.radii + ls.reseed) / frames;
    }
    r.stray = strayLiquid(w.fluid().state);
    r.ke = w.fluid().stats.kineticEnergy;
    r.escapes = w.fluid().state.surface.stats().escaped;
    return r;
}

TEST(ParticleLevelSet, BundledDamBreakLeavesNoHangingLiquid) {
    OneThread one;
    const int frames = 210;  // 3.5 s
    const char* names[4] = {"plain level set", "particle level set (defaults)",
                            "particles + air projection + far escapes deleted",
                            "the same, far escapes by side (1.25 / 0.3 cells)"};
    BundledRun r[4];
    const bool quick = quickTestsSkipping(
        "the printed-only default particle level set and the far escapes by side");
    for (int m = 0; m < 4; ++m) {
        if (quick && (m == 1 || m == 3)) continue;
        r[m] = runBundledDamBreak(m, frames);
        std::printf(
            "bundled dam break at 32, 3.5 s, %s: liquid cells %lld, detached %lld, above the "
            "rest level + 2 cells %lld, kinetic energy %.3g J, escapes in the last step %lld, "
            "particle stages %.2f ms per frame\n",
            names[m], (long long)r[m].stray.liquid, (long long)r[m].stray.detached,
            (long long)r[m].stray.high, r[m].ke, (long long)r[m].escapes, r[m].particleMs);
    }
    EXPECT_EQ(r[2].stray.detached, 0);
    EXPECT_EQ(r[2].stray.high, 0);
    EXPECT_LT(r[2].ke, 2.0 * r[0].ke + 0.05);
    // Session 24: with the far escapes deleted by side, none either (0, 0, 0.51 J).
    if (!quick) {
        EXPECT_EQ(r[3].stray.detached, 0);
        EXPECT_EQ(r[3].stray.high, 0);
        EXPECT_LT(r[3].ke, 2.0 * r[0].ke + 0.05);
    }
}

TEST(ParticleLevelSet, OptionsGiveTheSameBitsForOneAndTwoThreads) {
    // The air projection (red-black sweeps by rows) and the far-escape deletion (serial, in
    // particle order) on a dam break: phi, the particles and the velocity bit for bit alike.
    // Session 24: with the volume control on too (its source from the volume's reduction).
    int saved = threadCount();
    FluidState s[2];
    for (int t = 0; t < 2; ++t) {
        setThreadCount(t + 1);
        FluidScene sc = damBreakScene(Vec3i(24, 24, 4), 8, 0.1f);
        applyMode(Mode::ParticlesAirOnePhase, &sc.settings);
        sc.settings.volumeControlRate = 60.0f;
        resetFluid(sc.config, sc.settings, sc.liquid, &s[t]);
        for (int f = 0; f < 40; ++f) stepFluid(sc.settings, kDt, &s[t]);
    }
    setThreadCount(saved);
    const LiquidParticles& a = s[0].surface.particles();
    const LiquidParticles& b = s[1].surface.particles();
    const bool phi = s[0].surface.phi().data() == s[1].surface.phi().data();
    const bool particles = a.position.size() == b.position.size() &&
                           std::equal(a.sign.begin(), a.sign.end(), b.sign.begin()) &&
                           std::memcmp(a.position.data(), b.position.data(),
                                       a.position.size() * sizeof(Vec3)) == 0;
    const bool vel = s[0].mac.u.data() == s[1].mac.u.data() &&
                     s[0].mac.v.data() == s[1].mac.v.data();
    std::printf("1 vs 2 threads with the options: phi %s, particles %s (%zu), velocity %s\n",
                phi ? "same" : "differ", particles ? "same" : "differ", a.position.size(),
                vel ? "same" : "differ");
    EXPECT_TRUE(phi);
    EXPECT_TRUE(particles);
    EXPECT_TRUE(vel);
    EXPECT_EQ(s[0].volumeDrift, s[1].volumeDrift);
    EXPECT_NE(s[0].volumeDrift, 0.0);
}

}  // namespace
}  // namespace corrode

namespace corrode {
namespace {

// Diagnostics (run by name with --gtest_also_run_disabled_tests): the sloshing tank of
// VolumeDriftOverTenSecondsSideBySide, plain level set, no ledger, with 241 tracer points on the
// initial surface (z = 2 cells) moved by RK2 through the fluid's own velocity (the MAC grid's
// interpolant, the field the surface is moved with): the area under the tracers' polyline against
// the level set's volume. Session 18: tracers -7.10% at 10 s, phi -5.28%: the transport velocity
// itself (the extrapolated air velocity, not divergence-free) loses the volume, so particles that
// move with it cannot restore it. Session 19, with the air made divergence-free
// (FluidSettings::airDivergenceLayers = 3): tracers -1.32%, phi -0.42%.
TEST(ParticleLevelSet, DISABLED_SurfaceTracersAgainstThePlainLevelSet) {
    OneThread one;
    FluidScene sc = sloshScene(Vec3i(24, 16, 4));
    applyMode(Mode::Plain, &sc.settings);
    FluidState s;
    resetFluid(sc.config, sc.settings, sc.liquid, &s);
    const double v0 = s.surface.volume();
    const float h = s.cells.spacing, L = 24 * h, H = 16.0f / 24.0f;
    const int nt = 240;
    std::vector<Vec3> tr;
    for (int q = 0; q <= nt; ++q) {
        const float x = std::clamp(float(q) * L / float(nt), 1e-4f, L - 1e-4f);
        tr.push_back(Vec3(x, 0.45f * H + 0.3f * H * (x - 0.5f), 2 * h));
    }
    auto area = [&]() {
        double a = 0;
        for (int q = 0; q < nt; ++q)
            a += 0.5 * double(tr[size_t(q)].y + tr[size_t(q + 1)].y) *
                 double(tr[size_t(q + 1)].x - tr[size_t(q)].x);
        return a;
    };
    const double a0 = area();
    for (int f = 0; f < 600; ++f) {
        const FluidStats st = stepFluid(sc.settings, kDt, &s);
        EXPECT_EQ(st.substeps, 1);  // the tracers take the frame's one velocity
        for (Vec3& p : tr) {
            const Vec3 mid = p + 0.5f * kDt * s.mac.velocity(p);
            p += kDt * s.mac.velocity(mid);
            p.x = std::clamp(p.x, 1e-4f, L - 1e-4f);
            p.z = 2 * h;
        }
        if ((f + 1) % 120 == 0)
            std::printf("t %.0f s: tracers %+.2f%%, level set %+.2f%%\n", (f + 1) * kDt,
                        100 * (area() / a0 - 1), 100 * (s.surface.volume() / v0 - 1));
    }
}

}  // namespace
}  // namespace corrode

namespace corrode {
namespace {

// Diagnostics (run by name with --gtest_also_run_disabled_tests): one run of
// VolumeDriftOverTenSecondsSideBySide's scenes chosen by environment variables, its volume and
// per-stage changes printed every 15 frames. PLS_SCENE=dam|slosh, PLS_RES=1|2 (the 24-cell or the
// 48-cell version), PLS_MODE=0..4 (Mode: plain, particles, plain + the surface's air projection,
// particles + air projection + far escapes deleted, the same + escaped air deleted),
// PLS_AIR=layers (airDivergenceLayers), PLS_FRAMES, PLS_CFL, and the surface's PLS_PPC
// (particlesPerCell), PLS_RESEED (reseedEvery), PLS_RMAX (particleRadiusMax, cells), PLS_DEL
// (deleteEscapedCells, cells), PLS_DELAIR=0|1 (deleteEscapedAir); session 22: PLS_SPAN (frames
// per printed line), PLS_TALL (the dam break's tank that many times taller), PLS_AIRIT
// (airProjectionIterations), PLS_LEDGER=1 (the volume ledger on); session 24: PLS_VC (the
// volume control's rate, FluidSettings::volumeControlRate, 1/s), PLS_DELA (deleteEscapedAirCells),
// PLS_MODE=5 (the far escapes deleted by side). The line's last columns: the
// corrections split by the side that won each cell, and the volume change the transport velocity
// itself makes (sum f div(u) h^3 dt, Drift) with the surface's and with the fluid's velocity.
TEST(ParticleLevelSet, DISABLED_VolumeTimeSeries) {
    OneThread one;
    auto env = [](const char* k, const char* d) {
        const char* v = std::getenv(k);
        return std::string(v ? v : d);
    };
    const bool dam = env("PLS_SCENE", "dam") == "dam";
    const int r = std::stoi(env("PLS_RES", "1"));
    const int tall = std::stoi(env("PLS_TALL", "1"));  // the dam break's tank this many times taller
    FluidScene sc = dam ? damBreakScene(Vec3i(24 * r, 24 * r * tall, 4), 8 * r, 0.1f)
                        : sloshScene(Vec3i(24 * r, 16 * r, 4));
    applyMode(Mode(std::stoi(env("PLS_MODE", "3"))), &sc.settings);
    sc.settings.airDivergenceLayers = std::stoi(env("PLS_AIR", "3"));
    sc.settings.cfl = std::stof(env("PLS_CFL", "3"));
    sc.settings.surface.particlesPerCell = std::stoi(env("PLS_PPC", "8"));
    if (std::getenv("PLS_DELAIR")) sc.settings.surface.deleteEscapedAir = env("PLS_DELAIR", "1") != "0";
    sc.settings.surface.reseedEvery = std::stoi(env("PLS_RESEED", "20"));
    if (std::getenv("PLS_LEDGER")) sc.settings.conserveVolume = env("PLS_LEDGER", "1") != "0";
    if (std::getenv("PLS_AIRIT"))
        sc.settings.surface.airProjectionIterations = std::stoi(env("PLS_AIRIT", "30"));
    sc.settings.surface.particleRadiusMax = std::stof(env("PLS_RMAX", "0.5"));
    sc.settings.surface.deleteEscapedCells = std::stof(env("PLS_DEL", "-1")) >= 0 ? std::stof(env("PLS_DEL", "-1")) : sc.settings.surface.deleteEscapedCells;
    sc.settings.volumeControlRate = std::stof(env("PLS_VC", "0"));  // 1/s
    if (std::getenv("PLS_DELA")) sc.settings.surface.deleteEscapedAirCells = std::stof(env("PLS_DELA", "0"));
    FluidState s;
    resetFluid(sc.config, sc.settings, sc.liquid, &s);
    const int frames = std::stoi(env("PLS_FRAMES", "600"));
    const int span = std::stoi(env("PLS_SPAN", "15"));
    const double v0 = s.surface.volume();
    for (int f = 0; f < frames; f += span) {
        const double k = 100 * s.surface.volume() / v0;  // the span's stages in % of v0
        const Drift d = run(sc.settings, span, &s, true);
        std::printf("t %5.2f s: volume %+7.2f%%; this span advect %+6.2f%% correct %+6.2f%% "
                    "redistance %+6.2f%% recorrect %+6.2f%% escapes %lld; corrections by side: "
                    "air %+6.2f%% liquid %+6.2f%%; sum f div dt: surface's velocity liquid "
                    "%+6.2f%% air %+6.2f%%, fluid's liquid %+6.2f%% air %+6.2f%% (layer 1 "
                    "%+6.2f%%)\n",
                    (f + span) * kDt, 100 * (s.surface.volume() / v0 - 1), k * d.advect,
                    k * d.correct, k * d.redistance, k * d.recorrect, (long long)d.escaped,
                    k * d.correctAir, k * d.correctLiquid, k * d.transportLiquid,
                    k * d.transportAir, k * d.fluidLiquid, k * d.fluidAir, k * d.fluidAirLayer1);
    }
}

}  // namespace
}  // namespace corrode

namespace corrode {
namespace {

// Diagnostics (run by name with --gtest_also_run_disabled_tests): the dam break of
// VolumeTimeSeries (PLS_MODE, PLS_AIR as there) drawn as text at z = 2 every PLS_EVERY frames
// up to PLS_FRAMES: '#' liquid (phi < 0), '+' air within h/2 of the surface, 'o' an air cell
// holding an escaped liquid particle, '*' a liquid cell holding an escaped air particle, '.' air;
// with PLS_X0=i the values instead, for the columns i.. at the far wall: phi / h and the
// cell-centred u dt / h of each cell, and v dt / h of the wall's cells. Session 20: the run-up on
// the far wall is a film one cell thick (phi about -h/2 at the wall cells' centres, 0.35 s) that
// the flow stretches and thins below a cell (0.45-0.55 s: phi at the centres > 0, its liquid
// particles escaped) and the grid then loses.
TEST(ParticleLevelSet, DISABLED_DamBreakPictures) {
    OneThread one;
    auto env = [](const char* k, const char* d) {
        const char* v = std::getenv(k);
        return std::string(v ? v : d);
    };
    const int r = std::stoi(env("PLS_RES", "1"));
    FluidScene sc = damBreakScene(Vec3i(24 * r, 24 * r, 4), 8 * r, 0.1f);
    applyMode(Mode(std::stoi(env("PLS_MODE", "3"))), &sc.settings);
    sc.settings.airDivergenceLayers = std::stoi(env("PLS_AIR", "3"));
    if (std::getenv("PLS_DELAIR")) sc.settings.surface.deleteEscapedAir = env("PLS_DELAIR", "1") != "0";
    FluidState s;
    resetFluid(sc.config, sc.settings, sc.liquid, &s);
    const int frames = std::stoi(env("PLS_FRAMES", "60"));
    const int every = std::stoi(env("PLS_EVERY", "6"));
    const double v0 = s.surface.volume();
    const Vec3i n = s.cells.size;
    const float h = s.cells.spacing;
    for (int f = 1; f <= frames; ++f) {
        stepFluid(sc.settings, kDt, &s);
        if (f % every) continue;
        const ScalarGrid& phi = s.surface.phi();
        std::vector<char> pic(size_t(n.x) * n.y, '.');
        for (int j = 0; j < n.y; ++j)
            for (int i = 0; i < n.x; ++i) {
                const float p = phi.at(i, j, 2);
                pic[size_t(j * n.x + i)] = p < 0.0f ? '#' : (p < 0.5f * h ? '+' : '.');
            }
        const LiquidParticles& lp = s.surface.particles();
        int64_t escL = 0, escA = 0;
        for (size_t q = 0; q < lp.size(); ++q) {
            if (lp.sign[q] == 0) continue;
            const Vec3 g = (lp.position[q] - s.cells.origin) / h - 0.5f;
            const float ph = phi.sample(lp.position[q]);
            if (float(lp.sign[q]) * ph >= -lp.radius[q]) continue;
            (lp.sign[q] < 0 ? escL : escA)++;
            const int i = std::clamp(int(std::floor(g.x + 0.5f)), 0, n.x - 1);
            const int j = std::clamp(int(std::floor(g.y + 0.5f)), 0, n.y - 1);
            const int k = int(std::floor(g.z + 0.5f));
            if (k != 2) continue;
            pic[size_t(j * n.x + i)] = lp.sign[q] < 0 ? 'o' : '*';
        }
        std::printf("frame %d (t %.2f s): volume %+.2f%%, escaped liquid %lld air %lld\n", f,
                    f * kDt, 100 * (s.surface.volume() / v0 - 1), (long long)escL,
                    (long long)escA);
        const int x0 = std::stoi(env("PLS_X0", "-1"));
        if (x0 < 0) {
            for (int j = n.y - 1; j >= 0; --j)
                std::printf("  %.*s\n", n.x, &pic[size_t(j * n.x)]);
        } else {
            for (int j = n.y - 1; j >= 0; --j) {
                std::printf("  %2d", j);
                for (int i = x0; i < n.x; ++i)
                    std::printf(" %+5.2f/%+5.2f", phi.at(i, j, 2) / h,
                                s.mac.cellVelocity(i, j, 2).x * kDt / h);
                std::printf("  v %+5.2f\n", s.mac.cellVelocity(n.x - 1, j, 2).y * kDt / h);
            }
        }
    }
}

}  // namespace
}  // namespace corrode
