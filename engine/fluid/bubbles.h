#pragma once
// Bubbles (paper figure 1 and section 7, after Greenwood and House 2004, "Better with bubbles"):
// passive gas particles in the liquid, spawned where the reaction makes gas under the liquid
// surface, their number proportional to the gas (BubbleSettings::molesPerBubble each), rising by
// buoyancy against drag relative to the liquid, carried by its flow, and popping at the free
// surface (liquid phi >= 0), where their gas is released.
//
// One bubble holds n mol of gas at the liquid's temperature T (taken where it was made) and the
// liquid's pressure where it is (FluidState::pressure, the projection's: rho |g| depth at rest,
// 0 at the free surface; clamped at >= 0) over the atmosphere's:
//     p = p_atm + p_liquid,   V = n R T / p   (ideal gas),   r = (3 V / (4 pi))^(1/3),
// so a bubble grows as it rises. Its velocity relaxes towards the liquid's plus its terminal rise
// speed w(r) along -g:
//     v(t + dt) = v_T + (v(t) - v_T) exp(-dt / tau),   v_T = u(x) + w(r) (-g / |g|),
//     tau = w(r) / (2 |g|)
// (a bubble's inertia is the added mass of the liquid it displaces, rho V / 2, so from rest it
// starts at 2 |g|; tau makes that the initial slope), and its position moves by the exact integral
// of that exponential over dt. w(r) balances buoyancy against drag,
//     (4/3) pi r^3 (rho - rho_gas) |g| = (1/2) rho C_d pi r^2 w^2,
// with the drag coefficient of a bubble in contaminated (tap) water, Tomiyama, Kataoka, Zun and
// Sakaguchi 1998:
//     C_d = max(24 / Re (1 + 0.15 Re^0.687), (8/3) Eo / (Eo + 4)),
//     Re = 2 r w rho / mu,   Eo = (rho - rho_gas) |g| (2 r)^2 / sigma,
// which is Stokes' law w = (2/9) (rho - rho_gas) |g| r^2 / mu at small Re (Schiller-Naumann above)
// and the spherical-cap limit w ~ sqrt(|g| r) for large, deformed bubbles (about 0.2 m/s at
// r = 1 mm, 0.33 m/s at r = 1 cm in water). w(r) comes from a table in log r (RiseTable) solved
// once per liquid; terminalRiseSpeed solves it directly.
//
// A bubble moving into a solid (the fluid's cell-centred solid level set < 0) loses the part of
// its motion that points into it: bubbles slide along a solid and gather under an overhang.
// A bubble leaving the fluid's box pops there.
//
// Positions and velocities are in the fluid frame (FluidConfig::pose maps them to the world).
// Storage is structure-of-arrays and reused (no allocation once grown). Threading: the update is
// a parallelFor over fixed chunks of bubbles, each bubble written by one chunk, and the removal
// of popped bubbles is serial in index order, so the result is bitwise the same for any thread
// count.

#include <algorithm>
#include <cmath>
#include <cstdint>
#include <string>
#include <vector>

#include "core/math.h"
#include "fluid/fluid.h"

namespace corrode {

constexpr double kGasConstant = 8.314462618;  // J/(mol K)

// Runtime values, read every step.
struct BubbleSettings {
    bool enabled = true;                 // with the fluid on, gas made under the liquid becomes
                                         // bubbles (else it all goes to the air, as fumes)
    double molesPerBubble = 2.0e-7;      // mol of gas per bubble, [1e-12, 1]: 2e-7 mol is a sphere
                                         // of 1.0 mm radius at 1 atm and 20 C
    int maxBubbles = 200000;             // [0, 1e7]; gas that finds the system full goes to the air
    float surfaceTension = 0.072f;       // N/m, (0, 1]: the Eotvos number of the drag law (water)
    float atmosphericPressure = 101325.0f;  // Pa, (0, 1e7]: at the free surface
    float minViscosity = 1.0e-4f;        // Pa s, (0, 1]: the drag's viscosity is at least this (an
                                         // inviscid fluid setting still gives bubbles a finite speed)
    float gasDensity = 0.09f;            // kg/m^3, [0, 100]: of the gas (H2 0.09, CO2 1.98)
};

// Empty string when usable; otherwise names the field and the expected range.
std::string validateBubbleSettings(const BubbleSettings& settings);

// The drag coefficient above, for Reynolds number re > 0 and Eotvos number eo >= 0.
float bubbleDragCoefficient(float re, float eo);
// The terminal rise speed (m/s) of a bubble of `radius` (m) in a liquid of `density` (kg/m^3)
// and `viscosity` (Pa s, > 0) under gravity `g` (m/s^2, > 0): the force balance above solved by
// bisection in double.
float terminalRiseSpeed(float radius, float density, float viscosity, float g, float surfaceTension,
                        float gasDensity = 0.0f);

// w(r) tabulated in log r over [kMinRadius, kMaxRadius] (linear in log r between entries, clamped
// outside), rebuilt when the liquid changes. Relative error of the table below 1e-4.
struct RiseTable {
    static constexpr float kMinRadius = 1e-6f, kMaxRadius = 0.1f;
    static constexpr int kEntries = 512;
    float density = 0, viscosity = 0, g = 0, surfaceTension = 0, gasDensity = 0;  // built for these
    float logMin = 0, invStep = 0;
    std::vector<float> speed;  // m/s
    bool matches(float density, float viscosity, float g, float surfaceTension, float gasDensity) const;
    void build(float density, float viscosity, float g, float surfaceTension, float gasDensity);
    float lookup(float radius) const;
    float lookupLog(float logRadius) const;  // the same at log(radius)
};

// What one BubbleSystem::step did.
struct BubbleStats {
    int64_t count = 0;        // bubbles alive after the step
    int64_t spawned = 0;      // made this step (World::stepBubbles)
    int64_t popped = 0;       // popped this step
    double gasPopped = 0.0;   // mol released by them
    double ms = 0.0;          // time of the step (spawning included, World)
};

// The bubbles, structure of arrays: index i of every array is one bubble.
struct BubbleSystem {
    std::vector<Vec3> position;     // m, fluid frame
    std::vector<Vec3> velocity;     // m/s, fluid frame
    std::vector<float> moles;       // mol of gas
    std::vector<float> temperature; // K, of its gas (the liquid's where it was made)
    std::vector<float> radius;      // m, at its last step's depth (derived; set on spawn and step)
    RiseTable table;                // derived from the liquid's settings (not saved)
    std::vector<uint8_t> popped;    // scratch: per bubble, popped this step

