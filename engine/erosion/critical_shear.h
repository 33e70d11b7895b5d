#pragma once
// The critical shear stress map of a solid (Wojtan et al. 2007, section 5.1, figure 4): tau_c of
// eq 8 per level-set cell (Pa), co-located with the level set and its density grid, so a scene
// can protect a beach and let the castle on it wash away. Built like the density fields
// (model/density.h: uniform, layers, noise, veins; the same DensityDef and evaluation, its values
// read as Pa), then overridden by regions given by shapes: inside a region's shape (its Sdf < 0,
// model/sdf.h, in the solid's local frame) tau_c is the region's value. Regions apply in order;
// a later one wins where they overlap.
//
// CriticalShearDef is plain data for the scene files. JSON fields (proposed, in the style of the
// density definitions; all values in Pa and m, the solid's local frame):
//   "criticalShear": {
//     "field":   { the DensityDef fields: "kind": "uniform" | "layers" | "noise" | "veins",
//                  "base" (Pa, >= 0), "axis", "thickness", "offset", "layerValues" (Pa, >= 0),
//                  "featureSize", "octaves", "seed", "amplitude" (Pa), "veinValue" (Pa, >= 0),
//                  "veinWidth" },
//     "regions": [ { "shape": an SDF node array as for solids, "value": Pa >= 0 }, ... ]
//   }
// A noise field may dip below 0 where amplitude > base: buildCriticalShearMap clamps the values
// to >= 0 (a documented clamp, not an error).

#include <string>
#include <vector>

#include "grid/grid3.h"
#include "model/density.h"
#include "model/sdf.h"

namespace corrode {

struct CriticalShearRegion {
    Sdf shape;           // local frame (m); inside (eval < 0) the region's value holds
    float value = 1e6f;  // Pa, >= 0: tau_c inside (the default protects: no flow reaches it)
};

struct CriticalShearDef {
    // The background field, a DensityDef whose values are Pa. Default: a uniform 2 Pa (the
    // ErosionMaterial default).
    DensityDef field = uniformCriticalShear(2.0f);
    std::vector<CriticalShearRegion> regions;

    static DensityDef uniformCriticalShear(float pascals) {
        DensityDef d;
        d.kind = DensityKind::Uniform;
        d.base = pascals;
        return d;
    }
};

// Empty string when usable; otherwise a message that names the field by its JSON path below
// "criticalShear" ("field.base", "field.layerValues[1]", "regions[0].value", ...).
std::string validateCriticalShear(const CriticalShearDef& def);

// tau_c (Pa) at a local position for a valid definition (>= 0).
float evalCriticalShear(const CriticalShearDef& def, const Vec3& local);

// Resets *out to `shape` (the level set's) and fills every cell with evalCriticalShear at its
// centre (parallel, deterministic).
void buildCriticalShearMap(const CriticalShearDef& def, const GridShape& shape, ScalarGrid* out);

}  // namespace corrode
