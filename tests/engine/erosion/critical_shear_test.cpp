// The critical shear stress map (erosion/critical_shear.h): background fields as the density
// definitions build them, shape regions overriding them in order, the clamp, and validation.

#include "erosion/critical_shear.h"

#include <gtest/gtest.h>

#include <cmath>
#include <cstdio>

namespace corrode {
namespace {

TEST(CriticalShear, FieldAndRegions) {
    const GridShape shape{Vec3i(16), Vec3(0.0f), 0.01f};
    CriticalShearDef def;
    // Layers along y: 1 Pa below y = 0.05, 4 Pa above (period 0.1 m).
    def.field.kind = DensityKind::Layers;
    def.field.axis = Vec3(0.0f, 1.0f, 0.0f);
    def.field.thickness = 0.05f;
    def.field.layerValues = {1.0f, 4.0f};
    CriticalShearRegion a, b;
    a.shape = sphere(0.04f);  // around the origin corner
    a.value = 100.0f;
    b.shape = translate(sphere(0.02f), Vec3(0.0f, 0.0f, 0.0f));  // later region wins inside it
    b.value = 7.0f;
    def.regions = {a, b};
    ASSERT_EQ(validateCriticalShear(def), "");
    ScalarGrid map;
    buildCriticalShearMap(def, shape, &map);
    ASSERT_EQ(map.shape(), shape);
    for (int k = 0; k < 16; ++k)
        for (int j = 0; j < 16; ++j)
            for (int i = 0; i < 16; ++i) {
                const Vec3 p = shape.cellCenter(i, j, k);
                const float r = glm::length(p);
                float expected = int(std::floor(p.y / 0.05f)) % 2 == 0 ? 1.0f : 4.0f;
                if (r < 0.04f) expected = 100.0f;
                if (r < 0.02f) expected = 7.0f;
                EXPECT_EQ(map.at(i, j, k), expected) << i << " " << j << " " << k;
            }
    EXPECT_EQ(evalCriticalShear(def, Vec3(0.1f, 0.01f, 0.1f)), 1.0f);
    // Noise may dip below zero: clamped to 0.
    CriticalShearDef noisy;
    noisy.field.kind = DensityKind::Noise;
    noisy.field.base = 0.5f;
    noisy.field.amplitude = 5.0f;
    ASSERT_EQ(validateCriticalShear(noisy), "");
    buildCriticalShearMap(noisy, shape, &map);
    float lo = 1e30f, hi = -1e30f;
    for (float v : map.data()) {
        lo = std::min(lo, v);
        hi = std::max(hi, v);
    }
    std::printf("noise tau_c map: min %.3f Pa (clamped at 0), max %.3f Pa\n", lo, hi);
    EXPECT_EQ(lo, 0.0f);
    EXPECT_GT(hi, 0.5f);
}

TEST(CriticalShear, BadValuesNameTheirPath) {
    auto expectPath = [](const CriticalShearDef& def, const std::string& path) {
        const std::string msg = validateCriticalShear(def);
        std::printf("  %-22s -> \"%s\"\n", path.c_str(), msg.c_str());
        EXPECT_EQ(msg.rfind(path, 0), 0u) << msg;
    };
    EXPECT_EQ(validateCriticalShear(CriticalShearDef{}), "");
    {
        CriticalShearDef d;
        d.field.base = -1.0f;
        expectPath(d, "field.base");
    }
    {
        CriticalShearDef d;
        d.field.kind = DensityKind::Layers;
        d.field.layerValues = {1.0f, -2.0f};
        expectPath(d, "field.layerValues[1]");
    }
    {
        CriticalShearDef d;
        d.field.kind = DensityKind::Layers;
        d.field.thickness = 0.0f;
        expectPath(d, "field.thickness");
    }
    {
        CriticalShearDef d;
        d.field.kind = DensityKind::Veins;
        d.field.veinWidth = 2.0f;
        expectPath(d, "field.veinWidth");
    }
    {
        CriticalShearDef d;
        d.field.kind = DensityKind::Noise;
        d.field.octaves = 0;
        expectPath(d, "field.octaves");
    }
    {
        CriticalShearDef d;
        CriticalShearRegion r;
        r.shape = sphere(0.1f);
        r.value = -3.0f;
        d.regions = {r, r};
        d.regions[0].value = 1.0f;
        expectPath(d, "regions[1].value");
    }
    {
        CriticalShearDef d;
        d.regions.resize(1);  // no shape
        expectPath(d, "regions[0].shape");
    }
}

}  // namespace
}  // namespace corrode
