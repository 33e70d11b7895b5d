#pragma once
// Co-located density fields (paper 4.1): one density value (kg/m^3) per level-set cell, on the
// same GridShape, so inhomogeneous solids have the right mass, centre of mass and inertia
// (body/measures.h) and density-dependent reactions. Values are filled on every cell of the
// grid, inside and outside; measures read only the inside.
//
// DensityDef is plain data so a scene file can describe it; fillDensity turns it into a grid.

#include <cstdint>
#include <functional>
#include <string>
#include <vector>

#include "core/math.h"
#include "grid/grid3.h"

namespace corrode {

enum class DensityKind : uint8_t {
    Uniform,  // rho = base everywhere
    Layers,   // strata along `axis`: layer n = floor((dot(p, axis) - offset) / thickness) takes
              // layerValues[n mod size]; the pattern repeats every thickness * size metres
    Noise,    // rho = base + amplitude * fbm(p / featureSize), fbm in about [-1, 1]
    Veins,    // rho = base + (veinValue - base) * v, v = 1 - smoothstep(0, veinWidth, |fbm|):
              // thin sheets of a second material where the noise crosses zero
};

struct DensityDef {
    DensityKind kind = DensityKind::Uniform;
    float base = 1000.0f;                  // kg/m^3, > 0; background density
    // Layers
    Vec3 axis{0.0f, 1.0f, 0.0f};           // layer normal, normalised when used (non-zero)
    float thickness = 0.05f;               // m, > 0; one layer
    float offset = 0.0f;                   // m; position of a layer boundary along the axis
    std::vector<float> layerValues{1000.0f, 2000.0f};  // kg/m^3, each > 0, at least one
    // Noise and veins
    float featureSize = 0.1f;              // m, > 0; lattice spacing of the first octave
    int octaves = 3;                       // 1..8; each halves the size and the amplitude
    uint32_t seed = 1;                     // same seed, same field (any platform, any threads)
    float amplitude = 200.0f;              // kg/m^3 (Noise); keep below base so rho > 0
    float veinValue = 3000.0f;             // kg/m^3 (Veins), > 0
    float veinWidth = 0.08f;               // fbm units, (0, 1]; larger gives thicker veins
};

// Empty string when the definition is usable; otherwise what is wrong (field and expectation).
std::string validateDensity(const DensityDef& def);

// Density at a local position (m) for a valid definition.
float evalDensity(const DensityDef& def, const Vec3& p);

// Resets *out to `shape` and fills each cell with evalDensity at its centre (parallel over z).
void fillDensity(const DensityDef& def, const GridShape& shape, ScalarGrid* out);
// Same, from a user function of the local cell-centre position. `fn` is called concurrently
// from several threads and must be thread-safe and deterministic.
void fillDensity(const std::function<float(const Vec3&)>& fn, const GridShape& shape,
                 ScalarGrid* out);

// Fractal value noise in about [-1, 1]: `octaves` of trilinear-interpolated (smoothstep) hashed
// lattice values, deterministic in (p, seed). Exposed for tests and other procedural fields.
float valueNoise(const Vec3& p, int octaves, uint32_t seed);

}  // namespace corrode
