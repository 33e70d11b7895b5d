#include "chem/acid_sources.h"

#include <algorithm>
#include <cmath>

#include "core/assert.h"

namespace corrode {

std::string validateAcidSources(const AcidSources& sources) {
    for (size_t i = 0; i < sources.baths.size(); ++i) {
        const AcidBath& b = sources.baths[i];
        const std::string who = "bath " + std::to_string(i) + ": ";
        if (!std::isfinite(b.level)) return who + "level must be finite";
        if (!(b.concentration > 0.0f && b.concentration <= 2e4f)) return who + "concentration must be in (0, 2e4] mol/m^3";
        if (!(b.temperature >= 1.0f && b.temperature <= 1e4f)) return who + "temperature must be in [1, 1e4] K";
    }
    for (size_t i = 0; i < sources.pours.size(); ++i) {
        const AcidPour& p = sources.pours[i];
        const std::string who = "pour " + std::to_string(i) + ": ";
        if (!std::isfinite(p.position.x + p.position.y + p.position.z)) return who + "position must be finite";
        if (!(std::abs(glm::length(p.direction) - 1.0f) < 1e-3f)) return who + "direction must be a unit vector";
        if (!(p.radius > 0.0f && p.radius <= 10.0f)) return who + "radius must be in (0, 10] m";
        if (!(p.rate > 0.0f && p.rate <= 1e6f)) return who + "rate must be in (0, 1e6] mol/s";
        if (!(p.start >= 0.0 && p.end > p.start)) return who + "needs 0 <= start < end (s)";
    }
    return {};
}

double pourMoles(const AcidPour& pour, double t0, double dt) {
    const double lo = std::max(t0, pour.start), hi = std::min(t0 + dt, pour.end);
    return hi > lo ? double(pour.rate) * (hi - lo) : 0.0;
}

double holdBath(const AcidBath& bath, const Transform& pose, const LevelSet& ls, float filmThickness,
                ChemGrids* chem, ChemLedger* ledger) {
    CORRODE_ASSERT(chem->acid.shape() == ls.shape(), "acid grid must match the level set");
    CORRODE_ASSERT(chem->temperature.shape() == ls.shape(), "temperature grid must match the level set");
    CORRODE_ASSERT(filmThickness > 0.0f, "the bath's film thickness must be > 0");
    const GridShape& shape = ls.shape();
    const float h = shape.spacing;
    const double cellVolume = double(h) * h * h;
    const BrickMask& mask = ls.bricks;
    // sigma_b: mol/m^2 of HCl in the bath's film of thickness delta; the grid film (L = 1.5 h)
    // holds it as sigma_b / L per cell volume.
    const float sigma = bath.concentration * filmThickness;
    const float held = sigma / (kAcidShellCells * h);
    if (!(chem->bath.shape() == shape)) {
        chem->bath.reset(shape, 0.0f);
        chem->bathBricks.clear();
    }
    double added = 0.0;  // summed in brick and cell order: the same on any thread count
    bool covered = false;
    for (int64_t b = 0; b < mask.brickCount(); ++b) {
        if (!mask.active(b)) continue;
        Vec3i lo, hi;
        mask.cellRange(b, &lo, &hi);
        bool brickCovered = false;
        for (int k = lo.z; k < hi.z; ++k)
            for (int j = lo.y; j < hi.y; ++j)
                for (int i = lo.x; i < hi.x; ++i) {
                    const float p = ls.phi.at(i, j, k);
                    if (!(p > -h && p <= kAcidShellCells * h)) continue;  // interface or film
                    if (pose.toWorld(shape.cellCenter(i, j, k)).y > bath.level) continue;
                    covered = brickCovered = true;
                    chem->bath.at(i, j, k) = sigma;
                    if (bath.stirred) chem->temperature.at(i, j, k) = bath.temperature;
                    if (!(p > 0.0f)) continue;  // the solid's side of the interface holds no acid
                    float& a = chem->acid.at(i, j, k);
                    if (!bath.stirred && a >= held) continue;
                    added += (double(held) - double(a)) * cellVolume;
                    a = held;
                }
        if (brickCovered) chem->bathBricks.push_back(b);
    }
    if (covered) ++chem->version;  // stepChemistry must not skip this solid as quiet
    if (ledger) ledger->total.acidFromBath += added;
    return added;
}

double holdBath(const AcidBath& bath, const Transform& pose, const LevelSet& ls, ChemGrids* chem,
                ChemLedger* ledger) {
    return holdBath(bath, pose, ls, ChemistrySettings{}.filmThickness, chem, ledger);
}

}  // namespace corrode
