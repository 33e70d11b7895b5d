// Bubbles (fluid/bubbles.h): the drag law's limits, a single bubble in still liquid rising at its
// terminal velocity, and bubbles popping at the free surface with their gas counted.
#include <gtest/gtest.h>

#include <cmath>
#include <cstdio>

#include "core/parallel.h"
#include "fluid/bubbles.h"
#include "model/sdf.h"

namespace corrode {
namespace {

constexpr float kG = 9.81f;

// A still tank: 16 x 40 x 16 cells of 1 cm, liquid up to y = `level` (m).
void stillTank(float level, const FluidSettings& settings, FluidState* state) {
    FluidConfig c;
    c.resolution = Vec3i(16, 40, 16);
    c.spacing = 0.01f;
    std::vector<std::function<float(const Vec3&)>> liquid = {[level](const Vec3& p) { return p.y - level; }};
    resetFluid(c, settings, liquid, state);
    // One short step gives the hydrostatic pressure (the bubbles' radius reads it).
    stepFluid(settings, 1e-4f, state);
    for (ScalarGrid* g : {&state->mac.u, &state->mac.v, &state->mac.w}) g->fill(0.0f);
}

TEST(Bubbles, TerminalSpeedIsStokesInAViscousLiquidAndAboutTwentyCentimetresASecondInWater) {
    // Glycerol-like: mu = 1 Pa s, r = 1 mm: Re ~ 0.004, Stokes' law to 0.4 % (Schiller-Naumann).
    const float r = 1e-3f;
    const double stokes = 2.0 / 9.0 * (1000.0 - 0.09) * kG * r * r / 1.0;
    const float w = terminalRiseSpeed(r, 1000.0f, 1.0f, kG, 0.072f, 0.09f);
    std::printf("viscous: w %.6g m/s, Stokes %.6g m/s (%.3f %%)\n", w, stokes, 100.0 * (w / stokes - 1.0));
    EXPECT_NEAR(w, stokes, 0.01 * stokes);
    // Water, r = 1 mm: contaminated bubbles rise at about 0.2 m/s (Clift, Grace, Weber 1978, fig 7.3);
    // the balance solved here satisfies the drag law to 1e-6.
    const float ww = terminalRiseSpeed(r, 1000.0f, 1e-3f, kG, 0.072f, 0.0f);
    const double re = 2.0 * r * ww * 1000.0 / 1e-3, eo = 1000.0 * kG * 4.0 * r * r / 0.072;
    const double cd = bubbleDragCoefficient(float(re), float(eo));
    const double balance = 0.5 * 1000.0 * cd * ww * ww / ((4.0 / 3.0) * r * 1000.0 * kG);
    std::printf("water r = 1 mm: w %.4g m/s, Re %.4g, Cd %.4g, drag / buoyancy %.7f\n", ww, re, cd, balance);
    EXPECT_GT(ww, 0.15f);
    EXPECT_LT(ww, 0.26f);
    EXPECT_NEAR(balance, 1.0, 1e-5);
    // Large, deformed: the spherical-cap limit w = (2/3) sqrt(g r) / ... ~ 0.3 m/s at r = 1 cm.
    const float wl = terminalRiseSpeed(0.01f, 1000.0f, 1e-3f, kG, 0.072f, 0.0f);
    std::printf("water r = 1 cm: w %.4g m/s (Davies-Taylor cap 0.711 sqrt(g d) = %.4g)\n", wl,
                0.711 * std::sqrt(kG * 0.02));
    EXPECT_NEAR(wl, 0.711 * std::sqrt(kG * 0.02), 0.1 * 0.711 * std::sqrt(kG * 0.02));
    // The table agrees with the direct solve.
    RiseTable t;
    t.build(1000.0f, 1e-3f, kG, 0.072f, 0.09f);
    double worst = 0.0;
    for (float rr = 2e-6f; rr < 0.09f; rr *= 1.37f) {
        const float direct = terminalRiseSpeed(rr, 1000.0f, 1e-3f, kG, 0.072f, 0.09f);
        worst = std::max(worst, std::abs(double(t.lookup(rr)) / direct - 1.0));
    }
    std::printf("table vs direct: worst relative error %.3g\n", worst);
    EXPECT_LT(worst, 1e-3);
}

// One bubble released at rest in still liquid accelerates within milliseconds to its terminal
// velocity for its radius (which grows a little as it rises) and keeps it.
void riseTest(float viscosity, double moles, float dt) {
    FluidSettings fs;
    fs.viscosity = viscosity;
    FluidState state;
    stillTank(0.35f, fs, &state);
    BubbleSettings bs;
    BubbleSystem b;
    ASSERT_TRUE(b.spawn(bs, fs, state, Vec3(0.08f, 0.05f, 0.08f), float(moles), 293.15f));
    const float mu = std::max(viscosity, bs.minViscosity);
    double worst = 0.0;
    int checked = 0;
    float y0 = 0.0f;
    const int steps = int(std::lround(1.0 / dt));
    for (int s = 0; s < steps && b.size() == 1; ++s) {
        const float before = b.position[0].y;
        b.step(bs, fs, state, dt);
        ASSERT_EQ(b.size(), 1u) << "popped below the surface at step " << s;
        if (s == 0) y0 = b.position[0].y;
        if (float(s) * dt < 0.1f) continue;  // relaxed by then (tau = w / 2g: 0.1 ms in the viscous
                                             // liquid, 11 ms in water)
        // The expected speed for the radius at its depth (ideal gas at rho g d + p_atm).
        const double depth = 0.35 - 0.5 * (before + b.position[0].y);
        const double p = bs.atmosphericPressure + 1000.0 * kG * depth;
        const float r = bubbleRadius(moles, 293.15, p);
        const double expected = terminalRiseSpeed(r, 1000.0f, mu, kG, bs.surfaceTension, bs.gasDensity);
        const double measured = (b.position[0].y - before) / dt;
        worst = std::max(worst, std::abs(measured / expected - 1.0));
        ++checked;
        if (s == steps / 2)
            std::printf("mu %.3g: r %.4g mm, measured %.5g m/s, expected %.5g m/s, x drift %.2g m\n", viscosity,
                        1e3 * r, measured, expected, double(b.position[0].x - 0.08f));
    }
    std::printf("mu %.3g: worst relative deviation from the terminal speed over %d steps: %.3g (rose %.3g m)\n",
                viscosity, checked, worst, double(b.position[0].y - y0));
    EXPECT_GT(checked, 10);
    EXPECT_LT(worst, 0.02) << "within 2 % of the terminal speed for its radius";
    EXPECT_EQ(b.position[0].x, 0.08f) << "no sideways motion in still liquid";
}

TEST(Bubbles, ASingleBubbleInStillLiquidRisesAtItsTerminalVelocity) {
    riseTest(1.0f, 2e-7, 1.0f / 60.0f);   // Stokes regime (Re ~ 0.004)
    riseTest(1e-3f, 2e-7, 1.0f / 120.0f);  // water: about 0.2 m/s (rises 0.2 m of the 0.3 m in 1 s)
}

TEST(Bubbles, BubblesPopAtTheSurfaceAndTheirGasIsCounted) {
    FluidSettings fs;
    FluidState state;
    stillTank(0.2f, fs, &state);
    BubbleSettings bs;
    BubbleSystem b;
    double gas = 0.0;
    for (int i = 0; i < 500; ++i) {
        const float m = float(1e-7 * (1 + i % 7));
        ASSERT_TRUE(b.spawn(bs, fs, state, Vec3(0.02f + 0.00024f * float(i), 0.02f + 0.0003f * float(i), 0.08f), m,
                            293.15f));
        gas += double(m);
    }
    double popped = 0.0;
    int64_t count = 0;
    float highest = 0.0f;
    for (int s = 0; s < 120 && b.size() > 0; ++s) {
        const BubbleStats st = b.step(bs, fs, state, 1.0f / 60.0f);
        popped += st.gasPopped;
        count += st.popped;
        for (const Vec3& p : b.position) highest = std::max(highest, p.y);
    }
    std::printf("popped %lld of 500 bubbles, gas %.9g of %.9g mol; highest alive %.4g m (surface 0.2)\n",
                (long long)count, popped, gas, double(highest));
    EXPECT_EQ(b.size(), 0u) << "all reach the surface within 2 s";
    EXPECT_EQ(count, 500);
    EXPECT_NEAR(popped, gas, 1e-12);
    EXPECT_LT(highest, 0.2f + 1e-6f) << "no bubble lives above the free surface";
}

TEST(Bubbles, OneAndTwoThreadsMoveBubblesIdentically) {
    FluidSettings fs;
    FluidState state;
    stillTank(0.3f, fs, &state);
    // A swirl, so the flow carries them.
    for (int64_t c = 0; c < state.mac.u.cellCount(); ++c) state.mac.u[c] = 0.05f * std::sin(float(c) * 0.01f);
    for (int64_t c = 0; c < state.mac.w.cellCount(); ++c) state.mac.w[c] = 0.05f * std::cos(float(c) * 0.013f);
    const int saved = threadCount();
    std::vector<Vec3> pos[2];
    for (int n = 1; n <= 2; ++n) {
        setThreadCount(n);
        BubbleSettings bs;
        BubbleSystem b;
        for (int i = 0; i < 5000; ++i)
            b.spawn(bs, fs, state, Vec3(0.01f + 0.14f * float(i % 97) / 97.0f, 0.01f + 0.2f * float(i) / 5000.0f,
                                        0.01f + 0.14f * float(i % 89) / 89.0f),
                    2e-7f, 293.15f);
        for (int s = 0; s < 20; ++s) b.step(bs, fs, state, 1.0f / 60.0f);
        pos[n - 1] = b.position;
    }
    setThreadCount(saved);
    EXPECT_GT(pos[0].size(), 100u);
    EXPECT_TRUE(pos[0] == pos[1]) << "1 and 2 threads differ";
}

TEST(Bubbles, CheckpointBytesRoundTrip) {
    FluidSettings fs;
    FluidState state;
    stillTank(0.3f, fs, &state);
    BubbleSettings bs;
    BubbleSystem a;
    for (int i = 0; i < 10; ++i) a.spawn(bs, fs, state, Vec3(0.05f, 0.01f * float(i + 1), 0.05f), 2e-7f, 300.0f);
    a.step(bs, fs, state, 0.01f);
    std::vector<uint8_t> bytes;
    saveBubbles(a, &bytes);
    BubbleSystem b;
    ASSERT_EQ(loadBubbles(bytes, &b), "");
    EXPECT_TRUE(a.position == b.position && a.velocity == b.velocity && a.moles == b.moles && a.radius == b.radius);
    bytes.pop_back();
    EXPECT_NE(loadBubbles(bytes, &b), "") << "a truncated section is refused";
}

}  // namespace
}  // namespace corrode
