#pragma once
// Acid supplied by the scene instead of by projectiles: a constant bath and a pour (Wojtan et
// al. 2007, section 7: a metal block in acid, acid poured onto a block across two pillars, fig 2).
// There is no fluid solver yet, so both act on the acid film of each solid (chem/chemistry.h:
// the liquid cells with 0 < phi <= 1.5 h next to the surface), the only place acid lives.
//
//  - Bath: the solid stands in a large, well-stirred bath whose free surface is the plane
//    y = level (world). Every film cell whose centre lies at or below the level (in world space,
//    through the body's pose, so a moving or tilted body is covered where it is submerged) is
//    held at the bath's concentration and temperature at the start of every step: the bath
//    is an unlimited reservoir of acid and heat, so the reaction never runs the covered film dry
//    and the reaction heat is carried away. Film cells above the level are left alone (acid
//    there comes from shots, pours or diffusion along the film). The net moles this adds (or
//    removes, where a shot left the film stronger than the bath) go to
//    ChemLedger::total.acidFromBath.
//    A still bath (stirred = false) only tops the covered film up to its concentration: acid
//    that shots left stronger stays, and the temperature is left alone, so the reaction heat
//    stays where it is made. That is the setting for pitting (paper figure 6): with a large
//    Arrhenius B the reaction runs away where droplets heat the film.
//  - Pour: a stream of acid from `position` along `direction` (straight, arriving within the
//    step: the stream's flight is not simulated). During [start, end) it delivers rate * overlap
//    moles per step, where overlap is the part of the step inside the interval, so a pour
//    delivers exactly rate * (end - start) in total whatever the step length. The stream lands
//    where a sphere of `radius` swept along the ray first touches a solid (shoot/projectiles.h
//    traceSphere), and the acid is spread there like a projectile's (depositAcid, counted in the
//    body's ChemLedger::total.acidDeposited). Acid that finds no solid or no film cell is
//    spilled (World totals count it).

#include <string>
#include <vector>

#include "chem/chemistry.h"
#include "core/math.h"
#include "grid/transform.h"
#include "levelset/level_set.h"

namespace corrode {

struct AcidBath {
    float level = 0.0f;              // m, world y of the free surface
    float concentration = 1000.0f;   // mol/m^3 (1 mol/L = 1000), (0, 2e4]
    float temperature = 293.15f;     // K, [1, 1e4]; held only in a stirred bath
    bool stirred = true;             // false: a still bath (tops up acid, leaves temperature)
};

struct AcidPour {
    Vec3 position{0.0f};             // m, world: where the stream leaves the spout
    Vec3 direction{0.0f, -1.0f, 0.0f};  // world, unit
    float radius = 0.05f;            // m, (0, 10]: stream radius; the acid spreads over it
    float rate = 1.0f;               // mol HCl per second, (0, 1e6]
    float concentration = 1000.0f;   // mol/m^3: the stream's strength (its volume flow is
                                     // rate / concentration); kept for the fluid solver
    float temperature = 293.15f;     // K; kept for the fluid solver, not used yet
    double start = 0.0;              // s, >= 0
    double end = 1e30;               // s, > start
};

// Runtime settings: the World reads them every step.
struct AcidSources {
    std::vector<AcidBath> baths;  // applied in this order (a later bath wins where both cover)
    std::vector<AcidPour> pours;
};

// Empty string when usable; otherwise names the source and the expected range.
std::string validateAcidSources(const AcidSources& sources);

// Moles a pour delivers during the step [t0, t0 + dt]: rate * |[t0, t0 + dt] n [start, end)|.
double pourMoles(const AcidPour& pour, double t0, double dt);

// Covers the surface of one solid below the bath's level (world y, through `pose`) for the next
// stepChemistry (docs/corrosion-model.md). Every cell with -h < phi <= 1.5 h whose centre lies at
// or below the level is marked in chem->bath with the surface density the bath holds there,
// sigma_b = concentration * filmThickness (mol/m^2; filmThickness is ChemistrySettings::
// filmThickness, the bath's reacting film), and stepChemistry reacts it per unit area at
// k sigma_b, exactly over the step (the bath never runs dry). The covered acid film cells are set
// to sigma_b / (1.5 h), the same amount spread over the grid's film (for transport and display;
// a still bath only raises them to it, and stronger acid left by shots reacts on top). A stirred
// bath also holds those cells at its temperature. Bumps chem->version when it covers any cell.
// Visits only the level set's Active bricks (the film lies inside the band). Returns the net
// moles this added to the acid grid (negative when covered cells held more than the bath) and
// adds them to ledger->total.acidFromBath when a ledger is given; stepChemistry adds the acid
// the bath's reaction consumes there as well.
double holdBath(const AcidBath& bath, const Transform& pose, const LevelSet& ls, float filmThickness,
                ChemGrids* chem, ChemLedger* ledger = nullptr);
// The same with the default ChemistrySettings::filmThickness.
double holdBath(const AcidBath& bath, const Transform& pose, const LevelSet& ls, ChemGrids* chem,
                ChemLedger* ledger = nullptr);

}  // namespace corrode
