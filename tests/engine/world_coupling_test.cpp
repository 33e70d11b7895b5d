// Two-way rigid-fluid coupling (Carlson, Mucha, Turk 2004; fluid/rigid_coupling.h, issue 26):
// momentum is shared between the liquid and the bodies, a heavy sphere sinks at a terminal
// velocity near Stokes' in a viscous liquid, and coupled bodies resume bitwise from a checkpoint
// and give the same world on one and two threads. (Archimedes: world_erosion_test.cpp.)
#include <gtest/gtest.h>

#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <filesystem>
#include <string>
#include <utility>
#include <vector>

#include "bundled_scene.h"
#include "core/parallel.h"
#include "quick_tests.h"
#include "scene/checkpoint.h"
#include "scene/scene_json.h"
#include "scene/scene_load.h"
#include "scene/scene_registry.h"
#include "world.h"

namespace corrode {
namespace {

using ThreadGuard = ScopedThreadCount;  // restores the thread count on exit

// Linear momentum of the liquid (kg m/s, fluid frame): rho h^3 u over the faces of the MAC grid,
// each times its liquid fraction (the mean of its two cells' clamp(1/2 - phi / h, 0, 1)) and its
// open weight; a face whose centre is inside a body (the mean of its cells' solid level set < 0,
// or of the body's level set at its four nodes, as the coupling sees it) holds the body's rigid
// motion and is counted with the body.
// Whether face c of axis a is inside a body as the coupling sees it (rigid_coupling.cpp: the
// mean of the body's level set at the face's four nodes < 0).
bool insideBody(const FluidState& s, int a, const Vec3i& c) {
    const Vec3i eb(a == 2, a == 0, a == 1), ec(a == 1, a == 2, a == 0);
    for (const FluidSolidSamples& o : s.solidCache) {
        const Vec3i on = o.hi - o.lo;
        float mean = 0.0f;
        bool in = true;
        for (const Vec3i& q : {c, c + eb, c + eb + ec, c + ec}) {
            const Vec3i l = q - o.lo;
            if (glm::any(glm::lessThan(l, Vec3i(0))) || glm::any(glm::greaterThanEqual(l, on))) {
                in = false;
                break;
            }
            mean += 0.25f * o.phi[size_t(l.x) + size_t(on.x) * (size_t(l.y) + size_t(on.y) * size_t(l.z))];
        }
        if (in && mean < 0.0f) return true;
    }
    return false;
}

// Calls f(face centre, the face's liquid momentum along its axis a as a vector) for every face
// the liquid owns: not inside a solid or a body (a face whose centre is inside a body is the
// body's: its rigid motion), weighted by its liquid fraction and open area.
template <class F>
void forLiquidFaces(const FluidState& s, float density, F&& f) {
    const Vec3i n = s.cells.size;
    const float h = s.cells.spacing;
    const ScalarGrid& phi = s.surface.phi();
    const double cell = double(density) * h * h * h;
    auto frac = [&](int i, int j, int k) { return std::clamp(0.5f - phi.at(i, j, k) / h, 0.0f, 1.0f); };
    for (int a = 0; a < 3; ++a) {
        const ScalarGrid& u = s.mac.component(a);
        const Vec3i e(a == 0, a == 1, a == 2);
        for (int k = 0; k < n.z; ++k)
            for (int j = 0; j < n.y; ++j)
                for (int i = 0; i < n.x; ++i) {
                    const Vec3i c(i, j, k), b = c - e;
                    if (b[a] < 0) continue;
                    if (s.solidPhi.at(c.x, c.y, c.z) + s.solidPhi.at(b.x, b.y, b.z) < 0.0f) continue;
                    if (insideBody(s, a, c)) continue;
                    const float liquid = 0.5f * (frac(c.x, c.y, c.z) + frac(b.x, b.y, b.z)) * s.faceWeight[a].at(i, j, k);
                    Vec3d p(0.0);
                    p[a] = cell * liquid * u.at(i, j, k);
                    f(u.shape().cellCenter(i, j, k), p);
                }
    }
}

Vec3d liquidMomentum(const FluidState& s, float density) {
    Vec3d p(0.0);
    forLiquidFaces(s, density, [&](const Vec3&, const Vec3d& face) { p += face; });
    return p;
}
Vec3d liquidMomentum(const FluidPart& f) {
    return liquidMomentum(f.state, f.settings.density);
}
// Angular momentum of the liquid about `about` (kg m^2/s, fluid frame), over the faces that
// liquidMomentum counts: each face's momentum at its centre.
Vec3d liquidAngularMomentum(const FluidState& s, float density, const Vec3& about) {
    Vec3d L(0.0);
    forLiquidFaces(s, density, [&](const Vec3& at, const Vec3d& face) { L += glm::cross(Vec3d(at - about), face); });
    return L;
}

// The momentum ledger of the closed box (MOM_LEDGER=1): the change of liquid + body momentum (x)
// booked to each stage of stepFluid (FluidState::stageProbe) and to the world's step between two
// stepFluid calls (the body's move and the rigid solver), summed over the run.
struct MomentumLedger {
    std::vector<std::pair<std::string, double>> stages;
    double last = 0.0;
    bool started = false;
    void book(const char* stage, double total) {
        if (started) {
            auto it = std::find_if(stages.begin(), stages.end(), [&](const auto& x) { return x.first == stage; });
            if (it == stages.end()) stages.emplace_back(stage, 0.0), it = stages.end() - 1;
            it->second += total - last;
        }
        last = total;
        started = true;
    }
};

// A ball of light wood (500 kg/m^3) thrown at 0.5 m/s through a ball of still water floating in a
// closed box without gravity (32 cells): nothing outside acts on liquid + body, so their momentum
// stays what the throw gave, while the body hands part of it to the water (it slows, the water
// moves). conserve: the coupling's momentum regions on (RigidCouplingState::conserveMomentum).
struct Throw {
    double first = 0.0, worst = 0.0;  // |error| of the total over its start: after the first step, worst
    double worst18 = 0.0;             // worst over the first 18 steps (0.3 s)
    std::vector<float> speed;         // the body's x velocity after each step, m/s
    Vec3 spin{0.0f};
    double corrected = 0.0;  // kg m/s: the regions' |defect| over the run
    float largest = 0.0f;    // m/s: the largest velocity change a region took
    double transport = 0.0;  // kg m/s: the whole grid's transport residual |R| over the run
    float largestTransport = 0.0f;  // m/s: its largest velocity change
    double start = 0.0;      // kg m/s
    double angular = 0.0;    // the largest |L - L0| of liquid + body about the liquid ball's
                             // centre over |p0| times the ball's radius (L0 = 0 by symmetry)
    double angularStart = 0.0;  // |L0| in the same unit
};
// The throw's world (below): the ball at 0.5 m/s, the liquid ball at rest, no gravity.
void buildThrow(bool conserve, World* w) {
    w->gravity = Vec3(0.0f);
    w->settings.rigid.ground = false;
    w->settings.rigid.allowSleep = false;
    BodyDef ball;
    ball.name = "ball";
    ball.shape = sphere(0.04f);
    // MOM_OFFSET: the ball's path that far (m) above the liquid ball's centre (angular momentum).
    ball.pose.translation = Vec3(0.17f, 0.2f + (std::getenv("MOM_OFFSET") ? float(std::atof(std::getenv("MOM_OFFSET"))) : 0.0f), 0.2f);
    ball.resolution = 24;
    ball.density.base = 500.0f;
    ball.material.arrheniusA = 0.0f;
    ball.dynamic = true;
    ball.velocity = Vec3(0.5f, 0.0f, 0.0f);
    EXPECT_EQ(w->addBody(ball), "");
    FluidConfig c;
    c.resolution = Vec3i(32, 32, 32);
    c.spacing = 0.4f / 32.0f;
    FluidSettings s;  // closed walls on every side
    s.surface.particles = false;
    s.gravity = Vec3(0.0f);
    if (const char* p = std::getenv("COUPLING_PASSES")) s.couplingPasses = std::atoi(p);
    if (const char* p = std::getenv("MOM_CFL")) s.cfl = float(std::atof(p));
    std::vector<Sdf> water{translate(sphere(0.15f), Vec3(0.2f, 0.2f, 0.2f))};
    EXPECT_EQ(w->configureFluid(c, s, water, true), "");
    w->fluid().state.coupling.conserveMomentum = conserve;
    // MOM_NO_TRANSPORT=1: the regions without the whole grid's transport ledger (session 20's).
    w->fluid().state.coupling.conserveTransport = std::getenv("MOM_NO_TRANSPORT") == nullptr;
}
Throw throwBall(bool conserve, int steps, bool print) {
    World w;
    buildThrow(conserve, &w);
    const Body& b = w.bodies()[0];
    const double mass = b.rigid.mass();
    const Vec3d p0 = mass * Vec3d(b.rigid.linearVelocity) + liquidMomentum(w.fluid());
    MomentumLedger ledger;
    const bool booking = print && std::getenv("MOM_LEDGER") != nullptr;
    if (booking) {
        ledger.book("start", p0.x);
        const float density = w.fluid().settings.density;
        w.fluid().state.stageProbe = [&ledger, mass, density](const char* stage, const FluidState& fs) {
            const double pb = fs.coupling.bodies.empty() ? 0.0 : mass * fs.coupling.bodies[0].velocity.x;
            // The first stage of a step also holds the world's part (the move, the rigid step).
            ledger.book(stage, pb + liquidMomentum(fs, density).x);
        };
    }
    Throw out;
    out.start = p0.x;
    const Vec3 centre(0.2f);
    auto angularMomentum = [&]() {
        const RigidBody& rb = w.bodies()[0].rigid;
        return liquidAngularMomentum(w.fluid().state, w.fluid().settings.density, centre) + Vec3d(rb.angularMomentum()) +
               glm::cross(Vec3d(rb.worldCom() - centre), mass * Vec3d(rb.linearVelocity));
    };
    const Vec3d L0 = angularMomentum();
    const float dt = 1.0f / 60.0f;
    for (int i = 0; i < steps; ++i) {
        w.step(dt);
        const Vec3d pb = mass * Vec3d(w.bodies()[0].rigid.linearVelocity);
        const Vec3d pl = liquidMomentum(w.fluid());
        const double err = glm::length(pb + pl - p0) / glm::length(p0);
        out.worst = std::max(out.worst, err);
        if (i < 18) out.worst18 = out.worst;
        if (i == 0) out.first = err;
        out.speed.push_back(w.bodies()[0].rigid.linearVelocity.x);
        out.angular = std::max(out.angular, glm::length(angularMomentum() - L0) / (glm::length(p0) * 0.15));
        out.angularStart = glm::length(L0) / (glm::length(p0) * 0.15);
        if (print && (i % 3 == 2 || i == 0))
            std::printf("t %.3f s: body %.5f, liquid %.5f, total %.5f kg m/s (start %.5f), error %.3f%%\n", (i + 1) * dt,
                        pb.x, pl.x, pb.x + pl.x, p0.x, 100.0 * err);
    }
    if (booking) {
        const Vec3d end = mass * Vec3d(w.bodies()[0].rigid.linearVelocity) + liquidMomentum(w.fluid());
        ledger.book("world", end.x);
        for (const auto& x : ledger.stages)
            std::printf("ledger %-12s %+.3f%% of the start\n", x.first.c_str(), 100.0 * x.second / p0.x);
    }
    out.spin = w.bodies()[0].rigid.angularVelocity;
    out.corrected = w.fluid().state.coupling.correctedMomentum;
    out.largest = w.fluid().state.coupling.largestCorrection;
    out.transport = w.fluid().state.coupling.transportCorrected;
    out.largestTransport = w.fluid().state.coupling.largestTransportCorrection;
    return out;
}

// The coupling itself (the projection with the body as fluid and the rigid replacement) conserves
// the momentum: the first step, where the water is still at rest before it (nothing to advect),
// 0.14%. Later steps add the body's move over the grid and the liquid's semi-Lagrangian
// (MacCormack) advection. In the continuum the body's move over the liquid (the Reynolds
// transport term) and the advection's flux through its surface cancel (both are the momentum the
// moving surface sweeps); on the grid they do not: the move flips whole faces (about 1% of the
// start per face) and the advection is not conservative. The ledger (MOM_LEDGER=1) books each
// stage. Without the momentum regions (rigid_coupling.h, conserveMomentumBegin) the total swung
// between -2% and +3% (worst 2.63% over 0.3 s, at 0.05 s; stages over the run: the move +11.6%,
// advection -10.4%, projection with the moved-over booking -3.2%, extrapolation +0.7%, surface
// -0.6%); earlier tries, session 19: no moved-over booking 3.1%, booking also the partial faces'
// weight changes 8.3%, cfl 0.1 / 0.03 3.6 / 4.5%; session 20: advecting with the body's faces
// rigid (Carlson's combined field, the moved-over liquid booked before the advection) 3.9%.
// With the regions (their defect taken out each sub-step, 2 cells around the body) 0.063% over
// 0.3 s, but 1.69% over 1 s: the free surface's move (after the projection, outside the
// regions; it gives back what the advection carried out through the surface, not exactly) and,
// from 0.8 s, the body at the ball's surface (no region there) drifted it. With the whole grid's
// transport ledger as well (rigid_coupling.h, conserveMomentumAfterSurface; session 21; it runs
// here as the liquid touches no side), worst (MOM_STEPS=18 / 60 / 120): 0.145% / 0.189% / 0.189%
// over 0.3 / 1 / 2 s (the regions alone, MOM_NO_TRANSPORT=1: 0.063% / 1.69% / 6.85%; without
// either 2.63% / 9.98% / 15.2%): what is left is the coupling's own first step (0.145%; the
// surface's move hid 0.08% of it before). The path 6 cm above the centre (MOM_OFFSET=0.06: the
// body's box reaches the free surface, so it has no region): 0.128% / 0.151% / 0.273% (regions
// alone 5.18% / 8.44% / 13.0%, the same as without). The regions move the liquid
// and the body by at most 1.7e-4 m/s per sub-step, one value per region, the whole grid's
// ledger by less: the body's own slowdown is the one without either within 0.1% over 0.3 s (its
// speed 0.5 -> 0.104 m/s both ways) and within 0.9% over 1 s (2.0% over 2 s). The angular
// momentum about the ball's centre (printed; neither ledger holds it): 0 by symmetry on the
// centre line (|L - L0| < 1e-5 |p0| r); with MOM_OFFSET=0.06 (L0 = 0.40 |p0| r, r the ball's
// radius) it drifts by 2.3% / 2.7% / 4.2% of |p0| r over 0.3 / 1 / 2 s (6% / 7% / 10% of L0),
// with or without the ledgers alike.
TEST(WorldCoupling, LiquidAndBodyConserveMomentumWithoutGravity) {
    const bool quick = quickTestsSkipping("0.3-1 s and the body's slowing down: 0.3 s");
    const int steps = std::getenv("MOM_STEPS") ? std::max(18, std::atoi(std::getenv("MOM_STEPS"))) : quick ? 18 : 60;
    const Throw on = throwBall(true, steps, true);
    const Throw off = throwBall(false, steps, false);
    float slowdown = 0.0f;  // the largest difference of the body's speed, over its speed without
    for (size_t i = 0; i < on.speed.size(); ++i)
        slowdown = std::max(slowdown, std::abs(on.speed[i] - off.speed[i]) / std::abs(off.speed[i]));
    const float v = on.speed.back();
    std::printf("spin of the ball (symmetric about its path: ~0): %+.4f %+.4f %+.4f rad/s\n", on.spin.x, on.spin.y,
                on.spin.z);
    std::printf("momentum: first step %.3f%% (limit 1%%), worst over 0.3 s %.3f%% (limit 1%%; without the regions "
                "%.3f%%), over %.2f s %.3f%% (without %.3f%%); the body slowed from 0.5 to %.4f m/s (without the regions %.4f, largest difference %.2f%% "
                "of its speed, limit 2%%); the regions took %.2f%% of the start in all, at most %.2e m/s in one "
                "sub-step; the whole grid's transport ledger %.2f%%, at most %.2e m/s; angular momentum about the "
                "ball's centre: |L0| %.2e, |L - L0| at most %.2e of |p0| r (without the regions %.2e)\n",
                100.0 * on.first, 100.0 * on.worst18, 100.0 * off.worst18, steps / 60.0, 100.0 * on.worst,
                100.0 * off.worst, v, off.speed.back(),
                100.0 * slowdown, 100.0 * on.corrected / on.start, on.largest, 100.0 * on.transport / on.start,
                on.largestTransport, on.angularStart, on.angular, off.angular);
    EXPECT_LT(on.first, 0.01);
    EXPECT_LT(on.worst18, 0.01);
    EXPECT_LT(on.worst, 0.01) << "over 1 s (measured 0.189%; the regions alone 1.69%)";
    EXPECT_LT(slowdown, 0.02f) << "the regions leave the body's drag as it was";
    EXPECT_LT(on.largest, 0.002f) << "the regions' velocity change is small against the flow (0.1-0.5 m/s)";
    EXPECT_LT(on.largestTransport, 0.002f) << "so is the whole grid's";
    EXPECT_LT(glm::length(on.spin), 0.05f) << "the coupling's torque is symmetric (observed 0 to 4 digits)";
    if (quick) return;
    EXPECT_LT(v, 0.45f) << "the body hands momentum to the water";
    EXPECT_GT(v, 0.05f);
}

struct Sinking {
    double terminal = 0.0, before = 0.0, stokes = 0.0, first = 0.0, at18 = 0.0;
    double seconds = 0.0;
};

// The sphere of the test below at `cellsPerRadius` cells per radius; the box and the run scale
// with the sphere (box 15 r wide, 25 r tall, liquid 24 r deep).
Sinking sinkSphere(float cellsPerRadius, int viscosityIterations, bool print, int steps = 48) {
    World w;
    w.settings.rigid.ground = false;
    w.settings.rigid.allowSleep = false;
    const float r = 0.02f, rhoS = 3000.0f, mu = 10.0f, rhoF = 1000.0f;
    BodyDef ball;
    ball.name = "ball";
    ball.shape = sphere(r);
    ball.pose.translation = Vec3(0.15f, 0.4f, 0.15f);
    ball.resolution = 24;
    ball.density.base = rhoS;
    ball.material.arrheniusA = 0.0f;
    ball.dynamic = true;
    EXPECT_EQ(w.addBody(ball), "");
    FluidConfig c;
    const float scale = cellsPerRadius / 2.0f;
    c.resolution = Vec3i(int(std::lround(30 * scale)), int(std::lround(50 * scale)), int(std::lround(30 * scale)));
    c.spacing = 0.01f / scale;
    FluidSettings s;
    s.surface.particles = false;
    s.viscosity = mu;
    s.density = rhoF;
    s.viscosityIterations = viscosityIterations;
    s.faces[3].kind = FluidBoundary::Kind::Open;
    if (const char* p = std::getenv("COUPLING_PASSES")) s.couplingPasses = std::atoi(p);
    std::vector<Sdf> liquid{translate(box(Vec3(0.15f, 0.24f, 0.15f)), Vec3(0.15f, 0.24f, 0.15f))};  // 48 cm deep
    EXPECT_EQ(w.configureFluid(c, s, liquid, true), "");
    const float g = 9.81f;
    Sinking out;
    out.stokes = 2.0f / 9.0f * (rhoS - rhoF) * g * r * r / mu;
    const float dt = 1.0f / 60.0f;
    std::vector<float> vy;
    const auto t0 = std::chrono::steady_clock::now();
    // The speed from the centre's move over each step (the rigid velocity after a step holds part
    // of the next step's gravity: the rigid stage adds it before it moves the body).
    float y0 = w.bodies()[0].rigid.worldCom().y;
    for (int i = 0; i < steps; ++i) {
        w.step(dt);
        const float y1 = w.bodies()[0].rigid.worldCom().y;
        vy.push_back((y0 - y1) / dt);
        y0 = y1;
        if (print && i % 6 == 5) {
            const auto& cb = w.fluid().state.coupling.bodies;
            const Vec3 pi = cb.empty() ? Vec3(0.0f) : cb[0].pressureImpulse / dt;
            const Vec3 vi = cb.empty() ? Vec3(0.0f) : cb[0].viscousImpulse / dt;
            std::printf("t %.2f s: depth %.4f m, sinking at %.4f m/s (%.3f of Stokes); pressure force %.4f N, viscous %.4f N\n",
                        (i + 1) * dt, 0.48f - w.bodies()[0].rigid.worldCom().y, vy.back(), vy.back() / out.stokes, pi.y, vi.y);
        }
    }
    out.seconds = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
    // The last 15 steps and the 15 before them (steps - 30 >= 0: at least 30 steps).
    for (int i = steps - 15; i < steps; ++i) out.terminal += vy[size_t(i)] / 15.0;
    for (int i = steps - 30; i < steps - 15; ++i) out.before += vy[size_t(i)] / 15.0;
    out.first = vy[0];
    out.at18 = vy[18];
    return out;
}

// A heavy sphere (3000 kg/m^3, radius 2 cm) released in a liquid of 10 Pa s (honey): it speeds up
// and then holds a terminal velocity. Stokes: v = 2/9 (rho_s - rho_f) g r^2 / mu = 0.174 m/s at
// Reynolds number rho v 2r / mu ~ 0.8. The tank's walls (30 cm square, free-slip) slow it: for
// a no-slip cylinder of the inscribed radius (r / R = 0.133) Haberman and Sayre's factor is 0.72;
// the run (0.8 s) is also shorter than the tank's viscous time (L^2 / nu ~ 2 s), so the far flow
// is still developing. The body's viscous drag is the reaction the viscosity solve itself
// applied to the liquid faces next to every face the body closed for it (reopenCoveredFaces).
// Measured with one projection per sub-step (COUPLING_PASSES=1; speed from the centre's move
// per step, terminal the mean over the last 0.25 s; STOKES_TABLE=1 runs the three, 4 cells take
// ~90 s on the loaded machine; the default two passes: 1.166 at 2 cells):
//   cells per radius   2      3      4
//   terminal / Stokes  1.212  1.150  1.056
// (before the reaction came from the solve: 1.86, 2.65 at 2, 3 cells, getting worse with the
// grid). It converges towards Stokes' value from above, still above the wall-corrected one.
// The default run (2 cells, ~9 s) asserts the terminal velocity and the band [0.9, 1.35].
TEST(WorldCoupling, ASphereSinksAtATerminalVelocityNearStokes) {
    const char* env = std::getenv("STOKES_CELLS");
    std::vector<float> cells = {env ? float(std::atof(env)) : 2.0f};
    if (std::getenv("STOKES_TABLE")) cells = {2.0f, 3.0f, 4.0f};
    const float lambda = 0.02f / 0.15f;
    const double haberman = (1.0 - 0.75857 * std::pow(lambda, 5)) /
                            (1.0 - 2.1050 * lambda + 2.0865 * std::pow(lambda, 3) - 1.7068 * std::pow(lambda, 5) +
                             0.72603 * std::pow(lambda, 6));
    const bool quick = quickTestsSkipping("0.5-0.8 s and the terminal velocity's bounds: 0.5 s, speeding up");
    std::vector<double> ratios;
    for (float c : cells) {
        const Sinking r = sinkSphere(c, 30, cells.size() == 1, quick ? 30 : 48);
        if (quick) {
            std::printf("sinking sphere, 0.5 s: %.4f m/s at the start, %.4f at 0.3 s, %.4f over the last 0.25 s\n", r.first, r.at18,
                        r.terminal);
            EXPECT_GT(r.at18, r.first) << "it sped up from rest first";
            EXPECT_TRUE(std::isfinite(r.terminal));
            continue;
        }
        const double ratio = r.terminal / r.stokes;
        ratios.push_back(ratio);
        std::printf("sinking sphere (%.0f cells per radius): terminal %.4f m/s, Stokes %.4f m/s, ratio %.3f (band [0.9, 1.35] at 2 "
                    "cells; Haberman-Sayre wall factor %.3f); change over the last 0.25 s %.2f%% (limit 5%%); Re %.2f; %.1f s\n",
                    c, r.terminal, r.stokes, ratio, 1.0 / haberman, 100.0 * (r.terminal / r.before - 1.0),
                    1000.0 * r.terminal * 0.04 / 10.0, r.seconds);
        EXPECT_GT(r.terminal, 0.0);
        EXPECT_LT(std::abs(r.terminal / r.before - 1.0), 0.05) << "holds a terminal velocity";
        EXPECT_GT(r.at18, r.first) << "it sped up from rest first";
        if (c == 2.0f) {
            EXPECT_GT(ratio, 0.9);
            EXPECT_LT(ratio, 1.35);
        }
    }
    if (ratios.size() > 1) {
        std::printf("terminal / Stokes by cells per radius:");
        for (size_t i = 0; i < ratios.size(); ++i) std::printf("  %.0f: %.3f", cells[i], ratios[i]);
        std::printf("\n");
        for (size_t i = 1; i < ratios.size(); ++i) EXPECT_LT(ratios[i], ratios[i - 1]) << "converges with the grid";
    }
}

// The floating-and-sinking scene on coarse grids.
SceneDef coarseFloatSink() {
    std::string path;
    EXPECT_EQ(resolveScene("float_sink", &path), "");
    SceneLoadOptions o;
    o.overrides = {"fluid.resolution=24", "solids[0].resolution=16", "solids[1].resolution=16",
                   "solids[2].resolution=16"};
    SceneDef def;
    EXPECT_EQ(loadSceneFile(path, o, &def), "");
    return def;
}

void expectSameBodiesAndFluid(const World& a, const World& b, const std::string& when) {
    ASSERT_EQ(a.bodies().size(), b.bodies().size()) << when;
    for (size_t i = 0; i < a.bodies().size(); ++i) {
        const Body& x = a.bodies()[i];
        const Body& y = b.bodies()[i];
        EXPECT_EQ(x.rigid.pose.translation, y.rigid.pose.translation) << when << " body " << i;
        EXPECT_EQ(x.rigid.pose.rotation, y.rigid.pose.rotation) << when << " body " << i;
        EXPECT_EQ(x.rigid.linearVelocity, y.rigid.linearVelocity) << when << " body " << i;
        EXPECT_EQ(x.rigid.angularVelocity, y.rigid.angularVelocity) << when << " body " << i;
    }
    std::vector<uint8_t> fa, fb;
    saveFluid(a.fluid().state, &fa);
    saveFluid(b.fluid().state, &fb);
    EXPECT_TRUE(fa == fb) << when << ": the fluids differ";
}

// float_sink's tank (1 m x 0.5 m, 48 x 24 x 24 cells, water 24 cm deep, no viscosity) with its
// surface tilted by 4 degrees, sloshing, and a static 12 cm box through the water line (a cube
// of the scene held where it floats). The ratio of the liquid's mean kinetic energy over 7-10 s
// to that over 1-4 s: the tank alone (SLOSH_NO_BOX=1) 0.902, the box held under the surface
// (SLOSH_BOX_Y=0.11) 0.92: the sloshing itself is barely damped (no viscosity, and the
// advection's own loss is small). The box through the water line must not add energy. Before
// the liquid cells inside a solid (centre inside, faces open: their level set is the
// extension's, LiquidSurface::extendIntoSolid, pinned to their neighbours') had their faces to
// the air sealed for the solve (sealExtendedSurfaces, rigid_coupling.h), the liquid in those
// slivers along the box's sides fell at 0.65-1.7 m/s (the slosh elsewhere ~0.2 m/s), fed from
// the air above a surface that never drained, and the tank gained energy: ratio 1.403
// (0.689 -> 0.967 J); now 0.904 (0.529 -> 0.478 J). (Advecting those cells' level set instead
// also gives 0.904, but the acid film on pillars_acid's bar then never splits it.)
// float_sink's tank (1 m x 0.5 m, `cells` x cells/2 x cells/2, water 24 cm deep, its surface
// tilted by 4 degrees, no viscosity) with a static 12 cm box ("post", grid `boxCells`) at height
// boxY turned by boxDeg about z, through the water line; none when !withBox.
std::string buildTiltedTankWithAPost(int cells, int boxCells, float boxY, float boxDeg, bool withBox, World* w) {
    w->settings.rigid.ground = false;
    FluidConfig c;
    c.resolution = Vec3i(cells, cells / 2, cells / 2);
    c.spacing = 1.0f / float(cells);
    FluidSettings s;
    s.faces[3].kind = FluidBoundary::Kind::Open;
    s.surface.particles = false;
    if (withBox) {
        BodyDef b;
        b.name = "post";
        b.shape = box(Vec3(0.06f, 0.06f, 0.06f));
        b.pose.translation = Vec3(0.3f, boxY, 0.25f);
        if (boxDeg != 0.0f) b.pose.rotation = glm::angleAxis(glm::radians(boxDeg), Vec3(0, 0, 1));
        b.resolution = boxCells;
        b.material.arrheniusA = 0.0f;
        b.dynamic = false;
        if (std::string err = w->addBody(b); !err.empty()) return err;
    }
    std::vector<Sdf> water{translate(rotate(box(Vec3(0.7f, 0.3f, 0.3f)), glm::angleAxis(glm::radians(4.0f), Vec3(0, 0, 1))),
                                     Vec3(0.5f, -0.06f, 0.25f))};
    return w->configureFluid(c, s, water, true);
}

TEST(WorldCoupling, ASolidThroughTheWaterLineDoesNotPumpASloshingTank) {
    World w;
    const char* y = std::getenv("SLOSH_BOX_Y");
    const char* deg = std::getenv("SLOSH_BOX_DEG");
    ASSERT_EQ(buildTiltedTankWithAPost(48, 32, y ? float(std::atof(y)) : 0.24f, deg ? float(std::atof(deg)) : 0.0f,
                                       !std::getenv("SLOSH_NO_BOX"), &w),
              "");
    const float dt = 1.0f / 60.0f;
    const bool quick = quickTestsSkipping("seconds 2-10 and the energy ratio's bounds: 2 s, a finite state");
    const int steps = quick ? 120 : 600;
    double early = 0.0, late = 0.0, win = 0.0;
    for (int i = 0; i < steps; ++i) {
        w.step(dt);
        const double ke = w.fluid().stats.kineticEnergy;
        if (i >= 60 && i < 240) early += ke / 180.0;
        if (i >= 420) late += ke / 180.0;
        win += ke / 60.0;
        if (i % 60 == 59) {
            std::printf("t %4.1f s: liquid kinetic energy %.4f J (mean over the last second %.4f J), volume %+.3f%%\n", (i + 1) * dt, ke,
                        win, 100.0 * (w.fluid().stats.liquidVolume / w.fluid().initialVolume - 1.0));
            win = 0.0;
        }
    }
    const double ratio = late / early;
    std::printf("sloshing tank with a box through the water line: mean kinetic energy %.4f J over 1-4 s, %.4f J over 7-10 s, ratio %.3f "
                "(limit 1: no energy gained; 1.403 before the fix; the tank alone 0.902)\n", early, late, ratio);
    if (quick) {
        EXPECT_TRUE(std::isfinite(w.fluid().stats.kineticEnergy) && std::isfinite(w.fluid().stats.liquidVolume));
        return;
    }
    EXPECT_LT(ratio, 1.0) << "the box pumps energy into the tank";
    EXPECT_GT(ratio, 0.5) << "the sloshing itself is barely damped (no viscosity)";
}

// The sealed faces (sealExtendedSurfaces) are found per slice: the tank of the test above, coarse
// (24 x 12 x 12), 40 steps with one thread and with two give the same fluid, bit for bit.
TEST(WorldCoupling, SealedSliversMatchForOneAndTwoThreads) {
    ThreadGuard guard;
    std::vector<uint8_t> bytes[2];
    for (int t = 0; t < 2; ++t) {
        setThreadCount(t + 1);
        World w;
        ASSERT_EQ(buildTiltedTankWithAPost(24, 16, 0.24f, 0.0f, true, &w), "");
        for (int i = 0; i < 40; ++i) w.step(1.0f / 60.0f);
        saveFluid(w.fluid().state, &bytes[t]);
    }
    std::printf("sealed slivers: fluid state %zu bytes, one and two threads %s\n", bytes[0].size(),
                bytes[0] == bytes[1] ? "identical" : "differ");
    EXPECT_TRUE(bytes[0] == bytes[1]);
}

// Diagnostic (LIGHT_CUBES=1): float_sink for LIGHT_SECONDS (10) s, printing every 0.5 s the
// mechanical energy (liquid kinetic + potential + the bodies', from the start; the liquid's
// potential drifts by ~0.1 J/s late in the run with the volume correction), the liquid's kinetic
// energy and each body's height, tilt and spin, and the mean spin over 6.7 s to the end.
// LIGHT_HOLD=T holds every body at its pose from T s on (coupled, velocity 0), LIGHT_ONEWAY=1
// with it makes them one-way solids, LIGHT_RES=N the fluid's cells. Measured (liquid kinetic
// energy at 9-10 s; mean spin pine, oak): free 0.13-0.17 J, 0.57 / 0.40 rad/s (the same with
// sealExtendedSurfaces: every body here is coupled, and a coupled body's cells are the
// coupling's); held (coupled) from 5 s 0.10-0.16 J, flat over 10-14 s; held one-way from 5 s,
// mean over 5-14 s 0.24 J before the seal, 0.17 J with it. The mechanical energy falls from the
// drop's 7.8 J to a slosh of ~0.3 J that this inviscid tank keeps (its own ratio over 6 s is
// 0.90, ASolidThroughTheWaterLineDoesNotPumpASloshingTank), and the light cubes, edge up, follow
// its waves (slope k A ~ 0.05 rad at omega ~ 4.4 rad/s for the fundamental): they rock because
// the tank sloshes, not because the coupling feeds them.
TEST(WorldCoupling, LightCubesDiagnostic) {
    if (!std::getenv("LIGHT_CUBES")) GTEST_SKIP() << "LIGHT_CUBES=1 runs it";
    std::string path;
    ASSERT_EQ(resolveScene("float_sink", &path), "");
    SceneLoadOptions o;
    if (const char* r = std::getenv("LIGHT_RES")) o.overrides.push_back(std::string("fluid.resolution=") + r);
    SceneDef def;
    ASSERT_EQ(loadSceneFile(path, o, &def), "");
    World w;
    ASSERT_EQ(loadScene(def, &w), "");
    const float dt = def.timeStep;
    const float hold = std::getenv("LIGHT_HOLD") ? float(std::atof(std::getenv("LIGHT_HOLD"))) : 1e9f;
    const float seconds = std::getenv("LIGHT_SECONDS") ? float(std::atof(std::getenv("LIGHT_SECONDS"))) : 10.0f;
    const int steps = int(seconds / dt + 0.5f);
    std::vector<Transform> held;
    const int S = w.settings.rigid.substeps;
    const Vec3 lag = w.gravity * (dt * float(S - 1) / float(2 * S));
    double spin[3] = {0, 0, 0};
    int spinCount = 0;
    for (int i = 0; i < steps; ++i) {
        const float t = float(i) * dt;
        if (t >= hold) {
            if (held.empty())
                for (const Body& b : w.bodies()) held.push_back(b.rigid.pose);
            const bool oneWay = std::getenv("LIGHT_ONEWAY") != nullptr;
            if (oneWay) w.fluid().twoWay = false;
            for (size_t k = 0; k < w.bodies().size(); ++k) {
                w.bodies()[k].rigid.pose = held[k];
                w.bodies()[k].rigid.linearVelocity = oneWay ? Vec3(0.0f) : lag;
                w.bodies()[k].rigid.angularVelocity = Vec3(0.0f);
            }
        }
        w.step(dt);
        if (t >= 6.7f)
            for (size_t k = 0; k < 3 && k < w.bodies().size(); ++k) spin[k] += glm::length(w.bodies()[k].rigid.angularVelocity);
        spinCount += t >= 6.7f;
        double pe = 0.0;
        {
            const FluidState& fs = w.fluid().state;
            const float h = fs.cells.spacing;
            const Vec3i n = fs.cells.size;
            for (int k = 0; k < n.z; ++k)
                for (int j = 0; j < n.y; ++j)
                    for (int ii = 0; ii < n.x; ++ii) {
                        const float fr = std::clamp(0.5f - fs.surface.phi().at(ii, j, k) / h, 0.0f, 1.0f);
                        const float open = std::clamp(0.5f + fs.solidPhi.at(ii, j, k) / h, 0.0f, 1.0f);
                        pe += double(fr * open) * 1000.0 * 9.81 * h * h * h * fs.cells.cellCenter(ii, j, k).y;
                    }
        }
        double bodiesE = 0.0;
        for (const Body& b : w.bodies()) {
            const Vec3 v = b.rigid.linearVelocity - lag, om = b.rigid.angularVelocity;
            bodiesE += 0.5 * b.rigid.mass() * glm::dot(v, v) + 0.5 * glm::dot(om, b.rigid.worldInertia() * om) +
                       b.rigid.mass() * 9.81 * b.rigid.worldCom().y;
        }
        static double e0 = 0.0, win = 0.0;
        static int winN = 0;
        const double total = w.fluid().stats.kineticEnergy + pe + bodiesE;
        if (i == 0) e0 = total;
        win += total - e0;
        ++winN;
        if (i % 30 == 29) {
            std::printf("t %5.2f s: total energy %+.4f J (mean over the last 0.5 s %+.4f; liquid PE %.4f) ", t + dt, total - e0,
                        win / winN, pe);
            win = 0.0;
            winN = 0;
            double eb = 0.0;
            std::printf("liquid KE %.5f J", w.fluid().stats.kineticEnergy);
            for (const Body& b : w.bodies()) {
                const Vec3 v = b.rigid.linearVelocity, om = b.rigid.angularVelocity;
                const double e = 0.5 * b.rigid.mass() * glm::dot(v, v) + 0.5 * glm::dot(om, b.rigid.worldInertia() * om);
                eb += e;
                const Vec3 up = b.rigid.pose.rotation * Vec3(0, 1, 0);
                std::printf(" | %s y %.3f tilt %.0f spin %.3f", b.name.c_str(), b.rigid.worldCom().y,
                            glm::degrees(std::acos(std::clamp(up.y, -1.0f, 1.0f))), glm::length(om));
            }
            std::printf(" | bodies KE %.5f J\n", eb);
        }
    }
    if (spinCount > 0)
        std::printf("mean spin over 6.7-%.0f s: %.3f %.3f %.3f rad/s\n", seconds, spin[0] / spinCount, spin[1] / spinCount,
                    spin[2] / spinCount);
}

TEST(WorldCoupling, CoupledBodiesResumeBitwiseAndMatchForOneAndTwoThreads) {
    ThreadGuard guard;
    const SceneDef def = coarseFloatSink();
    const float dt = def.timeStep;
    // The bodies reach the water after about 15 steps; the checkpoint is taken while they splash.
    World straight, first;
    setThreadCount(2);
    ASSERT_EQ(loadScene(def, &straight), "");
    ASSERT_EQ(loadScene(def, &first), "");
    for (int s = 0; s < 24; ++s) {
        straight.step(dt);
        first.step(dt);
    }
    ASSERT_FALSE(straight.fluid().state.coupling.bodies.empty()) << "the bodies are coupled by now";
    World resumed;
    ASSERT_EQ(resumeThroughCheckpoint(def, first, 24, "coupling.ckpt", &resumed), "");
    for (int s = 0; s < 12; ++s) {
        straight.step(dt);
        resumed.step(dt);
    }
    expectSameBodiesAndFluid(straight, resumed, "12 steps after the restore");
    // One thread, the same 36 steps from the start.
    setThreadCount(1);
    World one;
    ASSERT_EQ(loadScene(def, &one), "");
    for (int s = 0; s < 36; ++s) one.step(dt);
    expectSameBodiesAndFluid(straight, one, "36 steps, 2 threads against 1");
}

// The floating-and-sinking preset (issue 26's third scene), coarse (fluid 24 cells: 2.1 cm): after
// 4 s the pine (300 kg/m^3) and the oak (700) float where Archimedes puts them and the stone
// (2500) lies on the floor. The water line rises from 0.24 m by the bodies' displaced volume over
// the tank's 0.5 m^2: (0.3 + 0.7) 0.12^3 + (4/3) pi 0.05^3 = 2.25e-3 m^3, 4.5 mm. A cube of
// relative density s floating flat has its centre (s - 1/2) 0.12 below the line, +-0.024 m for
// s = 0.3 / 0.7; both are unstable flat (0.21 < s < 0.79) and tip edge-up, where the centre sits
// +-0.0192 m from the line (the diamond's submerged area s 0.12^2 = x^2); either way within
// 0.0125 m (0.6 fluid cell) of the mean of the two.
TEST(WorldCoupling, FloatSinkThePineAndTheOakFloatAndTheStoneSinks) {
    const SceneDef def = coarseFloatSink();
    World w;
    ASSERT_EQ(loadScene(def, &w), "");
    const float dt = def.timeStep;
    const float line = 0.24f + 2.252e-3f / 0.5f;            // m, the water line with the bodies in
    const float pineWant = line + 0.5f * (0.024f + 0.0192f);  // m
    const float oakWant = line - 0.5f * (0.024f + 0.0192f);
    float pine = 0.0f, oak = 0.0f, stone = 0.0f;
    const int steps = 240;
    for (int s = 0; s < steps; ++s) {
        w.step(dt);
        if (s >= steps - 30) {  // the mean over the last half second (the tank still sloshes)
            pine += w.bodies()[0].rigid.worldCom().y / 30.0f;
            oak += w.bodies()[1].rigid.worldCom().y / 30.0f;
            stone += w.bodies()[2].rigid.worldCom().y / 30.0f;
        }
    }
    std::printf("float_sink after %.1f s: centres pine %.4f m (want %.4f +- 0.0125), oak %.4f (want %.4f +- 0.0125), "
                "stone %.4f (its radius 0.05 on the floor); liquid drift %.3f%%\n",
                steps * dt, pine, pineWant, oak, oakWant, stone,
                100.0 * (w.fluid().stats.liquidVolume / w.fluid().initialVolume - 1.0));
    EXPECT_NEAR(pine, pineWant, 0.0125f) << "the pine floats at its Archimedes height";
    EXPECT_NEAR(oak, oakWant, 0.0125f) << "the oak floats lower, at its Archimedes height";
    EXPECT_NEAR(stone, 0.05f, 0.01f) << "the stone lies on the floor";
}

// The zero-gravity throw with both momentum ledgers running (the regions and the whole grid's,
// rigid_coupling.h): one and two threads give the same world. (The whole grid's ledger keeps
// nothing from one stepFluid call to the next, so a checkpoint resumes as before.)
TEST(WorldCoupling, TheZeroGravityThrowMatchesForOneAndTwoThreads) {
    ThreadGuard guard;
    World one, two;
    setThreadCount(1);
    buildThrow(true, &one);
    for (int i = 0; i < 8; ++i) one.step(1.0f / 60.0f);
    setThreadCount(2);
    buildThrow(true, &two);
    for (int i = 0; i < 8; ++i) two.step(1.0f / 60.0f);
    EXPECT_GT(two.fluid().state.coupling.transportCorrected, 0.0) << "the whole grid's ledger ran";
    expectSameBodiesAndFluid(one, two, "8 steps, 1 thread against 2");
}

// The pillars_acid preset (paper figure 2, acid in the liquid), coarse (fluid 48 cells, bar 48):
// the acid liquid poured on the middle of the bar eats through it, and the two halves fall off
// the pillars, turning, into the pool. Before the pour was three streams across the bar's depth
// (one stream 18 cm wide at 10 M, fbc380a and after) the stream drilled a hole through the
// middle and then fell through it, touching no metal: the bar never split in the 450 frames
// (acid consumed stopped at 298 of 840 mol poured by frame 215). Measured: split at frame ~135
// here, the halves turning at up to ~5-7 rad/s and in the pool within 30 frames (at the
// preset's 64 fluid / 96 bar cells: split at frame ~197 of 450, both halves at rest in the pool by 255).
// Session 21: the split hung on the last ligament, thinner than a cell, which the liquid contact
// (world_liquid_chem.cpp, liquidCellAt) missed (a vanishing central gradient; the sample one
// fluid cell out landing beside the stream): the bar split or not on a 0.3 mm shift of its start
// or on the rigid solver's sweep order. With the contact found there: split at frames 172-197 for
// starts shifted by 0, +-0.3 mm and either sweep order.
TEST(WorldCoupling, PillarsAcidBarSplitsAndTheHalvesFallIntoThePool) {
    std::string path;
    ASSERT_EQ(resolveScene("pillars_acid", &path), "");
    SceneLoadOptions o;
    o.overrides = {"fluid.resolution=48", "solids[0].resolution=48"};
    SceneDef def;
    ASSERT_EQ(loadSceneFile(path, o, &def), "");
    World w;
    ASSERT_EQ(loadScene(def, &w), "");
    const int perFrame = stepsPerFrame(1.0 / def.fps, def.timeStep);
    const float dt = float(1.0 / def.fps / perFrame);
    auto halves = [&w]() {
        std::vector<const Body*> out;
        for (const Body& b : w.bodies())
            if (b.dynamic() && b.rigid.mass() > 10.0f) out.push_back(&b);
        return out;
    };
    const int limit = 225;  // frames of 1/30 s (the preset runs 450)
    int split = -1;
    float spin = 0.0f, lowest = 10.0f;
    // Until the split (at most `limit` frames), then 30 frames more (past `limit` if need be).
    for (int f = 0; f < limit || (split >= 0 && f <= split + 30); ++f) {
        for (int k = 0; k < perFrame; ++k) w.step(dt);
        const std::vector<const Body*> h = halves();
        if (split < 0 && h.size() >= 2) split = f;
        if (split >= 0) {
            float top = 0.0f;
            for (const Body* b : h) {
                spin = std::max(spin, glm::length(b->rigid.angularVelocity));
                top = std::max(top, b->rigid.worldCom().y);
            }
            lowest = std::min(lowest, top);
            if (f >= split + 30) break;
        }
    }
    std::printf("pillars_acid (fluid 48, bar 48): split at frame %d (limit %d), halves %zu, fastest spin %.2f rad/s (want > 1), "
                "the higher half's centre down to %.3f m within 30 frames (1 s) (want < 0.6 m: in the pool, the pillars' top at 1 m)\n",
                split, limit, halves().size(), spin, lowest);
    ASSERT_GE(split, 0) << "the bar never split";
    EXPECT_EQ(halves().size(), 2u);
    EXPECT_GT(spin, 1.0f) << "the halves turn as they leave the pillars";
    EXPECT_LT(lowest, 0.6f) << "both halves fell into the pool";
}

}  // namespace
}  // namespace corrode

