#include <gtest/gtest.h>

#include <cmath>

#include "core/parallel.h"
#include "model/density.h"

namespace corrode {
namespace {

using ThreadGuard = ScopedThreadCount;  // restores the thread count on exit

const GridShape kShape{Vec3i(20, 24, 16), Vec3(-0.5f, -0.6f, -0.4f), 0.05f};

TEST(Density, UniformFillsEveryCell) {
    DensityDef d;
    d.base = 7800.0f;
    ScalarGrid g;
    fillDensity(d, kShape, &g);
    EXPECT_EQ(g.shape(), kShape);
    for (float v : g.data()) EXPECT_EQ(v, 7800.0f);
}

TEST(Density, LayersAlternateAlongTheAxis) {
    DensityDef d;
    d.kind = DensityKind::Layers;
    d.axis = Vec3(0.0f, 3.0f, 0.0f);  // normalised when used
    d.thickness = 0.1f;
    d.offset = 0.025f;
    d.layerValues = {1000.0f, 2500.0f, 4000.0f};
    ASSERT_EQ(validateDensity(d), "");
    ScalarGrid g;
    fillDensity(d, kShape, &g);
    for (int k = 0; k < kShape.size.z; ++k)
        for (int j = 0; j < kShape.size.y; ++j)
            for (int i = 0; i < kShape.size.x; ++i) {
                const float y = kShape.cellCenter(i, j, k).y;
                // Layer index from the definition; negative layers wrap (mod 3) too.
                const int layer = int(std::floor((y - 0.025f) / 0.1f));
                const int expect = ((layer % 3) + 3) % 3;
                EXPECT_EQ(g.at(i, j, k), d.layerValues[size_t(expect)]) << y;
            }
    // Both sides of a boundary (y = offset) differ: values[-1 mod 3] below, values[0] above.
    EXPECT_EQ(evalDensity(d, Vec3(0.0f, 0.02f, 0.0f)), 4000.0f);
    EXPECT_EQ(evalDensity(d, Vec3(0.0f, 0.03f, 0.0f)), 1000.0f);
}

TEST(Density, NoiseIsDeterministicBoundedAndSeeded) {
    ThreadGuard guard;
    DensityDef d;
    d.kind = DensityKind::Noise;
    d.base = 2000.0f;
    d.amplitude = 500.0f;
    d.featureSize = 0.2f;
    d.octaves = 3;
    d.seed = 42;
    ASSERT_EQ(validateDensity(d), "");
    ScalarGrid one, two, other;
    setThreadCount(1);
    fillDensity(d, kShape, &one);
    setThreadCount(2);
    fillDensity(d, kShape, &two);
    EXPECT_EQ(one.data(), two.data());  // bitwise: each cell depends only on its position
    d.seed = 43;
    fillDensity(d, kShape, &other);
    EXPECT_NE(one.data(), other.data());
    float lo = 1e9f, hi = -1e9f;
    for (float v : one.data()) {
        lo = std::min(lo, v);
        hi = std::max(hi, v);
    }
    // fbm is a weighted mean of octaves in [-1, 1], so rho stays in base +- amplitude.
    EXPECT_GE(lo, 1500.0f);
    EXPECT_LE(hi, 2500.0f);
    EXPECT_GT(hi - lo, 200.0f);  // and actually varies
    // Continuous: neighbouring cells 1/4 feature apart differ by much less than the range.
    EXPECT_LT(std::abs(one.at(5, 5, 5) - one.at(6, 5, 5)), 400.0f);
}

TEST(Density, VeinsLieBetweenBaseAndVeinValue) {
    DensityDef d;
    d.kind = DensityKind::Veins;
    d.base = 2600.0f;
    d.veinValue = 5000.0f;
    d.veinWidth = 0.1f;
    d.featureSize = 0.3f;
    ASSERT_EQ(validateDensity(d), "");
    ScalarGrid g;
    fillDensity(d, kShape, &g);
    int64_t vein = 0, rock = 0;
    for (float v : g.data()) {
        EXPECT_GE(v, 2600.0f);
        EXPECT_LE(v, 5000.0f);
        vein += v > 4500.0f;
        rock += v == 2600.0f;
    }
    // Thin veins: some cells, but mostly plain rock.
    EXPECT_GT(vein, 0);
    EXPECT_GT(rock, vein);
}

TEST(Density, UserFunction) {
    ScalarGrid g;
    fillDensity([](const Vec3& p) { return 1000.0f + 100.0f * p.x; }, kShape, &g);
    EXPECT_FLOAT_EQ(g.at(3, 2, 1), 1000.0f + 100.0f * kShape.cellCenter(3, 2, 1).x);
}

TEST(Density, ValidationNamesTheField) {
    DensityDef d;
    d.base = -1.0f;
    EXPECT_NE(validateDensity(d).find("base"), std::string::npos);
    d = DensityDef{};
    d.kind = DensityKind::Layers;
    d.layerValues.clear();
    EXPECT_NE(validateDensity(d).find("layerValues"), std::string::npos);
    d = DensityDef{};
    d.kind = DensityKind::Noise;
    d.amplitude = 5000.0f;  // would make density negative
    EXPECT_NE(validateDensity(d).find("amplitude"), std::string::npos);
    d = DensityDef{};
    d.kind = DensityKind::Veins;
    d.octaves = 0;
    EXPECT_NE(validateDensity(d).find("octaves"), std::string::npos);
}

}  // namespace
}  // namespace corrode
