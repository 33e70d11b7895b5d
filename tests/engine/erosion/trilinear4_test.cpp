// Trilinear4 (erosion/trilinear4.h): each lane gives the bits of the scalar reference
// trilinearScalar, on four grids of different shapes (a MAC-like staggering), at points inside,
// on cell centres and faces, near and far outside the grids, at signed zeros and halves.

#include "erosion/trilinear4.h"

#include <gtest/gtest.h>

#include <cmath>
#include <cstdint>
#include <cstdio>
#include <cstring>
#include <random>

namespace corrode {
namespace {

uint32_t bitsOf(float v) {
    uint32_t b;
    std::memcpy(&b, &v, sizeof(b));
    return b;
}

TEST(Trilinear4Test, EveryLaneMatchesTheScalarReferenceBitwise) {
    const float h = 0.05f;
    const Vec3 o(-0.3f, 0.0f, 0.1f);
    ScalarGrid g[4];
    g[0].reset(GridShape{Vec3i(9, 7, 6), o, h}, 0.0f);                                      // phi
    g[1].reset(GridShape{Vec3i(10, 7, 6), o - Vec3(0.5f * h, 0.0f, 0.0f), h}, 0.0f);        // u
    g[2].reset(GridShape{Vec3i(9, 8, 6), o - Vec3(0.0f, 0.5f * h, 0.0f), h}, 0.0f);         // v
    g[3].reset(GridShape{Vec3i(9, 7, 7), o - Vec3(0.0f, 0.0f, 0.5f * h), h}, 0.0f);         // w
    std::mt19937 rng(25);
    std::uniform_real_distribution<float> val(-2.0f, 2.0f);
    for (auto& grid : g)
        for (float& v : grid.data()) v = val(rng);
    g[0].data()[3] = -0.0f;
    const ScalarGrid* lanes[4] = {&g[0], &g[1], &g[2], &g[3]};
    const Trilinear4 t4(lanes);
    std::vector<Vec3> points;
    std::uniform_real_distribution<float> in(-0.5f, 0.7f), far(-1e9f, 1e9f);
    for (int n = 0; n < 20000; ++n) points.push_back(Vec3(in(rng), in(rng), in(rng)));
    for (int n = 0; n < 200; ++n) points.push_back(Vec3(far(rng), in(rng), far(rng)));
    for (int i = -2; i < 12; ++i)  // cell centres and faces of every grid, signed zeros
        for (float d : {0.0f, 0.5f, -0.5f})
            points.push_back(o + Vec3((float(i) + d) * h, (float(i) + 0.5f) * h, -0.0f));
    points.push_back(Vec3(-0.0f, 0.0f, -0.0f));
    points.push_back(Vec3(1e30f, -1e30f, 0.2f));
    points.push_back(Vec3(INFINITY, -INFINITY, 0.2f));
    points.push_back(Vec3(NAN, 0.1f, 0.2f));
    int mismatches = 0;
    for (const Vec3& p : points) {
        const tri4::F4 r = t4.sample(p);
        for (int l = 0; l < 4; ++l) {
            const float ref = trilinearScalar(g[l], p);
            const bool same = bitsOf(r[l]) == bitsOf(ref) || (std::isnan(r[l]) && std::isnan(ref));
            if (!same && mismatches++ < 5)
                std::printf("  mismatch lane %d at (%g, %g, %g): %a vs %a\n", l, p.x, p.y, p.z, r[l],
                            ref);
        }
    }
    std::printf("  %zu points x 4 lanes: %d mismatches (want 0)\n", points.size(), mismatches);
    EXPECT_EQ(mismatches, 0);
}

TEST(Trilinear4Test, FloorMatchesStdFloorBitwise) {
    const float xs[] = {-0.0f, 0.0f, 0.5f, -0.5f, 1.0f, -1.0f, 0.999999f, -0.999999f, 8388607.5f,
                        -8388607.5f, 8388608.0f, -8388609.0f, 1e20f, -1e20f, 1e-40f, -1e-40f,
                        INFINITY, -INFINITY, 123.25f, -123.25f};
    int mismatches = 0;
    for (float x : xs) {
        const tri4::F4 f = tri4::floor4(tri4::F4{x, -x, x * 0.5f, x * 3.0f});
        const float ref[4] = {std::floor(x), std::floor(-x), std::floor(x * 0.5f),
                              std::floor(x * 3.0f)};
        for (int l = 0; l < 4; ++l)
            if (bitsOf(f[l]) != bitsOf(ref[l])) {
                ++mismatches;
                std::printf("  floor4 lane %d of %a: %a vs %a\n", l, x, f[l], ref[l]);
            }
    }
    std::printf("  floor4: %d mismatches (want 0)\n", mismatches);
    EXPECT_EQ(mismatches, 0);
}

}  // namespace
}  // namespace corrode

namespace corrode {
namespace {

TEST(Trilinear4Test, MaxAbsMatchesTheScalarLoop) {
    std::mt19937 rng(7);
    std::uniform_real_distribution<float> val(-3.0f, 3.0f);
    int mismatches = 0;
    for (size_t n : {size_t(0), size_t(1), size_t(3), size_t(4), size_t(7), size_t(1001)}) {
        for (int withNan = 0; withNan < 2; ++withNan) {
            std::vector<float> v(n);
            for (float& x : v) x = val(rng);
            if (withNan && n > 2) v[n / 2] = NAN, v[0] = -NAN, v[n - 1] = -0.0f;
            float ref = 0.0f;
            for (float u : v) ref = std::max(ref, std::abs(u));
            const float got = tri4::maxAbs(v);
            if (bitsOf(got) != bitsOf(ref)) {
                ++mismatches;
                std::printf("  maxAbs of %zu values (NaN %d): %a vs %a\n", n, withNan, got, ref);
            }
        }
    }
    std::printf("  maxAbs: %d mismatches (want 0)\n", mismatches);
    EXPECT_EQ(mismatches, 0);
}

}  // namespace
}  // namespace corrode
