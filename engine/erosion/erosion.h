#pragma once
// Erosion and sedimentation laws (Wojtan et al. 2007, "Animating Corrosion and Erosion", sections
// 5.1 and 5.2): shear stress of the liquid on a solid, the erosion rate it drives, and the
// settling speed of suspended sediment.
//
//   tau   = K theta^m                                  power-law shear stress            (7)
//   eps   = k (tau - tau_c)^a   for tau > tau_c, else 0  Partheniades' erosion rate      (8)
//   theta = |v_rel,t| / l                               shear rate one fluid cell out     (9)
//   u_s   = 2/9 r^2 (rho_s - rho_f) / mu g f(c)         Stokes settling, hindered       (10)
//   f(c)  = 1 - (c / c_max)^n                           Richardson-Zaki (1954)
//   u_int = -u_s rho_suspended / rho_ground             deposition speed of the ground  (11)
//
// Units: SI. The erosion rate eps is a normal speed of the solid's surface in m/s (world
// lengths), > 0 removing material; the level-set tools take it as F (levelset/advect.h) after
// dividing by the body's pose scale (erosion/surface_speed.h does that).
//
// These are plain functions of plain structs; erosion/surface_speed.h applies them at a solid's
// interface cells, erosion/surface_move.h moves the surface and measures the mass, and
// erosion/critical_shear.h builds the tau_c map.

#include <string>

namespace corrode {

// A solid's resistance to erosion (paper 5.1). Runtime values: read every step.
struct ErosionMaterial {
    float K = 1.0f;     // Pa s^m, > 0: consistency of the power law tau = K theta^m (eq 7)
    float m = 0.5f;     // (0, 1]: power-law index; < 1 is shear-thinning (the paper uses 1/2)
    float k = 1.0e-3f;  // m/s per Pa^a, >= 0: erosion constant of eq 8 (0 switches erosion
                        // off). With the defaults a 1 m/s flow one 1 cm cell out gives
                        // theta = 100 /s, tau = 10 Pa and eps ~ 8 mm/s
    float a = 1.0f;     // (0, 4]: exponent of eq 8 (usually 1)
    float criticalShearStress = 2.0f;  // Pa, >= 0: tau_c of eq 8 where the solid has no
                                       // tau_c map (erosion/critical_shear.h)
};

// Empty string when usable; otherwise a message that names the field ("m", "K", ...) and the
// expected range.
std::string validateErosionMaterial(const ErosionMaterial& material);

// Eq 7: shear stress (Pa) for a shear rate theta (1/s, >= 0; negative values count as 0).
float shearStress(const ErosionMaterial& material, float theta);
// Eq 8: erosion rate (m/s, >= 0) for a shear stress tau (Pa) and a critical stress tauC (Pa):
// k (tau - tauC)^a above tauC, exactly 0 at and below it (also for NaN).
float erosionRate(const ErosionMaterial& material, float tau, float tauC);

// Suspended sediment (paper 5.2). Runtime values.
struct SedimentSettings {
    float particleRadius = 1.0e-4f;     // m, (0, 0.01]: r of eq 10 (fine sand 1e-4)
    float particleDensity = 2650.0f;    // kg/m^3, > 0: rho_s of eq 10 (quartz 2650); settling
                                        // needs it >= the fluid's density
    float maxFraction = 0.7f;           // (0, 1]: c_max of the hindered settling function
    float exponent = 5.0f;              // (0, 10]: n of Richardson-Zaki (4 to 5.5 typical)
};

// The liquid the sediment settles in.
struct SettlingFluid {
    float density = 1000.0f;    // kg/m^3, > 0: rho_f (water 1000)
    float viscosity = 1.0e-3f;  // Pa s, > 0: dynamic viscosity mu (water 1e-3)
};

// Empty string when usable; names the field ("particleRadius", "particleDensity", ...). With a
// fluid, also checks it ("density", "viscosity") and that the particles are not
// lighter than the fluid (they would rise, which eq 10's deposition model does not handle).
std::string validateSedimentSettings(const SedimentSettings& settings);
std::string validateSedimentSettings(const SedimentSettings& settings, const SettlingFluid& fluid);

// Eq 10 at vanishing concentration: Stokes' terminal speed 2/9 r^2 (rho_s - rho_f) g / mu (m/s,
// along gravity; negative when the particles are lighter than the fluid). fluidDensity in
// kg/m^3, viscosity in Pa s, g in m/s^2.
float stokesSettlingSpeed(const SedimentSettings& settings, float fluidDensity, float viscosity,
                          float g);
inline float stokesSettlingSpeed(const SedimentSettings& settings, const SettlingFluid& fluid,
                                 float g) {
    return stokesSettlingSpeed(settings, fluid.density, fluid.viscosity, g);
}
// Richardson-Zaki hindered settling f(c) = 1 - (c / c_max)^n for the solid volume fraction c
// (dimensionless), clamped to [0, 1]: 1 at c <= 0, 0 at and above c_max.
float hinderedSettling(const SedimentSettings& settings, float c);
// The volume fraction of a sediment mass density (kg/m^3): c = sediment / particleDensity.
inline float sedimentFraction(const SedimentSettings& settings, float sedimentDensity) {
    return sedimentDensity / settings.particleDensity;
}

}  // namespace corrode
