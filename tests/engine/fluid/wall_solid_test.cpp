// A moving solid that covers part of the box's walls (engine/fluid/fluid.cpp applyBorderFaces):
// the wall's covered part moves with the solid, so a rigid motion keeps every cell's solid flux
// closed and the projection needs no jet through the open slivers of the cells the solid fills.
// Found in the bundled pillars_acid (session 22): the bar's halves, pressed into the pool's floor
// and sliding through its front and back walls, drove 15-44 m/s through faces 2-14% open, which
// set the CFL (5-7 fluid sub-steps a frame against 2).

#include <gtest/gtest.h>

#include <cmath>
#include <iterator>
#include <cstdio>
#include <cstring>
#include <vector>

#include "core/parallel.h"
#include "fluid/fluid.h"
#include "fluid/fluid_scenes.h"

namespace corrode {
namespace {

constexpr float kDt = 1.0f / 60.0f;

struct OneThread : ScopedThreadCount {
    OneThread() : ScopedThreadCount(1) {}
};

// Max |u| over the faces the CFL step reads (the liquid's and the extrapolated ones).
double fastestFace(const FluidState& s) {
    double m = 0;
    for (int a = 0; a < 3; ++a) {
        const ScalarGrid& u = s.mac.component(a);
        for (int64_t i = 0; i < u.cellCount(); ++i)
            if (s.faceValid[a][size_t(i)]) m = std::max(m, double(std::abs(u[i])));
    }
    return m;
}

struct WallCase {
    const char* name;
    Vec3 center;    // m, at t = 0
    Vec3 velocity;  // m/s
    Vec3 spin;      // rad/s, about the centre
    Vec3 tilt{0.0f};  // rad, the box's rotation at t = 0 (axis times angle)
};

// A box 0.2 m wide, submerged in a still tank (16^3 cells of 1/16 m, liquid 0.75 m deep) and
// reaching 0.05 m through a wall, moves rigidly for 0.25 s. Returns the fastest face over the
// steps (after the first, which settles the hydrostatic start) and the substeps taken.
double runCase(const WallCase& c, int* substeps) {
    const Vec3i res(16);
    FluidScene sc = tankScene(res, 1.0f / 16.0f, 0.75f);
    FluidState s;
    resetFluid(sc.config, sc.settings, sc.liquid, &s);
    const Vec3 half(0.1f);
    auto view = [&](double t) {
        const Vec3 ctr = c.center + c.velocity * float(t);
        const float angle = glm::length(c.spin) * float(t);
        const Vec3 axis = glm::length(c.spin) > 0 ? glm::normalize(c.spin) : Vec3(0, 0, 1);
        const float tiltAngle = glm::length(c.tilt);
        const Quat tilt = tiltAngle > 0 ? glm::angleAxis(tiltAngle, c.tilt / tiltAngle) : Quat(1, 0, 0, 0);
        const Mat3 rot = glm::mat3_cast(glm::angleAxis(angle, axis) * tilt);
        const Mat3 inv = glm::transpose(rot);
        const Vec3 v = c.velocity, w = c.spin;
        FluidSolidView fv;
        fv.phi = [ctr, inv, half](const Vec3& p) {
            return boxDistance(inv * (p - ctr), -half, half);
        };
        fv.velocity = [ctr, v, w](const Vec3& p) { return v + glm::cross(w, p - ctr); };
        const float r = glm::length(half);
        fv.boundsMin = ctr - Vec3(r);
        fv.boundsMax = ctr + Vec3(r);
        fv.id = 3;
        fv.version = uint64_t(std::llround(t * 1e6)) + 1;
        return fv;
    };
    double worst = 0;
    *substeps = 0;
    for (int f = 0; f < 16; ++f) {
        updateSolids({view(f * kDt)}, &s);
        const FluidStats st = stepFluid(sc.settings, kDt, &s);
        if (f == 0) continue;
        worst = std::max(worst, fastestFace(s));
        *substeps += st.substeps;
    }
    return worst;
}

TEST(Fluid, ASolidMovingThroughAWallDrivesNoJets) {
    OneThread one;
    // Rigid motions of a submerged box through the floor and a side wall. A box moving at V
    // through still liquid drives the liquid beside it at about V (potential flow round its
    // edges: ~2 V); the limit is 3 V, and the CFL step then stays one sub-step per 1/60 s.
    const WallCase cases[] = {
        {"into the floor", Vec3(0.5f, 0.05f, 0.5f), Vec3(0.0f, -0.6f, 0.0f), Vec3(0.0f)},
        {"out of the floor", Vec3(0.5f, 0.0f, 0.5f), Vec3(0.0f, 0.6f, 0.0f), Vec3(0.0f)},
        {"through a side", Vec3(0.5f, 0.35f, 0.05f), Vec3(0.3f, 0.0f, -0.6f), Vec3(0.0f)},
        {"tumbling on the floor", Vec3(0.5f, 0.06f, 0.5f), Vec3(0.4f, -0.2f, 0.0f),
         Vec3(0.0f, 0.0f, 4.0f)},
    };
    // Tilted boxes (their slanted faces cut the cells along the wall into slivers): before the
    // walls' covered parts moved with the solid, 13-92 x (up to 59 m/s), up to 22 sub-steps in 15.
    std::vector<WallCase> all(std::begin(cases), std::end(cases));
    for (int t : {1, 4}) {
        const float a = 0.07f * float(t + 1);
        all.push_back({"tilted, into the floor", Vec3(0.5f, 0.02f + 0.01f * float(t % 4), 0.5f),
                       Vec3(0.2f, -0.6f, 0.1f), Vec3(0.0f), Vec3(a, 0.0f, 1.3f * a)});
        all.push_back({"tilted, through a side", Vec3(0.5f, 0.35f, 0.02f + 0.01f * float(t % 4)),
                       Vec3(0.2f, 0.1f, -0.6f), Vec3(0.0f), Vec3(a, 1.3f * a, 0.0f)});
    }
    for (const WallCase& c : all) {
        int substeps = 0;
        const double worst = runCase(c, &substeps);
        // The fastest rigid velocity over the box (its corners).
        const double vmax = glm::length(c.velocity) + glm::length(c.spin) * std::sqrt(3.0) * 0.1;
        std::printf(
            "solid through a wall, %s: fastest face %.2f m/s = %.2f x the box's fastest point "
            "(%.2f m/s; limit 3x), %d sub-steps in 15 steps\n",
            c.name, worst, worst / vmax, vmax, substeps);
        EXPECT_LT(worst, 3.0 * vmax) << c.name;
    }
}

// composeSolids computes again only the faces and cells with a corner node that changed
// (FluidState::ComposeMemo): a still box and a tilted box moving and spinning through the tank,
// stepped twice, once with the memo and once with it cleared before every step (everything
// composed): the face fractions, face velocities, cell phi and the velocity field are bitwise
// the same after every step.
TEST(Fluid, SolidsComposedFromTheirChangedNodesMatchAWholeCompose) {
    OneThread one;
    const Vec3i res(16);
    FluidScene sc = tankScene(res, 1.0f / 16.0f, 0.75f);
    FluidState memo, whole;
    resetFluid(sc.config, sc.settings, sc.liquid, &memo);
    resetFluid(sc.config, sc.settings, sc.liquid, &whole);
    const Vec3 half(0.1f);
    FluidSolidView still;
    still.phi = [half](const Vec3& p) { return boxDistance(p - Vec3(0.25f, 0.1f, 0.25f), -half, half); };
    still.velocity = [](const Vec3&) { return Vec3(0.0f); };
    still.boundsMin = Vec3(0.25f, 0.1f, 0.25f) - Vec3(0.2f);
    still.boundsMax = Vec3(0.25f, 0.1f, 0.25f) + Vec3(0.2f);
    still.id = 1;
    still.version = 1;
    auto moving = [&](double t) {
        const Vec3 ctr = Vec3(0.6f, 0.4f, 0.6f) + Vec3(0.3f, -0.5f, 0.1f) * float(t);
        const Mat3 rot = glm::mat3_cast(glm::angleAxis(0.3f + 3.0f * float(t), glm::normalize(Vec3(1, 2, 0.5f))));
        const Mat3 inv = glm::transpose(rot);
        const Vec3 v(0.3f, -0.5f, 0.1f), w = 3.0f * glm::normalize(Vec3(1, 2, 0.5f));
        FluidSolidView fv;
        fv.phi = [ctr, inv, half](const Vec3& p) { return boxDistance(inv * (p - ctr), -half, half); };
        fv.velocity = [ctr, v, w](const Vec3& p) { return v + glm::cross(w, p - ctr); };
        fv.boundsMin = ctr - Vec3(0.2f);
        fv.boundsMax = ctr + Vec3(0.2f);
        fv.id = 3;
        fv.version = uint64_t(std::llround(t * 1e6)) + 1;
        return fv;
    };
    auto same = [](const std::vector<float>& a, const std::vector<float>& b) {
        return a.size() == b.size() && std::memcmp(a.data(), b.data(), a.size() * sizeof(float)) == 0;
    };
    for (int f = 0; f < 12; ++f) {
        updateSolids({still, moving(f * kDt)}, &memo);
        updateSolids({still, moving(f * kDt)}, &whole);
        whole.composeMemo = FluidState::ComposeMemo{};
        stepFluid(sc.settings, kDt, &memo);
        stepFluid(sc.settings, kDt, &whole);
        int64_t changed = 0;
        for (uint8_t c : memo.composeMemo.changed) changed += c;
        bool faces = true, vel = true;
        for (int a = 0; a < 3; ++a) {
            faces = faces && same(memo.faceWeight[a].data(), whole.faceWeight[a].data()) &&
                    same(memo.solidVelocity[a].data(), whole.solidVelocity[a].data());
            vel = vel && same(memo.mac.component(a).data(), whole.mac.component(a).data());
        }
        const bool cells = same(memo.solidPhi.data(), whole.solidPhi.data());
        std::printf("compose memo, step %d: %lld of %zu nodes changed; faces %s, cells %s, velocity %s\n", f,
                    (long long)changed, memo.composeMemo.changed.size(), faces ? "same" : "DIFFER",
                    cells ? "same" : "DIFFER", vel ? "same" : "DIFFER");
        EXPECT_TRUE(faces && cells && vel) << "step " << f;
        if (f > 0) {
            EXPECT_LT(changed, int64_t(memo.composeMemo.changed.size()) / 2) << "step " << f;
        }
    }
}

}  // namespace
}  // namespace corrode