    size_t size() const { return position.size(); }
    void clear();
    // Adds a bubble at rest at fluidPos (fluid frame); false when maxBubbles are alive.
    bool spawn(const BubbleSettings& settings, const FluidSettings& fluid, const FluidState& state,
               const Vec3& fluidPos, float moles, float temperature);
    // Moves every bubble by dt (rise, flow, solids) and removes those at or above the free surface
    // or outside the box; their gas is in the returned stats.
    BubbleStats step(const BubbleSettings& settings, const FluidSettings& fluid, const FluidState& state,
                     float dt);
    // mol of gas in all bubbles, summed in index order in double.
    double gas() const;
};

// Trilinear samples of the fluid's cell-centred grids (liquid and solid phi, pressure) and of
// its MAC velocity at fluid-frame points, indices clamped at the border (Grid3::sample's
// convention), the clamps and weights done once per axis and shared by every grid sampled at
// the same point; the face grids are the cell grid with one more sample along their axis and
// their origin half a cell back. For the bubbles' hot loops (a few times Grid3::sample's speed).
class FluidCellSampler {
public:
    struct Axis {
        int i0, i1;
        float t;
    };
    struct Axes {
        Axis a[3];
    };
    explicit FluidCellSampler(const GridShape& cells)
        : mOrigin(cells.origin), mInvH(1.0f / cells.spacing), mN{cells.size.x, cells.size.y, cells.size.z},
          mSy(cells.size.x), mSz(int64_t(cells.size.x) * cells.size.y) {}
    Axes cell(const Vec3& p) const {
        const Vec3 g = (p - mOrigin) * mInvH - 0.5f;
        return {{axisAt(g.x, mN[0]), axisAt(g.y, mN[1]), axisAt(g.z, mN[2])}};
    }
    // data: a grid of the cells' shape (x fastest).
    float at(const float* data, const Axes& c) const { return trilinear(data, c.a[0], c.a[1], c.a[2], mSy, mSz); }
    float at(const float* data, const Vec3& p) const { return at(data, cell(p)); }
    // The MAC velocity at p, whose cell axes are c (= cell(p)).
    Vec3 velocity(const MacGrid& mac, const Vec3& p, const Axes& c) const {
        const Vec3 g = (p - mOrigin) * mInvH;  // the face grids' index along their own axis
        const Axis fx = axisAt(g.x, mN[0] + 1), fy = axisAt(g.y, mN[1] + 1), fz = axisAt(g.z, mN[2] + 1);
        const int64_t nx = mN[0], ny = mN[1];
        return Vec3(trilinear(mac.u.data().data(), fx, c.a[1], c.a[2], nx + 1, (nx + 1) * ny),
                    trilinear(mac.v.data().data(), c.a[0], fy, c.a[2], nx, nx * (ny + 1)),
                    trilinear(mac.w.data().data(), c.a[0], c.a[1], fz, nx, nx * ny));
    }

private:
    static Axis axisAt(float g, int n) {
        const float f = std::floor(g);
        const int c = int(f);
        return {std::clamp(c, 0, n - 1), std::clamp(c + 1, 0, n - 1), g - f};
    }
    static float trilinear(const float* d, const Axis& x, const Axis& y, const Axis& z, int64_t sy, int64_t sz) {
        const int64_t y0 = y.i0 * sy, y1 = y.i1 * sy, z0 = z.i0 * sz, z1 = z.i1 * sz;
        auto lx = [&](int64_t row) { return d[row + x.i0] + (d[row + x.i1] - d[row + x.i0]) * x.t; };
        const float c00 = lx(y0 + z0), c10 = lx(y1 + z0), c01 = lx(y0 + z1), c11 = lx(y1 + z1);
        const float c0 = c00 + (c10 - c00) * y.t, c1 = c01 + (c11 - c01) * y.t;
        return c0 + (c1 - c0) * z.t;
    }
    Vec3 mOrigin;
    float mInvH;
    int mN[3];
    int64_t mSy, mSz;
};

// The radius (m) of n mol at temperature t (K) and pressure p (Pa).
inline float bubbleRadius(double moles, double temperature, double pressure) {
    const double v = moles * kGasConstant * temperature / pressure;
    return float(std::cbrt(v * (3.0 / (4.0 * 3.14159265358979323846))));
}

// Checkpoints: positions, velocities, gas, temperature and radius of every bubble; load resumes
// bitwise (the rise table is rebuilt). loadBubbles returns "" or what is wrong.
void saveBubbles(const BubbleSystem& bubbles, std::vector<uint8_t>* out);
std::string loadBubbles(const std::vector<uint8_t>& in, BubbleSystem* bubbles);

}  // namespace corrode
