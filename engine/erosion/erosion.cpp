#include "erosion/erosion.h"

#include <cmath>
#include <sstream>

namespace corrode {
namespace {

// Collects the first problem found; later checks are skipped once one is recorded.
struct FirstError {
    std::ostringstream out;
    bool failed = false;
    bool ok() const { return !failed; }
    void check(bool good, const char* field, const char* expected, float got) {
        if (failed || good) return;
        out << field << " must be " << expected << " (got " << got << ")";
        failed = true;
    }
};

}  // namespace

std::string validateErosionMaterial(const ErosionMaterial& mat) {
    FirstError e;
    e.check(std::isfinite(mat.K) && mat.K > 0.0f, "K", "a positive finite number (Pa s^m)", mat.K);
    e.check(mat.m > 0.0f && mat.m <= 1.0f, "m", "in (0, 1]", mat.m);
    e.check(std::isfinite(mat.k) && mat.k >= 0.0f, "k", "a finite number >= 0 (m/s per Pa^a)",
            mat.k);
    e.check(mat.a > 0.0f && mat.a <= 4.0f, "a", "in (0, 4]", mat.a);
    e.check(std::isfinite(mat.criticalShearStress) && mat.criticalShearStress >= 0.0f,
            "criticalShearStress", "a finite number >= 0 (Pa)", mat.criticalShearStress);
    return e.out.str();
}

float shearStress(const ErosionMaterial& mat, float theta) {
    if (!(theta > 0.0f)) return 0.0f;
    // Eq 7; the paper's m = 1/2 and the Newtonian m = 1 without pow (the same values).
    if (mat.m == 0.5f) return mat.K * std::sqrt(theta);
    if (mat.m == 1.0f) return mat.K * theta;
    return mat.K * std::pow(theta, mat.m);
}

float erosionRate(const ErosionMaterial& mat, float tau, float tauC) {
    if (!(tau > tauC)) return 0.0f;
    const float excess = tau - tauC;
    return mat.a == 1.0f ? mat.k * excess : mat.k * std::pow(excess, mat.a);  // eq 8
}

std::string validateSedimentSettings(const SedimentSettings& s) {
    FirstError e;
    e.check(s.particleRadius > 0.0f && s.particleRadius <= 0.01f, "particleRadius",
            "in (0, 0.01] m", s.particleRadius);
    e.check(std::isfinite(s.particleDensity) && s.particleDensity > 0.0f, "particleDensity",
            "a positive finite number (kg/m^3)", s.particleDensity);
    e.check(s.maxFraction > 0.0f && s.maxFraction <= 1.0f, "maxFraction", "in (0, 1]",
            s.maxFraction);
    e.check(s.exponent > 0.0f && s.exponent <= 10.0f, "exponent", "in (0, 10]", s.exponent);
    return e.out.str();
}

std::string validateSedimentSettings(const SedimentSettings& s, const SettlingFluid& fluid) {
    std::string own = validateSedimentSettings(s);
    if (!own.empty()) return own;
    FirstError e;
    e.check(std::isfinite(fluid.density) && fluid.density > 0.0f, "density",
            "a positive finite number (kg/m^3)", fluid.density);
    e.check(std::isfinite(fluid.viscosity) && fluid.viscosity > 0.0f, "viscosity",
            "a positive finite number (Pa s)", fluid.viscosity);
    if (e.ok() && s.particleDensity < fluid.density) {
        e.out << "particleDensity must be at least the fluid's density " << fluid.density
              << " kg/m^3 for settling (got " << s.particleDensity << ")";
        e.failed = true;
    }
    return e.out.str();
}

float stokesSettlingSpeed(const SedimentSettings& s, float fluidDensity, float viscosity,
                          float g) {
    // Eq 10 with f = 1.
    const double r = s.particleRadius;
    return float(2.0 / 9.0 * r * r * (double(s.particleDensity) - fluidDensity) * g / viscosity);
}

float hinderedSettling(const SedimentSettings& s, float c) {
    if (!(c > 0.0f)) return 1.0f;
    if (c >= s.maxFraction) return 0.0f;
    const float f = 1.0f - std::pow(c / s.maxFraction, s.exponent);  // Richardson-Zaki
    return f < 0.0f ? 0.0f : (f > 1.0f ? 1.0f : f);
}

}  // namespace corrode
