// The sediment's flux-form transport (fluid/conservative_transport.h): no mass made or lost over
// 1000 steps of a swirling flow, none negative, no new maximum (the limiter), what leaves through
// an open face reported exactly, stranded sediment handed to the liquid, and the same result for 1
// and 2 threads.
#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <cstdio>

#include "core/parallel.h"
#include "fluid/conservative_transport.h"

namespace corrode {
namespace {

constexpr int kN = 24;
constexpr float kH = 1.0f / kN;

double total(const ScalarGrid& c) {
    double s = 0.0;
    for (float v : c.data()) s += double(v);
    return s * double(kH) * kH * kH;
}

struct Box {
    GridShape cells;
    MacGrid mac;
    ScalarGrid sediment, solidPhi, weight[3];
    std::vector<uint8_t> liquid;
    ConservativeTransportScratch scratch;
    const ScalarGrid* weights[3] = {&weight[0], &weight[1], &weight[2]};

    Box() {
        cells.size = Vec3i(kN);
        cells.spacing = kH;
        mac.reset(cells);
        sediment.reset(cells, 0.0f);
        for (int a = 0; a < 3; ++a) weight[a].reset(faceShape(cells, a), 1.0f);
        liquid.assign(size_t(cells.cellCount()), 1);
    }
    // A divergence-free swirl in the x-y plane from the stream function psi = sin(pi x) sin(pi y)
    // (u = dpsi/dy, v = -dpsi/dx at the faces: discretely divergence-free, zero on the walls).
    void swirl(float speed) {
        auto psi = [&](float x, float y) { return speed / float(kPi) * std::sin(float(kPi) * x) * std::sin(float(kPi) * y); };
        for (int k = 0; k < kN; ++k)
            for (int j = 0; j < kN; ++j)
                for (int i = 0; i <= kN; ++i)
                    mac.u.at(i, j, k) = (psi(i * kH, (j + 1) * kH) - psi(i * kH, j * kH)) / kH;
        for (int k = 0; k < kN; ++k)
            for (int j = 0; j <= kN; ++j)
                for (int i = 0; i < kN; ++i)
                    mac.v.at(i, j, k) = -(psi((i + 1) * kH, j * kH) - psi(i * kH, j * kH)) / kH;
    }
    void blob(const Vec3& centre, float radius, float value) {
        for (int k = 0; k < kN; ++k)
            for (int j = 0; j < kN; ++j)
                for (int i = 0; i < kN; ++i)
                    if (glm::length(cells.cellCenter(i, j, k) - centre) < radius) sediment.at(i, j, k) = value;
    }
    double step(const TransportBorder& border, float dt) {
        return advectConservative(mac, liquid, solidPhi, weights, border, dt, &sediment, &scratch);
    }
};

TEST(SedimentTransport, ASwirlKeepsEveryKilogramOver1000Steps) {
    Box b;
    b.swirl(1.0f);
    b.blob(Vec3(0.3f, 0.5f, 0.5f), 0.15f, 10.0f);
    const double m0 = total(b.sediment);
    const float dt = 0.8f * kH / 1.0f;  // Courant 0.8 at the fastest face
    float lo = 0.0f, hi = 0.0f;
    for (int s = 0; s < 1000; ++s) {
        EXPECT_EQ(b.step(TransportBorder{}, dt), 0.0);
        if (s % 100 == 99)
            for (float v : b.sediment.data()) {
                lo = std::min(lo, v);
                hi = std::max(hi, v);
            }
    }
    const double m1 = total(b.sediment);
    std::printf("swirl, 1000 steps at Courant 0.8: mass %.9g -> %.9g kg (rel %.2g), range [%.3g, %.4g] (start [0, 10])\n",
                m0, m1, (m1 - m0) / m0, lo, hi);
    EXPECT_LT(std::abs(m1 - m0), 1e-5 * m0) << "flux form: nothing made or lost beyond float rounding";
    EXPECT_GE(lo, 0.0f) << "the limiter keeps it non-negative";
    EXPECT_LE(hi, 10.0f * (1.0f + 1e-6f)) << "minmod: no new maximum";
}

TEST(SedimentTransport, WhatLeavesThroughAnOpenFaceIsReportedExactly) {
    Box b;
    for (float& u : b.mac.u.data()) u = 0.5f;  // a uniform stream along +x, open at x_max
    b.blob(Vec3(0.6f, 0.5f, 0.5f), 0.2f, 4.0f);
    TransportBorder border;
    border.passes[1] = true;
    border.passes[0] = true;  // the inlet lets clean liquid in
    const double m0 = total(b.sediment);
    double out = 0.0;
    const float dt = 0.02f;
    for (int s = 0; s < 60; ++s) out += b.step(border, dt);
    const double m1 = total(b.sediment);
    std::printf("open face: mass %.9g -> %.9g kg, reported out %.9g kg, residual %.3g kg\n", m0, m1, out,
                m0 - m1 - out);
    EXPECT_GT(out, 0.3 * m0) << "much of the blob should have left in 1.2 s";
    EXPECT_LT(std::abs(m0 - m1 - out), 1e-5 * m0);
}

TEST(SedimentTransport, StrandedSedimentGoesToTheLiquidAndThreadsAgree) {
    Box b;
    // Liquid below y = 0.5; sediment left in the air above it (the liquid moved away).
    for (int k = 0; k < kN; ++k)
        for (int j = 0; j < kN; ++j)
            for (int i = 0; i < kN; ++i) b.liquid[size_t(b.sediment.index(i, j, k))] = j < kN / 2 ? 1 : 0;
    b.sediment.at(5, kN / 2, 5) = 8.0f;       // next to the liquid: handed down
    b.sediment.at(5, kN - 2, 5) = 3.0f;       // far from it: kept
    const double m0 = total(b.sediment);
    b.step(TransportBorder{}, 0.01f);
    EXPECT_EQ(b.sediment.at(5, kN / 2, 5), 0.0f);
    EXPECT_FLOAT_EQ(b.sediment.at(5, kN / 2 - 1, 5), 8.0f);
    EXPECT_EQ(b.sediment.at(5, kN - 2, 5), 3.0f);
    EXPECT_NEAR(total(b.sediment), m0, 1e-6 * m0);

    const int threads = threadCount();
    std::vector<float> out[2];
    for (int n = 1; n <= 2; ++n) {
        setThreadCount(n);
        Box t;
        t.swirl(1.0f);
        t.blob(Vec3(0.3f, 0.5f, 0.5f), 0.15f, 10.0f);
        for (int s = 0; s < 50; ++s) t.step(TransportBorder{}, 0.8f * kH);
        out[n - 1] = t.sediment.data();
    }
    setThreadCount(threads);
    EXPECT_TRUE(out[0] == out[1]) << "1 and 2 threads differ";
}

}  // namespace
}  // namespace corrode
