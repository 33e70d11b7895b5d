#pragma once
// Helpers shared by the chemistry tests: level sets from analytic SDF lambdas, sub-cell mass.

#include <algorithm>
#include <cmath>
#include <cstring>

#include "chem/chemistry.h"
#include "core/parallel.h"
#include "levelset/level_set.h"

namespace corrode {
namespace chemtest {

// Restores the thread count when a test changes it.
using ThreadGuard = ScopedThreadCount;  // restores the thread count on exit

inline GridShape cube(int n, float h) { return GridShape{Vec3i(n), Vec3(0.0f), h}; }

// phi = clamp(sdf(cell centre), -w, w), Active bricks updated.
template <class Sdf>
LevelSet makeLevelSet(const GridShape& shape, const Sdf& sdf, float band = 4.0f) {
    LevelSet ls(shape, band);
    const float w = ls.bandWidth();
    for (int k = 0; k < shape.size.z; ++k)
        for (int j = 0; j < shape.size.y; ++j)
            for (int i = 0; i < shape.size.x; ++i)
                ls.phi.at(i, j, k) = std::clamp(sdf(shape.cellCenter(i, j, k)), -w, w);
    ls.updateActiveBricks();
    return ls;
}

inline LevelSet makeSphere(int n, float h, float radius, float band = 4.0f) {
    const Vec3 c = Vec3(float(n) * h * 0.5f);
    return makeLevelSet(cube(n, h), [&](const Vec3& p) { return glm::length(p - c) - radius; },
                        band);
}

// Slab: an exact box SDF, solid for x, z in [4.5 h, (n - 4.5) h] and y in [4.5 h, top], so the
// grid border is outside.
inline LevelSet makeSlab(int n, float h, float top, float band = 4.0f) {
    const float lo = 4.5f * h, hi = float(n) * h - 4.5f * h;
    const Vec3 centre(0.5f * (lo + hi), 0.5f * (lo + top), 0.5f * (lo + hi));
    const Vec3 half(0.5f * (hi - lo), 0.5f * (top - lo), 0.5f * (hi - lo));
    return makeLevelSet(cube(n, h),
                        [&](const Vec3& p) {
                            const Vec3 q = glm::abs(p - centre) - half;
                            const float outside = glm::length(glm::max(q, Vec3(0.0f)));
                            return outside + std::min(std::max(q.x, std::max(q.y, q.z)), 0.0f);
                        },
                        band);
}

// Sub-cell mass (kg) of a solid: sum rho * H(-phi) * h^3 (same weights as body/measures.h).
inline double subCellMass(const LevelSet& ls, const ScalarGrid& density) {
    const float h = ls.spacing();
    double m = 0.0;
    for (int64_t c = 0; c < ls.phi.cellCount(); ++c)
        m += double(subCellOccupancy(ls.phi[c], h)) * double(density[c]);
    return m * double(h) * h * h;
}

inline double subCellVolume(const LevelSet& ls) {
    const float h = ls.spacing();
    double v = 0.0;
    for (int64_t c = 0; c < ls.phi.cellCount(); ++c) v += double(subCellOccupancy(ls.phi[c], h));
    return v * double(h) * h * h;
}

// Fills the acid film of `ls` with a uniform concentration (mol/m^3); other cells zero.
inline void fillFilm(const LevelSet& ls, float concentration, ScalarGrid* acid) {
    const float h = ls.spacing();
    for (int64_t c = 0; c < ls.phi.cellCount(); ++c)
        (*acid)[c] = isAcidShell(ls.phi[c], h) ? concentration : 0.0f;
}

inline bool bitwiseEqual(const ScalarGrid& a, const ScalarGrid& b) {
    return a.shape() == b.shape() &&
           std::memcmp(a.data().data(), b.data().data(), a.data().size() * sizeof(float)) == 0;
}

}  // namespace chemtest
}  // namespace corrode
