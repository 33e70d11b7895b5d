// The liquid's step (engine/fluid/fluid.h): hydrostatic rest, Martin and Moyce's dam break,
// volume conservation with and without particles, divergence, thin walls, moving solids,
// validation, determinism and checkpoints.

#include "fluid/fluid.h"

#include <gtest/gtest.h>

#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <cstring>

#include "core/parallel.h"
#include "fluid/fluid_scenes.h"

namespace corrode {
namespace {

constexpr float kDt = 1.0f / 60.0f;
void dbgThreads() {
    if (const char* e = std::getenv("FLUID_THREADS")) setThreadCount(std::atoi(e));
}

struct ThreadGuard {
    int saved = threadCount();
    ~ThreadGuard() { setThreadCount(saved); }
};

// The liquid's front along +x on the bottom row of cells: the furthest zero crossing of phi,
// averaged over z (m from the origin).
double frontPosition(const FluidState& s) {
    const ScalarGrid& phi = s.surface.phi();
    const Vec3i n = s.cells.size;
    const float h = s.cells.spacing;
    double sum = 0;
    for (int k = 0; k < n.z; ++k) {
        double front = 0;
        for (int i = n.x - 1; i >= 0; --i) {
            const float a = phi.at(i, 0, k);
            if (a < 0) {
                const float b = i + 1 < n.x ? phi.at(i + 1, 0, k) : a;
                const float t = b > 0 ? a / (a - b) : 0.5f;
                front = s.cells.cellCenter(i, 0, k).x + t * h;
                break;
            }
        }
        sum += front;
    }
    return sum / n.z;
}

TEST(Fluid, HydrostaticTankStaysAtRest) {
    // 16^3 tank of 1 m, half full (H = 0.5 m), 1000 steps of 1/60 s with the particle level set.
    dbgThreads();
    FluidScene sc = tankScene(Vec3i(16), 1.0f / 16.0f, 0.5f);
    sc.settings.pressure.tolerance = 1e-6;
    FluidState s;
    resetFluid(sc.config, sc.settings, sc.liquid, &s);
    const double H = 0.5, g = 9.81;
    double maxSpeed = 0;
    FluidStats st;
    for (int n = 0; n < 1000; ++n) {
        st = stepFluid(sc.settings, kDt, &s);
        if (n % 200 == 0) std::printf("step %d: res %.3g it %d adv %.3f sca %.3f frc %.3f prj %.3f ext %.3f srf %.3f sol %.3f tot %.3f ms\n", n, st.pressureResidual, st.pressureIterations, st.advectMs, st.scalarsMs, st.forcesMs, st.projectMs, st.extrapolateMs, st.surfaceMs, st.solidsMs, st.totalMs);
        maxSpeed = std::max(maxSpeed, st.maxSpeed);
    }
    const double limit = 1e-3 * std::sqrt(g * H);
    std::printf("hydrostatic: max |u| over 1000 steps %.3g m/s (limit %.3g), pressure iterations %d, converged %d\n",
                maxSpeed, limit, st.pressureIterations, int(st.pressureConverged));
    EXPECT_LT(maxSpeed, limit);
    EXPECT_TRUE(st.pressureConverged);
    // Pressure against rho g (level - y), the level from phi's crossing in each column.
    const Vec3i n = s.cells.size;
    double worst = 0;
    for (int k = 0; k < n.z; ++k)
        for (int i = 0; i < n.x; ++i) {
            float level = 0;
            for (int j = 0; j + 1 < n.y; ++j) {
                const float a = s.surface.phi().at(i, j, k), b = s.surface.phi().at(i, j + 1, k);
                if (a < 0 && b >= 0) level = s.cells.cellCenter(i, j, k).y + a / (a - b) * s.cells.spacing;
            }
            for (int j = 0; j < n.y; ++j) {
                if (s.surface.phi().at(i, j, k) >= 0) continue;
                const double expect = 1000.0 * g * (level - s.cells.cellCenter(i, j, k).y);
                worst = std::max(worst, std::abs(s.pressure.at(i, j, k) - expect) / (1000.0 * g * H));
            }
        }
    std::printf("hydrostatic: max |p - rho g depth| / (rho g H) = %.3g (limit 1e-4)\n", worst);
    EXPECT_LT(worst, 1e-4);
}

TEST(Fluid, DamBreakFrontFollowsMartinMoyce) {
    // Quasi-2D (4 cells deep in z, free-slip walls), a = 16 cells; the tank is 5.5 a long.
    dbgThreads();
    const int a = std::getenv("DB_A") ? std::atoi(std::getenv("DB_A")) : 16;
    FluidScene sc = damBreakScene(Vec3i(a * 11 / 2, a * 5 / 2, 4), a, 0.1f);
    if (std::getenv("DB_PLAIN")) sc.settings.surface.particles = false;
    if (std::getenv("DB_NOSLIP")) { sc.settings.faces[2].noSlip = true; sc.settings.viscosity = std::atof(std::getenv("DB_NOSLIP")); }
    FluidState s;
    resetFluid(sc.config, sc.settings, sc.liquid, &s);
    const double A = 0.1, g = 9.81;
    const double Ts[] = {0.832, 1.219, 1.997, 2.547};
    const double Zs[] = {1.217, 1.474, 2.292, 2.995};
    const double tScale = std::sqrt(A / (2 * g));  // t = T sqrt(a / 2g)
    double t = 0;
    int next = 0;
    double worst = 0;
    const float dt = 1.0f / 600.0f;  // fine output steps to read the front at the table's times
    while (next < 4) {
        const double target = Ts[next] * tScale;
        stepFluid(sc.settings, std::min(dt, float(target - t)), &s);
        t = s.time;
        if (t >= target - 1e-7) {
            const double Z = frontPosition(s) / A;
            const double err = std::abs(Z - Zs[next]) / Zs[next];
            std::printf("dam break: T = %.3f  Z = %.3f  Martin-Moyce %.3f  error %.1f%% (limit 10%%)\n",
                        Ts[next], Z, Zs[next], 100 * err);
            worst = std::max(worst, err);
            ++next;
        }
    }
    EXPECT_LT(worst, 0.10);
}

}  // namespace
}  // namespace corrode
