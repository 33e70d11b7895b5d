#pragma once
// Acid, heat and Arrhenius corrosion of one solid (Wojtan et al. 2007, "Animating Corrosion and
// Erosion", section 5.3 eqs 12-17, and section 6 for acid carried with the surface).
//
// Reaction (eq 12):  Mg(s) + 2 HCl(aq) -> MgCl2(aq) + H2(g) + q
//   r      = k [HCl]                     reactions per unit volume and time        (13)
//   k      = A exp(-B / T)               Arrhenius, E_a / R collapsed into B      (14)
//   d[Mg]/dt = -k [HCl]                                                         (15)
//   d[HCl]   = -2 k [HCl] dt                                                     (16)
//   dq       =  k [HCl] dt  (times the reaction heat per mol)                    (17)
//
// Units: SI throughout. Concentrations in mol/m^3 (1 mol/L = 1000 mol/m^3), temperatures in K,
// lengths in metres, the grids' local frame. All grids are co-located with the solid's LevelSet
// (same GridShape, cell-centred, phi < 0 inside the solid). The solid's density grid (kg/m^3) is
// the metal concentration: [Mg] = density / molarMass (paper 5.3).
//
// Where things live (h = cell width):
//  - The acid film ("shell"): liquid cells with 0 < phi <= kAcidShellCells * h (1.5 h). Acid
//    lives only there: it diffuses between 6-adjacent shell cells (no flux into the solid, into
//    liquid farther out, or past the grid border), it reacts there, and depositAcid() puts it
//    there. Every shell cell that holds acid reacts with volume V = h^3: the paper's volumetric
//    rate (13) applied to the film next to the metal. A film must be at least sqrt(2) h thick to
//    stay 6-connected along a plane of every orientation (checked numerically; thinner films
//    fall apart into diagonal-only pieces on tilted surfaces), so 1.5 h lets acid spread along
//    any surface.
//    The reaction rate per cell is k * (moles in the cell), so the total rate depends on how many
//    moles sit on the surface, not on how many cells the film happens to span where it crosses
//    the grid. The acid grid is thus a surface density in disguise: sigma = (moles per area) is
//    what is physical, the grid holds sigma / (film thickness on the grid) per cell volume, and
//    the paper's volumetric rate (13) integrated across the liquid film gives r = k sigma per
//    unit area, whatever the film's real thickness (docs/corrosion-model.md).
//  - A bath (chem/acid_sources.h holdBath) is a reservoir: it holds sigma_b = [HCl]_bath * delta
//    on the surface it covers (delta = ChemistrySettings::filmThickness, a physical film in
//    metres), and its reaction is per unit AREA of that surface, r = k sigma_b, with the area
//    carried by the interface cells (|phi| < h) through a smoothed delta; the consumption
//    k sigma_b A dt is exact over the step because the bath never runs dry. So neither the cell
//    size nor the step changes what a bath eats (tests/engine/chem/convergence_test.cpp).
//  - Temperature lives in every cell, but the reaction heat goes into the film only: the film's
//    heat capacity per unit AREA is Material::heatCapacity x ChemistrySettings::heatFilmThickness
//    (each film cell holds that over the grid film's kAcidShellCells h), heat diffuses between
//    6-adjacent film cells (like the acid) and leaves the film per unit area, at heatLossRate plus
//    the conduction into the metal (heatConductionLength), by exact Newton cooling of every cell
//    of the Active bricks. So the film temperature a surface heat flux makes, and the Arrhenius
//    rate it feeds back, do not depend on the cell size (docs/corrosion-model.md, "Heat").
//  - H2 gas (optional grid) is produced in the reacting cell, one mol per mol of metal, and
//    leaves at gasVentRate; it is carried with the surface like the acid. It is an output for
//    effects (bubbles, fumes); nothing reads it back.
//
// Split of the metal removed (mass conservation): ALL reacted metal leaves through surface
// motion; stepChemistry never changes the density grid. The reacted mass per unit area under a
// surface point is the integral of the reacted mass per volume along the normal across the film,
// and the normal speed is that mass per area over the local density and dt:
//     F = (moles per area / [Mg]) / dt,  [Mg] = rho / molarMass         (paper: u = -(d[Mg]/dt) n)
// F (m/s, > 0 removes material) is written on the interface cells (|phi| < h) for extendSpeed();
// corrodeSolid() (chem/corrosion.h) then scales the extended speed so that the first-order mass
// change  sum rho * delta(phi) * h^3 * F * dt  equals the reacted mass, measures the real
// change after advection and redistancing with sub-cell occupancy, and carries the (small)
// difference into the next step ("mass debt", see ChemLedger). Denser metal thus recedes slower
// for the same acid.

