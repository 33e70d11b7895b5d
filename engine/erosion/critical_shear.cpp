#include "erosion/critical_shear.h"

#include <algorithm>
#include <cmath>
#include <sstream>

namespace corrode {

std::string validateCriticalShear(const CriticalShearDef& def) {
    std::ostringstream e;
    auto ok = [&] { return e.tellp() == 0; };
    auto nonNegative = [&](float v, const std::string& field) {
        if (ok() && !(std::isfinite(v) && v >= 0.0f))
            e << field << " must be a finite number >= 0 Pa (got " << v << ")";
    };
    auto positive = [&](float v, const char* field, const char* unit) {
        if (ok() && !(std::isfinite(v) && v > 0.0f))
            e << field << " must be a positive finite number" << unit << " (got " << v << ")";
    };
    const DensityDef& f = def.field;
    nonNegative(f.base, "field.base");
    switch (f.kind) {
        case DensityKind::Uniform: break;
        case DensityKind::Layers:
            positive(f.thickness, "field.thickness", " (m)");
            if (ok() && !(glm::length(f.axis) > 0.0f && std::isfinite(glm::length(f.axis))))
                e << "field.axis must be a non-zero vector";
            if (ok() && !std::isfinite(f.offset)) e << "field.offset must be finite";
            if (ok() && f.layerValues.empty()) e << "field.layerValues needs at least one value";
            for (size_t i = 0; i < f.layerValues.size(); ++i)
                nonNegative(f.layerValues[i], "field.layerValues[" + std::to_string(i) + "]");
            break;
        case DensityKind::Noise:
        case DensityKind::Veins:
            positive(f.featureSize, "field.featureSize", " (m)");
            if (ok() && (f.octaves < 1 || f.octaves > 8))
                e << "field.octaves must be in 1..8 (got " << f.octaves << ")";
            if (f.kind == DensityKind::Noise) {
                if (ok() && !std::isfinite(f.amplitude))
                    e << "field.amplitude must be finite (got " << f.amplitude << ")";
            } else {
                nonNegative(f.veinValue, "field.veinValue");
                if (ok() && !(f.veinWidth > 0.0f && f.veinWidth <= 1.0f))
                    e << "field.veinWidth must be in (0, 1] (got " << f.veinWidth << ")";
            }
            break;
        default: e << "field.kind is unknown (" << int(f.kind) << ")"; break;
    }
    for (size_t i = 0; i < def.regions.size() && ok(); ++i) {
        const std::string at = "regions[" + std::to_string(i) + "]";
        if (def.regions[i].shape.empty()) e << at << ".shape must not be empty";
        nonNegative(def.regions[i].value, at + ".value");
    }
    return e.str();
}

float evalCriticalShear(const CriticalShearDef& def, const Vec3& p) {
    float tau = std::max(evalDensity(def.field, p), 0.0f);  // clamp: noise may dip below 0
    for (const CriticalShearRegion& r : def.regions)
        if (r.shape.eval(p) < 0.0f) tau = r.value;
    return tau;
}

void buildCriticalShearMap(const CriticalShearDef& def, const GridShape& shape, ScalarGrid* out) {
    fillDensity([&](const Vec3& p) { return evalCriticalShear(def, p); }, shape, out);
}

}  // namespace corrode
