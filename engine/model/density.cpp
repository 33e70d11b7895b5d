#include "model/density.h"

#include <algorithm>
#include <cmath>
#include <sstream>

#include "core/parallel.h"

namespace corrode {
namespace {

// Integer hash (a murmur3-style finaliser over the lattice coordinates and seed): portable and
// independent of evaluation order.
uint32_t hash3(int32_t x, int32_t y, int32_t z, uint32_t seed) {
    uint32_t h = seed * 0x9E3779B1u;
    auto mix = [&](uint32_t v) {
        v *= 0xCC9E2D51u;
        v = (v << 15) | (v >> 17);
        v *= 0x1B873593u;
        h ^= v;
        h = (h << 13) | (h >> 19);
        h = h * 5u + 0xE6546B64u;
    };
    mix(uint32_t(x));
    mix(uint32_t(y));
    mix(uint32_t(z));
    h ^= h >> 16;
    h *= 0x85EBCA6Bu;
    h ^= h >> 13;
    h *= 0xC2B2AE35u;
    h ^= h >> 16;
    return h;
}

// Lattice value in [-1, 1].
float lattice(int32_t x, int32_t y, int32_t z, uint32_t seed) {
    return float(hash3(x, y, z, seed) >> 8) * (2.0f / 16777215.0f) - 1.0f;
}

float noiseOctave(const Vec3& p, uint32_t seed) {
    const Vec3 f = glm::floor(p);
    const int32_t x = int32_t(f.x), y = int32_t(f.y), z = int32_t(f.z);
    Vec3 t = p - f;
    t = t * t * (3.0f - 2.0f * t);  // smoothstep weights: C1 across lattice cells
    auto lerp = [](float a, float b, float s) { return a + (b - a) * s; };
    const float c00 = lerp(lattice(x, y, z, seed), lattice(x + 1, y, z, seed), t.x);
    const float c10 = lerp(lattice(x, y + 1, z, seed), lattice(x + 1, y + 1, z, seed), t.x);
    const float c01 = lerp(lattice(x, y, z + 1, seed), lattice(x + 1, y, z + 1, seed), t.x);
    const float c11 = lerp(lattice(x, y + 1, z + 1, seed), lattice(x + 1, y + 1, z + 1, seed), t.x);
    return lerp(lerp(c00, c10, t.y), lerp(c01, c11, t.y), t.z);
}

void fillGrid(const GridShape& shape, ScalarGrid* out,
              const std::function<float(const Vec3&)>& fn) {
    out->reset(shape, 0.0f);
    parallelFor(0, shape.size.z, 1, [&](int64_t k0, int64_t k1) {
        for (int k = int(k0); k < int(k1); ++k)
            for (int j = 0; j < shape.size.y; ++j)
                for (int i = 0; i < shape.size.x; ++i)
                    out->at(i, j, k) = fn(shape.cellCenter(i, j, k));
    });
}

}  // namespace

float valueNoise(const Vec3& p, int octaves, uint32_t seed) {
    float sum = 0.0f, amp = 1.0f, norm = 0.0f;
    Vec3 q = p;
    for (int o = 0; o < octaves; ++o) {
        sum += amp * noiseOctave(q, seed + uint32_t(o) * 0x68E31DA4u);
        norm += amp;
        amp *= 0.5f;
        q *= 2.0f;
    }
    return norm > 0.0f ? sum / norm : 0.0f;
}

std::string validateDensity(const DensityDef& d) {
    std::ostringstream e;
    auto positive = [&](float v, const char* field) {
        if (e.tellp() == 0 && !(std::isfinite(v) && v > 0.0f))
            e << "density " << field << " must be a positive finite number (got " << v << ")";
    };
    positive(d.base, "base");
    switch (d.kind) {
        case DensityKind::Uniform: break;
        case DensityKind::Layers:
            positive(d.thickness, "thickness");
            if (e.tellp() == 0 && !(glm::length(d.axis) > 0.0f && std::isfinite(glm::length(d.axis))))
                e << "density axis must be a non-zero vector";
            if (e.tellp() == 0 && !std::isfinite(d.offset)) e << "density offset must be finite";
            if (e.tellp() == 0 && d.layerValues.empty()) e << "density layerValues needs at least one value";
            for (float v : d.layerValues) positive(v, "layerValues entry");
            break;
        case DensityKind::Noise:
        case DensityKind::Veins:
            positive(d.featureSize, "featureSize");
            if (e.tellp() == 0 && (d.octaves < 1 || d.octaves > 8))
                e << "density octaves must be in 1..8 (got " << d.octaves << ")";
            if (d.kind == DensityKind::Noise) {
                if (e.tellp() == 0 && !(std::isfinite(d.amplitude) && std::abs(d.amplitude) < d.base))
                    e << "density amplitude must be finite and below base so density stays positive";
            } else {
                positive(d.veinValue, "veinValue");
                if (e.tellp() == 0 && !(d.veinWidth > 0.0f && d.veinWidth <= 1.0f))
                    e << "density veinWidth must be in (0, 1] (got " << d.veinWidth << ")";
            }
            break;
        default: e << "unknown density kind " << int(d.kind); break;
    }
    return e.str();
}

float evalDensity(const DensityDef& d, const Vec3& p) {
    switch (d.kind) {
        case DensityKind::Uniform: return d.base;
        case DensityKind::Layers: {
            const Vec3 axis = glm::normalize(d.axis);
            const float s = (glm::dot(p, axis) - d.offset) / d.thickness;
            const int64_t layer = int64_t(std::floor(s));
            const int64_t n = int64_t(d.layerValues.size());
            return d.layerValues[size_t(((layer % n) + n) % n)];
        }
        case DensityKind::Noise:
            return d.base + d.amplitude * valueNoise(p / d.featureSize, d.octaves, d.seed);
        case DensityKind::Veins: {
            const float a = std::abs(valueNoise(p / d.featureSize, d.octaves, d.seed));
            const float t = std::clamp(a / d.veinWidth, 0.0f, 1.0f);
            const float v = 1.0f - t * t * (3.0f - 2.0f * t);
            return d.base + (d.veinValue - d.base) * v;
        }
    }
    return d.base;
}

void fillDensity(const DensityDef& def, const GridShape& shape, ScalarGrid* out) {
    fillGrid(shape, out, [&](const Vec3& p) { return evalDensity(def, p); });
}

void fillDensity(const std::function<float(const Vec3&)>& fn, const GridShape& shape,
                 ScalarGrid* out) {
    fillGrid(shape, out, fn);
}

}  // namespace corrode