#include <cstdint>
#include <string>
#include <vector>

#include "body/measures.h"
#include "core/math.h"
#include "grid/grid3.h"
#include "levelset/level_set.h"

namespace corrode {

// Outer edge of the acid film, in cells: shell cells have 0 < phi <= kAcidShellCells * h.
constexpr float kAcidShellCells = 1.5f;
// Eq 12 stoichiometry of magnesium: mol HCl consumed and mol H2 released per mol of metal (the
// defaults of Material::acidPerSolid and gasPerSolid; each material names its own reaction).
constexpr double kAcidPerMetal = 2.0;
constexpr double kGasPerMetal = 1.0;

inline bool isAcidShell(float phi, float h) { return phi > 0.0f && phi <= kAcidShellCells * h; }

// Sub-cell occupancy of a cell, the weight body/measures.h uses for VolumeMethod::SubCell
// (cellOccupancy: 1.8 H_h(-phi) - 0.8 H_1.5h(-phi) with sin-smoothed steps), so the mass the
// corrosion step measures is the mass the rigid body sees; and its derivative
// delta(phi) = -dw/dphi (1/m): the first-order mass change of moving phi by dphi is
// -sum rho delta(phi) dphi h^3 (delta is a quadrature weight and dips below 0 near |phi| = 1.5 h).
inline float subCellOccupancy(float phi, float h) { return cellOccupancy(phi, h); }
inline float surfaceDelta(float phi, float h) {
    auto d = [](float x, float e) {  // derivative of the sin-smoothed step of half-width e
        return std::abs(x) >= e ? 0.0f : 0.5f * (1.0f + std::cos(float(kPi) * x / e)) / e;
    };
    return 1.8f * d(phi, h) - 0.8f * d(phi, kOccupancyWidthCells * h);
}

// The metal. Defaults: magnesium with demo-tuned Arrhenius constants (k ~ 1.1 /s at 293 K, about
// 4 /s at 373 K), so a projectile's acid eats centimetres into the metal within seconds.
struct Material {
    float density = 1738.0f;     // kg/m^3, (0, 3e4]: Mg. The solid's density grid is the truth;
                                 // this stands in for cells whose density is not positive
    float molarMass = 0.0243f;   // kg/mol, (0, 1]: Mg 0.0243
    float arrheniusA = 1000.0f;  // 1/s, [0, 1e9]: A of eq 14
    float arrheniusB = 2000.0f;  // K, [0, 1e5]: B = E_a / R of eq 14; large B makes the rate
                                 // very temperature-dependent (pitting, paper fig 6)
    float heatCapacity = 4.0e6f; // J/(m^3 K), [1e3, 1e8]: volumetric heat capacity of the film's
                                 // liquid (water 4.2e6); per unit area the film holds this times
                                 // ChemistrySettings::heatFilmThickness
    float reactionHeat = 4.6e5f; // J/mol, [-1e7, 1e7]: heat released per mol of metal (Mg + 2 HCl:
                                 // 4.6e5); Delta q of eq 17 in joules is this times the moles;
                                 // < 0: an endothermic reaction (NaHCO3 + HCl: -1.2e4)
    // The reaction, per mol of solid (paper eq 12 for Mg; 5.3: "dissolving effervescent baking
    // soda tablets obey similar chemical equations"): Mg + 2 HCl -> MgCl2 + H2 (2, 1);
    // NaHCO3 + HCl -> NaCl + H2O + CO2 (1, 1). The rate stays first order in the acid (eq 13):
    // d[acid] = -acidPerSolid k [acid] dt, d[solid] = -k [acid] dt.
    float acidPerSolid = 2.0f;   // mol acid consumed per mol of solid, (0, 100]
    float gasPerSolid = 1.0f;    // mol gas released per mol of solid, [0, 100]
};

// What dn mol of solid reacting makes (per the material's reaction). The one place that turns
// solid reacted into acid consumed, gas, heat and mass: the film, the bath and the liquid's
// reaction all go through it, so a gas consumer (bubbles) sees the material's stoichiometry.
struct ReactionProducts {
    double acid = 0.0;  // mol acid consumed
    double gas = 0.0;   // mol gas released
    double heat = 0.0;  // J released (eq 17)
    double mass = 0.0;  // kg of solid
};
inline ReactionProducts reactionProducts(const Material& m, double solidMoles) {
    ReactionProducts p;
    p.acid = solidMoles * double(m.acidPerSolid);
    p.gas = solidMoles * double(m.gasPerSolid);
    p.heat = solidMoles * double(m.reactionHeat);
    p.mass = solidMoles * double(m.molarMass);
    return p;
}

// Runtime settings, read every step.
struct ChemistrySettings {
    float acidDiffusion = 1.0e-4f;  // m^2/s, [0, 1e-2]: along the film (physical HCl 3e-9; sped
                                    // up so acid spreads ~1 cm in a second)
    float heatDiffusion = 1.0e-4f;  // m^2/s, [0, 1e-2]: thermal diffusivity (along the film, and
                                    // the metal's conduction over heatConductionLength)
    float heatLossRate = 0.5f;      // 1/s, [0, 1e3]: Newton cooling towards ambientTemperature
    float ambientTemperature = 293.15f;  // K, [1, 1e4]
    float maxTemperature = 373.15f;  // K, >= ambient: the film boils here; hotter cells are clamped
                                     // (the excess heat leaves as steam and is not tracked)
    float gasVentRate = 2.0f;       // 1/s, [0, 1e3]: H2 leaving the film
    int maxDiffusionSubsteps = 16;  // [1, 1000]: explicit diffusion sub-steps per step and field;
                                    // when the stability limit needs more, the diffusivity used
                                    // is reduced to fit (flagged in ChemStepResult)
    bool massCorrection = true;     // corrodeSolid: fold the measured mass debt into the next
                                    // step's speed (see ChemLedger::massDebt)
    float filmThickness = 0.01f;    // m, (0, 1]: delta, the reacting liquid film (diffusion
                                    // boundary layer) a bath holds at its concentration: a bath
                                    // eats k [HCl] delta mol of metal per m^2 and s, whatever the
                                    // grid (docs/corrosion-model.md). A stirred real bath has
                                    // ~1e-4 m; 1 cm is demo-scale, like acidDiffusion
    bool normalShift = true;        // corrodeSolid moves the surface by phi += F dt
                                    // (AdvectScheme::NormalShift: exact for the normal-extended F
                                    // on a distance, one pass per step whatever F dt / h) on every
                                    // acid step (session 26; before, only on the steps that would
                                    // need more than one CFL sub-step of the World's scheme); with
                                    // false, the World's AdvectSettings scheme. The shared move
                                    // with erosion (moveSharedSurface) shifts on the steps over
                                    // one CFL sub-step only. The World's
                                    // erosion-only moves shift on every move with it
                                    // (moveSurface's normalShift; false: the scheme)
    // Issue 23's experiments on the wall's cut (docs/corrosion-model.md, "Convergence of the cut
    // shape"; not scene keys, both off by default, which is the default behaviour bitwise):
    float maxSurfaceSpeed = 0.0f;   // m/s, [0, 1e3]: with normalShift, F is clamped at this speed and a
                                    // step takes as many shifts as that needs (at most 16), F
                                    // extended again after each re-track; 0: the clamp in cells,
                                    // one shift of bandCells - 1 cells (0.88 m/s at the wall's
                                    // 256 cells, 1.83 at 128, 2.44 at 96), no re-track
    float speedSmoothing = 0.0f;    // m, [0, 1]: the acid's F spread over the interface cells within
                                    // this distance (a hat kernel, sum delta(phi) F kept) before
                                    // it is extended; 0: off
    int acidSubsteps = 1;           // [1, 16] (session 25): a body whose fastest acid cell moved, in
                                    // the last step, r > 1 times what the cells clamp carries
                                    // (acidStepClampCells: one shift of bandCells - 1 cells;
                                    // without normalShift no clamp, r = 0) runs the acid's stage
                                    // (chemistry, one move, carry) as min(ceil(r), this) sub-steps
                                    // of dt / n in World::stepSurfaces; 1: off. The ratio lives in
                                    // Body::acidClampRatio, which checkpoints do not keep
    float liquidHeatCapacity = 4.18e6f;  // J/(m^3 K), [1e3, 1e8]: rho c_p of the fluid's liquid
                                    // (water 4.18e6): the liquid mode's reaction heat raises a
                                    // fluid cell's temperature by dq / (rho c_p V)
    // The reaction heat (docs/corrosion-model.md, "Heat"): it goes into the liquid film, a
    // heat capacity per unit AREA of surface, Material::heatCapacity x heatFilmThickness, whatever
    // the grid; heat diffuses along the film (heatDiffusion, between film cells like the acid) and
    // leaves it per unit area: heatLossRate (to the surroundings) plus conduction into the metal,
    // held at ambient heatConductionLength behind the surface (a flux C kappa (T - Ta) / L per m^2,
    // C = heatCapacity, kappa = heatDiffusion). The metal and the liquid off the film are not
    // heated. So the film temperature a heat flux makes does not depend on the cell size.
    float heatFilmThickness = 0.01f;     // m, (0, 1]: the film that holds the reaction heat
    float heatConductionLength = 0.01f;  // m, (0, 1]: the metal's conduction length (above)
    float redistanceCells = 0.5f;   // cells, [0, 2]: corrodeSolid redistances (reinitialize) once
                                    // the surface has moved this far since it last did; 0 = every
                                    // step. Each redistancing moves a curved zero crossing by
                                    // ~1e-4 cell over the whole surface, which would otherwise
                                    // add up to a visible mass drift at small corrosion speeds
};

// Empty string when usable; otherwise names the field and the expected range.
std::string validateMaterial(const Material& material);
std::string validateChemistrySettings(const ChemistrySettings& settings);

// The chemical fields of one solid, co-located with its LevelSet.
struct ChemGrids {
    ScalarGrid acid;         // [HCl], mol/m^3; non-zero only in the acid film (isAcidShell)
    ScalarGrid temperature;  // K, every cell
    ScalarGrid gas;          // H2, mol/m^3 in the film; optional (empty grid: not tracked)
    // Bath coverage for the next stepChemistry, written by holdBath (chem/acid_sources.h) and
    // cleared by stepChemistry: on the covered cells with -h < phi <= 1.5 h, the surface density
    // sigma_b = [HCl]_bath * filmThickness (mol/m^2) the bath holds there; 0 elsewhere. Empty
    // until a bath first covers the solid. bathBricks lists the bricks holding such cells.
    ScalarGrid bath;
    std::vector<int64_t> bathBricks;
    // The liquid's reaction for the next stepChemistry (World's liquid mode, world_liquid_chem.cpp):
    // mol of solid reacted this step at each interface cell (|phi| < h) with acid drawn from the
    // fluid's acid field; stepChemistry books it (tally, reacted mass, gas into the film cell at
    // the surface) and clears it. Its heat went into the liquid's temperature, not into
    // `temperature`. Empty until the liquid first reacts; liquidBricks lists the bricks written.
    ScalarGrid liquidReacted;
    std::vector<int64_t> liquidBricks;
    // Bumped by every writer other than stepChemistry (resetChemGrids, depositAcid, holdBath
    // in chem/acid_sources.h, the acid carry). Code that writes the grids directly between stepChemistry calls that share
    // a ChemScratch must bump it too: a quiet solid (no acid, no gas, ambient temperature after a
    // step) is skipped while the version and its Active bricks stay the same.
    uint64_t version = 0;
    // Writes that list the bricks they touched (noteListedWrite: depositAcid, a split's kept
    // piece): each bumps `version` and `listedWrites` together and appends its bricks to
    // `writtenBricks`, so stepChemistry's kept flags (ChemScratch) stay usable with only those
    // bricks read again. stepChemistry clears the list.
    uint64_t listedWrites = 0;
    std::vector<int64_t> writtenBricks;
};

// Books a write into the cells [lo, hi] (inclusive, clipped to the grid) of grids on `bricks`:
// bumps chem->version, and lists the bricks overlapping the box (at most a few thousand bricks
// wait listed; past that the write is left unlisted and the next stepChemistry scans them all).
void noteListedWrite(const BrickMask& bricks, const Vec3i& lo, const Vec3i& hi, ChemGrids* chem);

// Resets the grids to `shape`: no acid, ambient temperature, no gas (gas grid only if withGas).
void resetChemGrids(const GridShape& shape, const ChemistrySettings& settings, bool withGas,
                    ChemGrids* chem);

// Moles of acid (or gas) in a grid: sum of c * h^3 over all cells, in double, in index order.
double computeMoles(const ScalarGrid& concentration);

// Empty string when the fields are healthy: finite, acid and gas >= 0, temperature > 0, shapes
// matching the level set, and no acid outside the film (up to `strayTolerance` mol in total).
std::string checkChemistry(const ChemGrids& chem, const LevelSet& ls, double strayTolerance = 0.0);

// Quantities of one step or of a whole run. mol and kg of metal, mol of acid and gas, joules.
struct ChemTally {
    double acidConsumed = 0.0;         // mol HCl (eq 16, exactly the change applied to the grid)
    double metalRemoved = 0.0;         // mol Mg = acidConsumed / 2 (eq 12, 15)
    double metalRemovedMass = 0.0;     // kg = metalRemoved * molarMass
    double heatReleased = 0.0;         // J = metalRemoved * reactionHeat (eq 17)
    double gasProduced = 0.0;          // mol H2 = metalRemoved
    double acidDeposited = 0.0;        // mol added by depositAcid() (projectiles, pours)
    double acidFromBath = 0.0;         // mol added (net; < 0: removed) by a bath holding the
                                       // covered film at its concentration (chem/acid_sources.h)
    double acidFromLiquid = 0.0;       // mol the reaction took from the fluid's acid (World's
                                       // liquid mode, ChemGrids::liquidReacted); in acidConsumed
    double geometryMassRemoved = 0.0;  // kg: the solid's mass drop measured on the grids after the
                                       // surface moved (density x sub-cell occupancy), corrodeSolid
    int reactingCells = 0;             // film cells that reacted (step only; summed in totals)
};

// into += add, field by field.
void accumulateTally(const ChemTally& add, ChemTally* into);

// True once acid has reached the solid from outside (balls, pours or a bath): before that its
// chemical grids hold nothing to show.
inline bool receivedAcid(const ChemTally& total) {
    return total.acidDeposited > 0.0 || total.acidFromBath != 0.0;
}

struct ChemLedger {
    ChemTally step;   // the last stepChemistry / corrodeSolid call (reset at its start)
    ChemTally total;  // everything since the ledger was made
    // kg of metal reacted but not (yet) removed from the geometry:
    // total.metalRemovedMass - total.geometryMassRemoved. With massCorrection it is added to the
    // next step's target mass, so it stays around one step's discretisation error.
    double massDebt = 0.0;
    // m: largest surface motion since corrodeSolid last redistanced this solid (see
    // ChemistrySettings::redistanceCells). Per-solid state, kept here with the debt.
    double motionSinceRedistance = 0.0;
};

// What one stepChemistry call did (besides the ledger).
struct ChemStepResult {
    int acidSubsteps = 0;         // explicit acid-diffusion sub-steps
    int heatSubsteps = 0;         // explicit heat-diffusion sub-steps
    bool diffusionCapHit = false; // maxDiffusionSubsteps limited a diffusivity this step
    bool nonFinite = false;       // a NaN/Inf appeared (acid, temperature) and was zeroed/reset
    float maxSpeed = 0.0f;        // m/s, largest F written
};

// Acid below this concentration (mol/m^3; 1e-5 mol/L) reacts completely in the step that
// brings it there: it ends the exponential tail, so bricks whose acid is spent go quiet. The
// ledger counts it like any other reacted acid.
constexpr float kAcidCutoff = 1e-2f;

// Buffers reused between calls (no allocation once warm). One per concurrent caller; it holds
// the last step's reacted mass field but no state that later calls depend on.
struct ChemScratch {
    std::vector<int64_t> bricks;     // Active bricks of the level set, increasing
    std::vector<ChemTally> partial;  // per brick slot
    std::vector<float> partialSpeed; // per brick slot: max F
    std::vector<uint8_t> slotRepaired;  // per brick slot: a non-finite value was repaired
    std::vector<uint8_t> brickFlags; // per brick of the grid: holds acid / warm / reacted / work
    std::vector<CellBox> reactedBox; // per brick of the grid: cells that reacted this step
    std::vector<CellBox> speedBox;   // per brick of the grid: cells given F > 0 this step
    ScalarGrid tmp;                  // diffusion destination
    ScalarGrid reacted;            // kg/m^3 of metal reacted this step per cell (0 off the film),
                                   // valid on the Active bricks
    // Filled by stepChemistry: Active bricks holding acid or gas after the step, and bricks
    // holding a cell with F > 0 (speedBox bounds those cells; F is 0 elsewhere).
    std::vector<int64_t> wetBricks;
    std::vector<int64_t> speedBricks;
    // Quiet skip: the last call left no acid, no gas and no warm cell on its Active bricks, and
    // chem->version, the phi storage and the Active bricks (hashed) are as they were then; the
    // next call returns at once, with F = 0 and an empty step tally.
    bool quiet = false;
    uint64_t quietVersion = 0;
    uint64_t quietActiveHash = 0;
    const float* quietPhi = nullptr;
    // Kept flags: the acid / warm / gas bits of each brick at the end of the last call (bit 0x80:
    // it was Active then). The next call's scan (step 0) reuses them instead of reading the
    // brick's cells when chem->version is unchanged apart from the acid carry, which lists the
    // bricks it wrote into (carried), and the listed writes (ChemGrids::writtenBricks); every
    // kFullScanCalls calls it scans everything anyway.
    std::vector<uint8_t> keptFlags;
    std::vector<uint8_t> carried;
    std::vector<int64_t> keptBricks;
    uint64_t keptVersion = 0;
    uint64_t keptListed = 0;         // chem->listedWrites when keptVersion was taken
    const float* keptPhi = nullptr;
    bool keptValid = false;
    int keptCalls = 0;
    // carryAcidWithInterface
    std::vector<int64_t> carryBricks;
    std::vector<int64_t> carryCount;   // per carry brick: moves
    std::vector<int64_t> moveFrom, moveTo;  // cell indices
    // Speed tracking (opt-in, issue 23: the F clear of step 4 on every Active brick was ~7 MB a
    // step at 256 cells): with trackSpeed set by the caller, step 4 clears F only on the Active
    // bricks flagged in speedMayHold (those whose F may be non-zero), for the speed grid whose
    // storage was at speedTrackedData; any other grid (or trackSpeed off) clears every Active
    // brick, as before. The caller then flags every brick it writes F on (markSpeedActive,
    // markSpeedBricks) or drops the tracking (dropSpeedTracking) before the next call.
    bool trackSpeed = false;
    std::vector<uint8_t> speedMayHold;  // per brick of the grid
    const float* speedTrackedData = nullptr;
};

// Speed tracking (ChemScratch::trackSpeed): F may now be non-zero on every Active brick of
// `mask` / on `bricks`; or on any brick (the tracking dropped: the next step 4 clears all).
void markSpeedActive(const BrickMask& mask, ChemScratch* scratch);
void markSpeedBricks(const std::vector<int64_t>& bricks, ChemScratch* scratch);
inline void dropSpeedTracking(ChemScratch* scratch) { scratch->speedTrackedData = nullptr; }

// One chemistry step of dt seconds (section 5.3), in this order:
//  1. acid diffusion in the film (explicit, sub-stepped under the stability limit D dt/h^2 <= 1/6),
//  2. heat diffusion between film cells (same), then exact Newton cooling
//     T = Ta + (T - Ta) exp(-lambda dt),  lambda = heatLossRate + heatDiffusion / (delta_T L)
//     (delta_T = heatFilmThickness, L = heatConductionLength),
//  3. reaction in every film cell with acid, with T of the cell:
//       k = A exp(-B/T)                                       (14)
//       [HCl] *= exp(-2 k dt)   (eq 16 integrated exactly: unconditionally stable; in a cell a
//                                bath covers, only the acid above the bath's held value)
//       dn_Mg = (old - new [HCl]) h^3 / 2                     (12, 15)
//       T += dn_Mg * reactionHeat / (C_f h^3)                   (17), clamped to maxTemperature,
//            C_f = heatCapacity delta_T / (1.5 h): the film's C delta_T per m^2 over its 1.5 h
//       gas += dn_Mg / h^3;  gas *= exp(-gasVentRate dt)
//     and, on the interface cells a bath covers (chem->bath, then cleared), the bath's reaction
//       dn_Mg = k sigma_b w(phi) h^3 dt,  w = (1 + cos(pi phi / h)) / (2 h), |phi| < h
//     (acid consumed 2 dn_Mg, counted also as acidFromBath; gas and reacted mass as above, the
//     heat into the film cell at the surface with the column's C delta_T h^2)
//  4. normal speed F on the interface cells (|phi| < h) from the reacted mass (file comment);
//     0 on the other cells of the Active bricks; cells outside them are not written.
// `density` (kg/m^3) is read, never written. The ledger's `step` is reset and filled, `total`
// accumulated. Requires ls.bandCells >= 3 (the film and the speed's stencil inside the band)
// and current Active flags.
ChemStepResult stepChemistry(const Material& material, const ChemistrySettings& settings,
                             const ScalarGrid& density, const LevelSet& ls, float dt,
                             ChemGrids* chem, ScalarGrid* normalSpeed, ChemScratch* scratch,
                             ChemLedger* ledger);

// Sizes normalSpeed and the scratch's grids to ls (zeroed) as stepChemistry's first call with
// them would: a body's buffers can be mapped when it is made rather than in its first step (at
// 256 cells they are tens of MB, a 50 ms hitch). No effect when they already fit.
void prepareChemScratch(const LevelSet& ls, ScalarGrid* normalSpeed, ChemScratch* scratch);

// Acid from a projectile hit: spreads `moles` over the film cells whose centres lie within
// `radius` (m; raised to at least 1.5 h) of `localPoint` (grid frame, m), with Gaussian weights
// exp(-d^2 / (2 (radius/2)^2)). Returns the moles actually added to the grid (sum of the applied
// changes, equal to `moles` up to float rounding, ~1e-7 relative), or 0 when no film cell is in
// reach (or moles <= 0). Also adds to ledger->total.acidDeposited when a ledger is given.
double depositAcid(const Vec3& localPoint, float radius, double moles, const LevelSet& ls,
                   ChemGrids* chem, ChemLedger* ledger = nullptr);

// Section 6: after the surface moved from `before` to `after`, acid (and gas) in any cell that is
// not in the new film (left behind farther than 1.5 h from the new surface, or swallowed by the
// solid) moves, whole, to the new film cell nearest to the point
//     p = x - (phi_after(x) - 0.75 h) grad(phi_after) / |grad(phi_after)|
// (a 3^3 search around p; failing that, the nearest film cell within 4 cells of x). Totals are
// conserved up to float rounding. Scans the cells of bricks Active in `before` or in `after`
// (acid can only be there); `before` is read only for its brick flags, so a copy of just those is
// enough. Returns the moles of acid that found no film cell and stayed where they were.
double carryAcidWithInterface(const LevelSet& before, const LevelSet& after, ChemGrids* chem,
                              ChemScratch* scratch = nullptr);
// The same, scanning only the bricks listed in scratch->carryBricks (increasing), which must
// hold every cell with acid or gas (e.g. ChemScratch::wetBricks after stepChemistry).
// With `heat` (corrodeSolid passes its settings) the liquid that moves also takes its heat
// along: the moved cell's temperature excess over heat->ambientTemperature is added to the
// target's (clamped to heat->maxTemperature, like the reaction heat) and the cell left behind
// drops to ambient, so the energy moves with the acid. This keeps a pit's hot film at the bottom
// of the pit (paper figure 6): with little heat diffusion the film cells next to the receding
// metal would otherwise stay cold while the hot ones drift out of the film, and the runaway of a
// large Arrhenius B would die out within a cell of depth.
double carryAcidOnBricks(const LevelSet& after, ChemGrids* chem, ChemScratch* scratch,
                         const ChemistrySettings* heat = nullptr);

}  // namespace corrode
