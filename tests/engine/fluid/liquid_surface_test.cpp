#include <gtest/gtest.h>

#include <chrono>
#include <cmath>
#include <cstdio>
#include <cstring>
#include <ctime>

#include "core/parallel.h"
#include "fluid/liquid_surface.h"

namespace corrode {
namespace {

// Writes vel(position) onto every face of `mac`.
template <class F>
void fillMac(MacGrid* mac, const F& vel) {
    for (int axis = 0; axis < 3; ++axis) {
        ScalarGrid& g = mac->component(axis);
        const GridShape& s = g.shape();
        for (int k = 0; k < s.size.z; ++k)
            for (int j = 0; j < s.size.y; ++j)
                for (int i = 0; i < s.size.x; ++i) g.at(i, j, k) = vel(s.cellCenter(i, j, k))[axis];
    }
}

// mac = base * scale, face by face.
void scaleMac(const MacGrid& base, float scale, MacGrid* mac) {
    for (int axis = 0; axis < 3; ++axis) {
        const std::vector<float>& a = base.component(axis).data();
        std::vector<float>& b = mac->component(axis).data();
        for (size_t n = 0; n < a.size(); ++n) b[n] = a[n] * scale;
    }
}

float sphereSdf(const Vec3& p, const Vec3& c, float r) {
    return glm::length(p - c) - r;
}

// Zalesak's slotted sphere (Enright 2002 sec. 5.2, scaled to the unit cube): radius 0.15 at
// (0.5, 0.75, 0.5), a slot 0.05 wide (x) cut from the bottom up to 0.125 below the top... the
// slot runs through the sphere in z and from its bottom to y = 0.75 + 0.15 - 0.125.
float zalesakSdf(const Vec3& p) {
    const float sphere = sphereSdf(p, Vec3(0.5f, 0.75f, 0.5f), 0.15f);
    // Slot box: |x - 0.5| < 0.025, y < 0.775, all z.
    const float dx = std::abs(p.x - 0.5f) - 0.025f;
    const float dy = p.y - 0.775f;
    const float box = std::max(dx, dy);  // < 0 inside the slot (a distance bound outside)
    return std::max(sphere, -box);
}

// Volume of {phi < 0} where the two fields disagree, by cell fractions (the symmetric difference).
double symmetricDifference(const ScalarGrid& a, const ScalarGrid& b) {
    const float invH = 1.0f / a.spacing();
    double sum = 0.0;
    for (int64_t c = 0; c < a.cellCount(); ++c) {
        const double fa = std::clamp(0.5f - a[c] * invH, 0.0f, 1.0f);
        const double fb = std::clamp(0.5f - b[c] * invH, 0.0f, 1.0f);
        sum += std::abs(fa - fb);
    }
    const double h = a.spacing();
    return sum * h * h * h;
}

bool sameBits(const void* a, const void* b, size_t bytes) {
    return std::memcmp(a, b, bytes) == 0;
}

bool sameState(const LiquidSurface& x, const LiquidSurface& y) {
    const auto& px = x.particles();
    const auto& py = y.particles();
    return x.phi().data().size() == y.phi().data().size() &&
           sameBits(x.phi().data().data(), y.phi().data().data(),
                    x.phi().data().size() * sizeof(float)) &&
           px.size() == py.size() &&
           sameBits(px.position.data(), py.position.data(), px.size() * sizeof(Vec3)) &&
           sameBits(px.radius.data(), py.radius.data(), px.size() * sizeof(float)) &&
           sameBits(px.sign.data(), py.sign.data(), px.size()) &&
           x.particleCount() == y.particleCount();
}

// LeVeque's 3D deformation field (Enright 2002 sec. 5.3), period T, reversed by cos(pi t / T).
Vec3 levequeVelocity(const Vec3& p) {
    const float pi = float(kPi);
    const float sx = std::sin(pi * p.x), sy = std::sin(pi * p.y), sz = std::sin(pi * p.z);
    const float s2x = std::sin(2 * pi * p.x), s2y = std::sin(2 * pi * p.y),
                s2z = std::sin(2 * pi * p.z);
    return Vec3(2.0f * sx * sx * s2y * s2z, -s2x * sy * sy * s2z, -s2x * s2y * sz * sz);
}

struct DeformResult {
    double v0 = 0, v1 = 0, symDiff = 0, sphereVolume = 0, ms = 0;
    int64_t maxParticles = 0;
};

DeformResult runDeformation(int n, bool particles, bool macCormack, int steps) {
    const GridShape shape{Vec3i(n), Vec3(0.0f), 1.0f / float(n)};
    const Vec3 c(0.35f);
    const float r = 0.15f, T = 3.0f;
    auto init = [&](const Vec3& p) { return sphereSdf(p, c, r); };
    LiquidSurfaceSettings s;
    s.particles = particles;
    s.macCormack = macCormack;
    LiquidSurface surf;
    surf.reset(shape, init, s);
    const ScalarGrid phi0 = surf.phi();
    MacGrid base, mac;
    base.reset(shape);
    mac.reset(shape);
    fillMac(&base, levequeVelocity);
    DeformResult out;
    out.v0 = surf.volume();
    const float dt = T / float(steps);
    const auto t0 = std::chrono::steady_clock::now();
    for (int step = 0; step < steps; ++step) {
        const float t = (float(step) + 0.5f) * dt;
        scaleMac(base, std::cos(float(kPi) * t / T), &mac);
        surf.advance(mac, ScalarGrid(), dt);
        out.maxParticles = std::max(out.maxParticles, surf.particleCount());
    }
    out.ms =
        std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - t0).count();
    out.v1 = surf.volume();
    out.symDiff = symmetricDifference(surf.phi(), phi0);
    out.sphereVolume = 4.0 / 3.0 * kPi * r * r * r;
    return out;
}

// LeVeque's test (Enright 2002 sec. 5.3) at 48^3 (the sphere's radius is 7.2 cells): the default
// settings against the plain level set. (Without the MacCormack correction, settings.macCormack
// = false, the same run loses 100% plain and 12.9% with particles; at 64^3 and 192 steps the
// defaults lose 2.4% with particles and 8.4% plain.)
TEST(LiquidSurface, LevequeDeformationParticlesKeepVolume) {
    const int n = 48, steps = 144;  // CFL 2 at the field's top speed of 2 (T = 3)
    const DeformResult pls = runDeformation(n, true, true, steps);
    const DeformResult plain = runDeformation(n, false, true, steps);
    auto loss = [](const DeformResult& d) { return 1.0 - d.v1 / d.v0; };
    std::printf("LeVeque 3D deformation %d^3, %d steps over T = 3 (exact sphere %.6f m^3):\n", n,
                steps, pls.sphereVolume);
    for (const DeformResult* d : {&pls, &plain})
        std::printf(
            "  %-19s volume %.6f -> %.6f, loss %6.2f%%, symmetric difference %6.2f%% "
            "of the sphere, up to %lld particles, %.0f ms\n",
            d == &pls ? "particle level set:" : "plain level set:", d->v0, d->v1, 100 * loss(*d),
            100 * d->symDiff / d->sphereVolume, (long long)d->maxParticles, d->ms);
    EXPECT_NEAR(pls.v0, pls.sphereVolume, 0.01 * pls.sphereVolume);
    EXPECT_LT(std::abs(loss(pls)), 0.07);
    EXPECT_GT(loss(plain), 3.0 * std::abs(loss(pls)));  // plain: measurably worse
    EXPECT_LT(pls.symDiff, 0.15 * pls.sphereVolume);
    EXPECT_LT(pls.symDiff, 0.5 * plain.symDiff);
}

TEST(LiquidSurface, ZalesakRotationKeepsVolume) {
    const int n = 64, steps = 100;  // CFL 1.6 at the box's corners, 1 at the sphere's far side
    const GridShape shape{Vec3i(n), Vec3(0.0f), 1.0f / float(n)};
    const float period = 2.0f * float(kPi);  // angular speed 1 rad/s about (0.5, 0.5, z)
    MacGrid mac;
    mac.reset(shape);
    fillMac(&mac, [](const Vec3& p) { return Vec3(0.5f - p.y, p.x - 0.5f, 0.0f); });
    double loss[2], sym[2];
    for (int mode = 0; mode < 2; ++mode) {
        LiquidSurfaceSettings s;
        s.particles = mode == 0;
        LiquidSurface surf;
        surf.reset(shape, zalesakSdf, s);
        const ScalarGrid phi0 = surf.phi();
        const double v0 = surf.volume();
        for (int step = 0; step < steps; ++step) surf.advance(mac, ScalarGrid(), period / steps);
        const double v1 = surf.volume();
        const double diff = symmetricDifference(surf.phi(), phi0);
        std::printf(
            "Zalesak %d^3, one revolution in %d steps, %s: volume %.6f -> %.6f (%+.2f%%), "
            "symmetric difference %.2f%% of the volume\n",
            n, steps, s.particles ? "particles" : "plain    ", v0, v1, 100 * (v1 / v0 - 1),
            100 * diff / v0);
        loss[mode] = 1.0 - v1 / v0;
        sym[mode] = diff / v0;
    }
    EXPECT_LT(std::abs(loss[0]), 0.09);
    EXPECT_GT(loss[1], 2.0 * std::abs(loss[0]));
    EXPECT_LT(sym[0], 0.15);
    EXPECT_LT(sym[0], 0.5 * sym[1]);
}

// A level surface at rest: nothing moves, reseeding and redistancing included.
TEST(LiquidSurface, StillSurfaceStaysPut) {
    const GridShape shape{Vec3i(64, 32, 64), Vec3(0.0f), 1.0f / 32.0f};  // 2 x 1 x 2 m
    const float level = 0.5f + 0.3f / 32.0f;                             // off the cell centres
    LiquidSurface surf;
    surf.reset(
        shape, [&](const Vec3& p) { return p.y - level; }, LiquidSurfaceSettings());
    const double exact = 2.0 * 2.0 * double(level);
    const double v0 = surf.volume();
    std::printf("half-full box: volume %.6f m^3, exact %.6f (%+.4f%%), %lld particles\n", v0, exact,
                100 * (v0 / exact - 1), (long long)surf.particleCount());
    EXPECT_NEAR(v0, exact, 0.005 * exact);
    const ScalarGrid phi0 = surf.phi();
    MacGrid mac;
    mac.reset(shape);
    for (int step = 0; step < 100; ++step) surf.advance(mac, ScalarGrid(), 0.01f);
    float worst = 0.0f;
    for (int64_t c = 0; c < phi0.cellCount(); ++c)
        worst = std::max(worst, std::abs(surf.phi()[c] - phi0[c]));
    std::printf("after 100 still steps: max |phi - phi0| = %.3g m (%.3g cells), volume %+.2e%%\n",
                worst, worst / shape.spacing, 100 * (surf.volume() / v0 - 1));
    EXPECT_LT(worst, 1e-6f);
}

// A few steps of a swirl that changes the topology little, for the determinism checks.
void swirlSteps(LiquidSurface* surf, int steps, const MacGrid& mac, const ScalarGrid& solid) {
    for (int s = 0; s < steps; ++s) surf->advance(mac, solid, 0.02f);
}

struct Swirl {
    GridShape shape{Vec3i(32, 24, 32), Vec3(0.0f), 1.0f / 32.0f};
    MacGrid mac;
    ScalarGrid solid;
    Swirl() {
        mac.reset(shape);
        fillMac(&mac, [](const Vec3& p) {
            return Vec3(0.5f - p.y, p.x - 0.5f, 0.3f * std::sin(6.0f * p.x)) +
                   1.5f * levequeVelocity(p);
        });
        solid.reset(shape);
        for (int k = 0; k < shape.size.z; ++k)
            for (int j = 0; j < shape.size.y; ++j)
                for (int i = 0; i < shape.size.x; ++i)  // a pillar
                    solid.at(i, j, k) = std::hypot(shape.cellCenter(i, j, k).x - 0.7f,
                                                   shape.cellCenter(i, j, k).z - 0.5f) -
                                        0.08f;
    }
    void reset(LiquidSurface* surf) const {
        LiquidSurfaceSettings s;
        s.reseedEvery = 5;
        surf->reset(
            shape,
            [](const Vec3& p) {
                return std::min(p.y - 0.3f, sphereSdf(p, Vec3(0.4f, 0.5f, 0.5f), 0.15f));
            },
            s);
    }
};

TEST(LiquidSurface, SameBitsForOneAndTwoThreads) {
    const Swirl sw;
    const int before = threadCount();
    LiquidSurface a, b;
    setThreadCount(1);
    sw.reset(&a);
    swirlSteps(&a, 23, sw.mac, sw.solid);
    setThreadCount(2);
    sw.reset(&b);
    swirlSteps(&b, 23, sw.mac, sw.solid);
    setThreadCount(before);
    std::printf("23 swirl steps: %lld particles, volume %.6f and %.6f\n",
                (long long)a.particleCount(), a.volume(), b.volume());
    EXPECT_TRUE(sameState(a, b));
    EXPECT_EQ(a.volume(), b.volume());
}

TEST(LiquidSurface, CheckpointResumesBitwise) {
    const Swirl sw;
    LiquidSurface a, b;
    sw.reset(&a);
    swirlSteps(&a, 12, sw.mac, sw.solid);
    std::vector<uint8_t> bytes;
    a.save(&bytes);
    std::string error;
    ASSERT_TRUE(b.load(bytes.data(), bytes.size(), &error)) << error;
    EXPECT_TRUE(sameState(a, b));
    swirlSteps(&a, 11, sw.mac, sw.solid);
    swirlSteps(&b, 11, sw.mac, sw.solid);
    std::printf("checkpoint %zu bytes; resumed 11 steps: %lld particles\n", bytes.size(),
                (long long)b.particleCount());
    EXPECT_TRUE(sameState(a, b));
    // A damaged checkpoint is refused with a message.
    LiquidSurface c;
    EXPECT_FALSE(c.load(bytes.data(), bytes.size() / 2, &error));
    EXPECT_FALSE(error.empty());
}

TEST(LiquidSurface, AddAndRemoveLiquidChangeVolumeByTheShape) {
    const GridShape shape{Vec3i(64, 32, 64), Vec3(0.0f), 1.0f / 32.0f};
    LiquidSurface surf;
    surf.reset(
        shape, [](const Vec3& p) { return p.y - 0.4f; }, LiquidSurfaceSettings());
    MacGrid mac;
    mac.reset(shape);
    const double v0 = surf.volume();
    const float r = 0.2f;
    const double ball = 4.0 / 3.0 * kPi * r * r * r;
    const Vec3 above(1.0f, 0.72f, 1.0f), below(0.7f, 0.2f, 0.9f);
    surf.addLiquid([&](const Vec3& p) { return sphereSdf(p, above, r); });
    for (int s = 0; s < 25; ++s) surf.advance(mac, ScalarGrid(), 0.01f);  // a reseed included
    const double v1 = surf.volume();
    surf.removeLiquid([&](const Vec3& p) { return sphereSdf(p, below, r); }, below - (r + 0.05f),
                      below + (r + 0.05f));
    for (int s = 0; s < 25; ++s) surf.advance(mac, ScalarGrid(), 0.01f);
    const double v2 = surf.volume();
    std::printf(
        "add a ball of %.6f m^3: volume %.6f -> %.6f (%+.2f%% of the ball); remove one "
        "(a bubble): -> %.6f (%+.2f%%)\n",
        ball, v0, v1, 100 * ((v1 - v0) / ball - 1), v2, 100 * ((v1 - v2) / ball - 1));
    EXPECT_NEAR(v1 - v0, ball, 0.03 * ball);
    EXPECT_NEAR(v1 - v2, ball, 0.03 * ball);
}

// Liquid around a solid pillar at rest: the volume leaves the solid out, phi is extended into the
// solid so the surface meets the pillar across it (no dent or gap along the wall), and no
// particle sits inside the solid (as the grid of solid phi, trilinear, has it).
TEST(LiquidSurface, LiquidMeetsASolidWithoutAGap) {
    const GridShape shape{Vec3i(32), Vec3(0.0f), 1.0f / 32.0f};  // 1 m cube
    const float h = shape.spacing, level = 0.4f;
    auto pillar = [](const Vec3& p) {
        return std::max(std::abs(p.x - 0.5f) - 0.1f, std::abs(p.z - 0.5f) - 0.1f);
    };
    ScalarGrid solid(shape);
    for (int k = 0; k < 32; ++k)
        for (int j = 0; j < 32; ++j)
            for (int i = 0; i < 32; ++i) solid.at(i, j, k) = pillar(shape.cellCenter(i, j, k));
    LiquidSurface surf;
    surf.reset(
        shape, [&](const Vec3& p) { return p.y - level; }, LiquidSurfaceSettings());
    MacGrid mac;
    mac.reset(shape);
    for (int s = 0; s < 30; ++s) surf.advance(mac, solid, 0.01f);  // reseeds at 20
    const double exact = (1.0 - 0.2 * 0.2) * level;
    const double v = surf.volume();
    // Inside the pillar, one and two cells from its face: liquid below the level, air above.
    int wrong = 0, checked = 0;
    for (int k = 0; k < 32; ++k)
        for (int j = 0; j < 32; ++j)
            for (int i = 0; i < 32; ++i) {
                const float sp = solid.at(i, j, k);
                if (!(sp < 0.0f && sp > -2.0f * h)) continue;
                const float y = shape.cellCenter(i, j, k).y;
                if (std::abs(y - level) < 1.5f * h) continue;
                ++checked;
                wrong += (surf.phi().at(i, j, k) < 0.0f) != (y < level);
            }
    // The water level in the columns next to the pillar's faces (zero crossing along y).
    float worstLevel = 0.0f;
    for (int k = 0; k < 32; ++k)
        for (int i = 0; i < 32; ++i) {
            const float sp = solid.at(i, 16, k);
            if (!(sp > 0.0f && sp < h)) continue;
            for (int j = 0; j + 1 < 32; ++j) {
                const float a = surf.phi().at(i, j, k), b = surf.phi().at(i, j + 1, k);
                if ((a < 0.0f) == (b < 0.0f)) continue;
                const float y = shape.cellCenter(i, j, k).y + h * a / (a - b);
                worstLevel = std::max(worstLevel, std::abs(y - level));
            }
        }
    float deepest = 0.0f;
    const auto& parts = surf.particles();
    for (size_t p = 0; p < parts.size(); ++p)
        if (parts.sign[p] != 0) deepest = std::min(deepest, solid.sample(parts.position[p]));
    std::printf(
        "pillar in a tank: volume %.6f, exact %.6f (%+.3f%%); %d of %d solid cells near "
        "the wall on the wrong side; level next to the wall off by %.3g cells; deepest "
        "particle %.3g cells inside the solid (%lld particles)\n",
        v, exact, 100 * (v / exact - 1), wrong, checked, worstLevel / h, -deepest / h,
        (long long)surf.particleCount());
    EXPECT_NEAR(v, exact, 0.005 * exact);
    EXPECT_GT(checked, 100);
    EXPECT_EQ(wrong, 0);
    EXPECT_LT(worstLevel, 0.05f * h);
    EXPECT_GT(deepest, -0.01f * h);
}

// The optional volume correction brings a deformed shape back to a ledger's volume.
TEST(LiquidSurface, CorrectVolumeMeetsTheTarget) {
    const int n = 48;
    const GridShape shape{Vec3i(n), Vec3(0.0f), 1.0f / float(n)};
    LiquidSurface surf;
    surf.reset(shape, zalesakSdf, LiquidSurfaceSettings());
    const double v0 = surf.volume();
    MacGrid mac;
    mac.reset(shape);
    fillMac(&mac, [](const Vec3& p) { return Vec3(0.5f - p.y, p.x - 0.5f, 0.0f); });
    double worst = 0.0, shifted = 0.0;
    for (int step = 0; step < 50; ++step) {
        surf.advance(mac, ScalarGrid(), 0.05f);
        shifted += surf.correctVolume(v0);
        worst = std::max(worst, std::abs(surf.volume() / v0 - 1));
    }
    std::printf(
        "Zalesak %d^3, 50 steps with correctVolume: worst volume error %.2e, total offset "
        "%.3f cells\n",
        n, worst, shifted / shape.spacing);
    EXPECT_LT(worst, 1e-4);
}

// The live size: a half-full 64x32x64 tank sloshing; prints the cost of one advance().
TEST(LiquidSurface, LiveSizeCost) {
    const GridShape shape{Vec3i(64, 32, 64), Vec3(0.0f), 1.0f / 32.0f};
    MacGrid mac;
    mac.reset(shape);
    fillMac(&mac, [](const Vec3& p) {
        return Vec3(0.3f * std::sin(float(kPi) * p.x) * std::cos(float(kPi) * p.y),
                    -0.3f * std::cos(float(kPi) * p.x) * std::sin(float(kPi) * p.y), 0.0f);
    });
    for (int mode = 0; mode < 2; ++mode) {
        LiquidSurfaceSettings s;
        s.particles = mode == 0;
        LiquidSurface surf;
        surf.reset(
            shape, [](const Vec3& p) { return p.y - 0.5f + 0.1f * std::sin(3.0f * p.x); }, s);
        const double v0 = surf.volume();
        LiquidSurfaceStats sum;
        const int steps = 40;
        const std::clock_t cpu0 = std::clock();
        for (int step = 0; step < steps; ++step) {
            surf.advance(mac, ScalarGrid(), 0.02f);
            const LiquidSurfaceStats& st = surf.stats();
            sum.total += st.total;
            sum.advectPhi += st.advectPhi;
            sum.advectParticles += st.advectParticles;
            sum.correct += st.correct;
            sum.reinit += st.reinit;
            sum.radii += st.radii;
            sum.reseed += st.reseed;
            sum.escaped += st.escaped;
            sum.escapedAfterReinit += st.escapedAfterReinit;
            sum.seeded += st.seeded;
            sum.deleted += st.deleted;
        }
        const double cpu = double(std::clock() - cpu0) / CLOCKS_PER_SEC * 1000.0;
        std::printf(
            "64x32x64 %s, %d threads: %.2f ms per advance (phi %.2f, particles %.2f, "
            "correct %.2f, reinit %.2f, radii %.2f, reseed %.2f), %lld particles, %.1f "
            "escaped per step (%.1f after reinit), %lld seeded and %lld deleted in %d "
            "steps, volume %+.3f%%; process CPU time %.2f ms per advance\n",
            s.particles ? "particles" : "plain", threadCount(), sum.total / steps,
            sum.advectPhi / steps, sum.advectParticles / steps, sum.correct / steps,
            sum.reinit / steps, sum.radii / steps, sum.reseed / steps,
            (long long)surf.particleCount(), double(sum.escaped) / steps,
            double(sum.escapedAfterReinit) / steps, (long long)sum.seeded, (long long)sum.deleted,
            steps, 100 * (surf.volume() / v0 - 1), cpu / steps);
    }
}

}  // namespace
}  // namespace corrode
