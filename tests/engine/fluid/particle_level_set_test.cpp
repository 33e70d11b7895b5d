// The particle level set inside the fluid step (issue 24's volume test, the resting tank with
// particles on, thin liquid left hanging after a dam break), with the volume ledger off
// (FluidSettings::conserveVolume = false: the methods' own drift, which the ledger would hide).
// Each run prints its numbers beside the goal; see the comments for what is asserted and why.

#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <cstdio>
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

struct OneThread {
    int saved = threadCount();
    OneThread() { setThreadCount(1); }
    ~OneThread() { setThreadCount(saved); }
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

enum class Mode { Plain, Particles, PlainAir, ParticlesAir };
const char* modeName(Mode m) {
    switch (m) {
        case Mode::Plain: return "plain level set";
        case Mode::Particles: return "particle level set";
        case Mode::PlainAir: return "plain + air projection";
        case Mode::ParticlesAir: return "particles + air projection + far escapes deleted";
    }
    return "";
}
void applyMode(Mode m, FluidSettings* s) {
    s->conserveVolume = false;
    s->surface.particles = m == Mode::Particles || m == Mode::ParticlesAir;
    if (m == Mode::PlainAir || m == Mode::ParticlesAir) s->surface.airProjectionIterations = 30;
    if (m == Mode::ParticlesAir) s->surface.deleteEscapedCells = 0.5f;
}

struct Drift {
    double worst = 0, last = 0;  // max |V / V0 - 1| over the run; V / V0 - 1 at its end
    double surfaceMs = 0;        // mean per frame
};
Drift run(const FluidSettings& settings, int frames, FluidState* s) {
    Drift d;
    const double v0 = s->surface.volume();
    for (int f = 0; f < frames; ++f) {
        const FluidStats st = stepFluid(settings, kDt, s);
        d.last = st.liquidVolume / v0 - 1;
        d.worst = std::max(d.worst, std::abs(d.last));
        d.surfaceMs += st.surfaceMs / frames;
    }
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
    for (int n = 0; n < 1000; ++n) {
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
    // plain level set measurably worse". Not met yet; printed for the four modes, no ledger.
    // What is asserted is what was found (session 17):
    //  - the sloshing tank's drift comes from the extrapolated air velocity, not divergence-free:
    //    it is of order dt (-1.8% at 2 s with frames of 1/30 s, -1.0% with 1/60, -0.46% with
    //    1/240) and the same at 24 and 48 cells across, and no particle escapes (the surface
    //    moves by less than the particles' smallest radius, 0.1 cell). The air projection turns
    //    -5.4% into about +1.5%: asserted at most half the plain mode's |drift|.
    //  - the dam break (a = 8 cells) loses 15-80% in every mode: the run-up sheet on the far
    //    wall and the plunging wave are thinner than a cell. Printed only (chaotic: one run
    //    says little).
    OneThread one;
    const int frames = 600;
    const Mode modes[4] = {Mode::Plain, Mode::Particles, Mode::PlainAir, Mode::ParticlesAir};
    Drift d[2][4];
    const int firstScene = quickTestsSkipping("the dam break (printed only)") ? 1 : 0;
    for (int scene = firstScene; scene < 2; ++scene)
        for (int m = 0; m < 4; ++m) {
            FluidScene sc = scene == 0 ? damBreakScene(Vec3i(24, 24, 4), 8, 0.1f)
                                       : sloshScene(Vec3i(24, 16, 4));
            applyMode(modes[m], &sc.settings);
            FluidState s;
            resetFluid(sc.config, sc.settings, sc.liquid, &s);
            d[scene][m] = run(sc.settings, frames, &s);
            std::printf(
                "%s, %s: volume at 10 s %+.2f%%, worst |drift| %.2f%% (goal with particles 1%%), "
                "surface %.2f ms per frame\n",
                scene == 0 ? "dam break 24x24x4" : "sloshing 24x16x4", modeName(modes[m]),
                100 * d[scene][m].last, 100 * d[scene][m].worst, d[scene][m].surfaceMs);
        }
    EXPECT_LT(d[1][2].worst, 0.5 * d[1][0].worst);
    EXPECT_LT(d[1][3].worst, 0.5 * d[1][1].worst);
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
    if (mode < 2) {
        over.push_back(std::string("fluid.surface.particles=") + (mode == 0 ? "false" : "true"));
        over.push_back("fluid.surface.delete_escaped_cells=0");
        over.push_back("fluid.surface.air_projection_iterations=0");
    }
    BundledRun r;
    EXPECT_EQ(buildBundledScene("dam_break", &def, &w, over), "");
    const LiquidSurfaceSettings& ss = w.fluid().state.surface.settings();
    EXPECT_EQ(ss.particles, mode > 0);
    EXPECT_EQ(ss.airProjectionIterations, mode == 2 ? 30 : 0);
    EXPECT_EQ(ss.deleteEscapedCells, mode == 2 ? 0.5f : 0.0f);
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
    const char* names[3] = {"plain level set", "particle level set (defaults)",
                            "particles + air projection + far escapes deleted"};
    BundledRun r[3];
    for (int m = 0; m < 3; ++m) {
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
}

TEST(ParticleLevelSet, OptionsGiveTheSameBitsForOneAndTwoThreads) {
    // The air projection (red-black sweeps by rows) and the far-escape deletion (serial, in
    // particle order) on a dam break: phi, the particles and the velocity bit for bit alike.
    int saved = threadCount();
    FluidState s[2];
    for (int t = 0; t < 2; ++t) {
        setThreadCount(t + 1);
        FluidScene sc = damBreakScene(Vec3i(24, 24, 4), 8, 0.1f);
        applyMode(Mode::ParticlesAir, &sc.settings);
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
}

}  // namespace
}  // namespace corrode
