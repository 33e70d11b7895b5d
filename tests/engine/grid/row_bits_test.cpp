#include <gtest/gtest.h>

#include <cmath>
#include <cstdint>
#include <cstring>
#include <limits>
#include <random>

#include "grid/row_bits.h"

namespace corrode {
namespace {

// The plain loops the SSE2 row masks must match, bit for bit.
uint32_t plainInside(const float* c) {
    uint32_t bits = 0;
    for (int x = 0; x < kBrickSize; ++x) bits |= uint32_t(c[x] < 0.0f) << x;
    return bits;
}
uint32_t plainDiffer(const float* a, const float* b) {
    uint32_t bits = 0;
    for (int x = 0; x < kBrickSize; ++x) {
        uint32_t u, v;
        std::memcpy(&u, a + x, sizeof(u));
        std::memcpy(&v, b + x, sizeof(v));
        bits |= uint32_t(u != v) << x;
    }
    return bits;
}

TEST(RowBits, DifferAndInsideMatchThePlainLoops) {
    // Random rows with special values: +0 and -0 (equal floats, different bits), NaN (never
    // equal as a float, equal bits to itself), infinities, and values equal in both rows.
    const float special[] = {0.0f, -0.0f, std::numeric_limits<float>::quiet_NaN(),
                             std::numeric_limits<float>::infinity(), -1.0f, 1.0f, 1e-38f};
    std::mt19937 rng(7);
    std::uniform_int_distribution<int> pick(0, 9);
    std::uniform_real_distribution<float> value(-2.0f, 2.0f);
    int differing = 0;
    for (int t = 0; t < 2000; ++t) {
        float a[kBrickSize], b[kBrickSize];
        for (int x = 0; x < kBrickSize; ++x) {
            const int p = pick(rng);
            a[x] = p < 7 ? special[p] : value(rng);
            const int q = pick(rng);
            b[x] = q < 3 ? a[x] : (q < 7 ? special[q] : value(rng));
        }
        ASSERT_EQ(differBits8(a, b), plainDiffer(a, b)) << "row " << t;
        ASSERT_EQ(insideBits8(a), plainInside(a)) << "row " << t;
        differing += differBits8(a, b) != 0;
    }
    EXPECT_GT(differing, 1000);
    const float pz[kBrickSize] = {0.0f}, nz[kBrickSize] = {-0.0f, -0.0f, -0.0f, -0.0f, -0.0f, -0.0f, -0.0f, -0.0f};
    EXPECT_EQ(differBits8(pz, nz), 0xFFu);  // bit patterns, not float equality
    EXPECT_EQ(differBits8(pz, pz), 0u);
}

}  // namespace
}  // namespace corrode
