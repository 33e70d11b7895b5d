#pragma once
// The surface step of erosion and deposition (Wojtan et al. 2007, sections 5.1-5.2, on the level
// set of section 4, eq 2): the speed F from erosion/surface_speed.h moves the solid's level set,
// and the mass the solid lost or gained is MEASURED on its grids, so the ledger books exactly what
// the geometry did and nothing is created or lost. Unlike the acid's corrodeSolid
// (chem/corrosion.h) the speed is not rescaled to a target mass: erosion has no reacted mass to
// match; the measured mass is what goes into (or comes out of) the liquid's sediment.
//
// One step of one solid, moveSurface:
//   0. F == 0 on every interface cell (|phi| < h) of the Active bricks, or dt <= 0: return at
//      once; the level set stays bitwise untouched (the speed grid too).
//   1. snapshot        phi and brick flags of the Active bricks (the cells whose occupancy can
//                      change this step)
//   2. extendSpeed     F constant along the normals over the band (levelset/advect.h)
//   3. sites           every cell with |phi| < 1.5 h and F != 0 records its closest surface
//                      point, normal and first-order share  rho max(delta(phi), 0) F h^3 dt
//                      (kg; > 0 eroded, < 0 deposited), in brick order: where spreadSurfaceMass
//                      puts the measured mass
//   4. advectNormal    phi_t = F |grad phi|; only the bricks holding a band cell with F != 0
//                      are Active while it runs (the "moving" bricks; flags restored after, Dirty
//                      kept), unless the step may move more than AdvectSettings::retrackCells,
//                      which then re-tracks on the whole band; with normalShift (the World's
//                      erosion moves) phi += F dt in one pass instead (AdvectScheme::NormalShift)
//   5. reinitialize    once the surface moved redistanceCells * h since the last time (the motion
//                      is max|F| times the time advanced, kept in SurfaceMoveState). Bricks that
//                      are not moving (F == 0 on their band) are left out of it (held: read,
//                      never swept, never spilled into) and get their snapshot back, phi and
//                      flags: the surface did not move there, and a
//                      redistancing would only shift curved crossings by ~1e-4 cell (a mass drift,
//                      see chem/corrosion.h). So regions the speed never reaches (a protected part
//                      of a tau_c map, the dry side of a body) keep their phi bitwise. Within the
//                      moving bricks, every band cell whose extended F is 0 gets its snapshot
//                      back as well (erosion moves the surface only where tau > tau_c; a
//                      redistancing there would round sharp edges and corners, a mass loss no
//                      shear caused): cells with F == 0 keep their phi bitwise everywhere.
//   6. measured mass   sum rho (w(phi_before) - w(phi_after)) h^3 over the snapshot bricks, with
//                      w the sub-cell occupancy of body/measures.h (cellOccupancy) and rho the
//                      density grid, the same values before and after: exactly the change
//                      computeMassProperties(SubCell) sees (up to float rounding). Split by the
//                      sign of each cell's extended F: erodedMass is the net loss of the cells
//                      with F > 0, depositedMass the net gain of those with F < 0; cells with
//                      F == 0 (changed only by redistancing, which moves a little mass between
//                      neighbouring cells both ways) join the kind with the larger first-order
//                      mass, and a side that comes out negative moves to the other. So
//                      erodedMass - depositedMass is always the measured net loss, and a solid
//                      that only erodes reports no deposit (and the other way round).
//
// Deposits need density where the solid grows: call fillDepositDensity before moveSurface. It
// writes the deposit density into the cells outside the surface whose occupancy is exactly 0
// (phi >= 1.5 h), so the body's present mass does not change. Cells within the smoothing width
// (0 < w < 1 outside, phi in (0, 1.5 h)) keep the density they have (the body's own, from its
// density definition): the ledger stays exact because step 6 weighs the before and after
// occupancy of each cell with the same density value; the first 1.5 cells of a deposit thus carry
// that density instead of the deposit's (equal when the deposit density is the body's, as for a
// ground that receives its own sand).
//
// Precondition: the surface moves less than (bandCells - 1.5) cells per call, so every cell whose
// occupancy changes lies in a brick that was Active at the start (checked: untracked). bandCells
// >= 3.

#include <cstdint>
#include <functional>
#include <vector>

#include "core/math.h"
#include "core/profile.h"
#include "grid/grid3.h"
#include "grid/transform.h"
#include "levelset/advect.h"
#include "levelset/level_set.h"
#include "levelset/reinit.h"

namespace corrode {

// kg moved through a solid's surface.
struct SurfaceMassTally {
    double erodedMass = 0.0;     // kg the solid lost (measured): into the liquid's sediment
    double depositedMass = 0.0;  // kg the solid gained (measured): out of the liquid's sediment
    double unmovedMass = 0.0;    // kg of the net loss (eroded - deposited) from cells with F == 0
                                 // (0 since they are held; a diagnostic, not in checkpoints)
};

// Per-solid state kept between steps (with the solid; not shared between solids).
struct SurfaceMoveState {
    double motionSinceRedistance = 0.0;  // m: largest surface motion since the last redistancing
    SurfaceMassTally step;               // the last moveSurface call (reset at its start)
    SurfaceMassTally total;              // since the state was made
};

struct SurfaceMoveResult {
    AdvectResult advect;
    bool moved = false;         // steps 1-6 ran (some F != 0)
    bool redistanced = false;   // a reinitialization ran (step 5, or a re-track in step 4)
    bool untracked = false;     // a brick outside the snapshot gained partial occupancy: the
                                // surface moved too far for the measurement (see Precondition)
    float maxSpeed = 0.0f;      // m/s (local units): largest |F| on the interface cells
    double predictedMass = 0.0; // kg: first-order change sum rho delta F h^3 dt (> 0 lost)
    double erodedMass = 0.0;    // kg: measured loss (step 6)
    double depositedMass = 0.0; // kg: measured gain (step 6)
    double unmovedMass = 0.0;   // kg: the measured net loss of the cells with F == 0 (step 6;
                                // booked in erodedMass or depositedMass): 0 once they are held
    double acidMass = 0.0;      // kg: the acid share's part of the measured loss (step 6, with
                                // an acidShare only; not in erodedMass)
    int64_t movingBricks = 0;   // bricks with a band cell of F != 0
};

// Where a step's measured mass enters or leaves the liquid: one per cell within the occupancy
// width (|phi| < 1.5 h) with F != 0 (its share is 0 where delta(phi) <= 0).
struct SurfaceSite {
    Vec3 point{0.0f};     // m, local: the cell's closest surface point (before the move)
    Vec3 normal{0.0f};    // local unit outward normal
    float share = 0.0f;   // kg: first-order mass rho max(delta, 0) F h^3 dt (> 0 eroded,
                          // < 0 deposited)
};

enum class SurfaceSiteKind : uint8_t {
    Erosion,     // sites with share > 0
    Deposition,  // sites with share < 0
};

// Buffers reused between steps (one per concurrently moving solid, or one used serially). After a
// moveSurface call it holds that call's sites and changed bricks.
struct SurfaceMoveScratch {
    LevelSet before;                  // flags at entry; entry phi of the moving bricks (of all
                                      // snapshot bricks when the motion may re-track, and when
                                      // a redistancing ran)
    AdvectScratch advect;
    ReinitScratch reinit;
    std::vector<int64_t> bricks;      // Active bricks at entry (the snapshot), increasing
    std::vector<int64_t> moving;      // bricks with a band cell of F != 0, increasing
    std::vector<uint8_t> near;        // per brick of the grid: 1 moving, 2 next to a moving one
    BrickMask savedMask;
    std::vector<double> partial;      // per snapshot slot: 3 sums
    std::vector<uint8_t> slotFlags;   // per snapshot slot: bit 0 moving, bit 1 phi changed
    std::vector<int64_t> siteCount;   // per snapshot slot, then its prefix sum
    std::vector<SurfaceSite> sites;   // step 3, in brick order
    std::vector<int64_t> changed;     // bricks whose phi changed (for updateMassProperties)
};

// One surface step of dt seconds (file comment) with the speed F in *speed (m/s, local units; as
// erosion/surface_speed.h writes it: > 0 erodes, < 0 deposits; extended in place). `density` is
// the solid's co-located density grid (kg/m^3), read only. `state` receives the step's measured
// masses (step tally reset, total accumulated) and the redistancing bookkeeping.
// redistanceCells: cells, >= 0 (0 redistances every step; ChemistrySettings uses 0.5).
// `sources` (may be null): per brick of the grid, 0 where every cell of the brick holds F == 0
// (SurfaceSpeedScratch::sources of the compute*Speed calls that wrote *speed): step 0 and the
// first bricks' scan skip those. The results are the same with or without it.
// `profile` (may be null) receives milliseconds (added): steps 2-4 and 6 in `advect`, step 5 in
// `reinit`.
// `acidShare` (may be null): a body with two speed sources this step (World::stepSurfaces, the
// acid's share of chem/corrosion.h moveSharedSurface): *speed then holds the summed F already
// extended over the band (each share extended on its own; step 2 is skipped) and *acidShare the
// acid's part of it (extended, normalised, >= 0). The sites' shares count F - F_acid only (the
// erosion/deposition share), and step 6 splits the removing side's measured loss (the F > 0
// cells, as erodedMass is without an acid share) by the first-order shares: the acid takes, in
// acidMass, A / (A + E) of it, with A = sum rho max(delta, 0) F_acid h^3 dt and E the sites'
// positive shares; erosion keeps the rest; deposition the F < 0 cells as before. So acidMass +
// erodedMass - depositedMass is the measured net loss (to double rounding), and a redistancing's
// shifts between neighbouring cells are shared in proportion, not booked where they land.
// `normalShift`: a move whose largest motion max|F| dt stays within bandCells - 1.5 cells moves by
// phi += F dt in one pass (AdvectScheme::NormalShift, no re-track) instead of the settings'
// scheme, as the acid's strong steps do (ChemistrySettings::normalShift); false: always the
// settings' scheme.
SurfaceMoveResult moveSurface(const ScalarGrid& density, float dt, const AdvectSettings& settings,
                              float redistanceCells, SurfaceMoveState* state, LevelSet* ls,
                              ScalarGrid* speed, SurfaceMoveScratch* scratch,
                              StepProfile* profile = nullptr,
                              const std::vector<uint8_t>* sources = nullptr,
                              const ScalarGrid* acidShare = nullptr, bool normalShift = false);

// Maps now the scratch a body's surface moves grow as its moving region spreads (the
// redistancing's slot buffers for slack x its Active bricks, room for slack x the sites a move of
// the whole surface would find: its cells within the occupancy width), so that the first moves
// and the first redistancing of an eroding body fault no pages in their frames. The buffers only
// grow; nothing else changes (the moves give the same bits).
void reserveSurfaceMove(const LevelSet& ls, float slack, SurfaceMoveScratch* scratch);

// The largest |F| (m/s) on the interface cells (|phi| < h) of the Active bricks: moveSurface's
// step 0 (0: it would return at once). `sources` as for moveSurface (may be null).
float interfaceSpeedMax(const LevelSet& ls, const ScalarGrid& speed,
                        const std::vector<uint8_t>* sources = nullptr);

// Writes depositDensity (kg/m^3) into the cells of the Active bricks whose sub-cell occupancy is 0
// (phi >= 1.5 h), so the solid's mass does not change but a growing surface finds the deposit's
// density (file comment). Returns the number of cells written (those that held another value).
int64_t fillDepositDensity(const LevelSet& ls, float depositDensity, ScalarGrid* density);

// Hands `mass` kg (> 0; a step's SurfaceMoveResult::erodedMass for Erosion, depositedMass for
// Deposition) to sink(worldPos, kg) over the last step's sites of that kind, in proportion to
// their first-order shares, at one fluid cell out along the normal:
//     worldPos = pose.toWorld(point) + fluidCellSize * pose.dirToWorld(normal).
// The last site gets the remainder, so the amounts sum to `mass` (to double rounding). When no
// site of the kind has a positive share (a measured change from redistancing alone), the sites of
// the other kind take it. The sink is called serially in site order (brick order): the receiver
// need not be thread-safe and the result does not depend on the thread count. Returns the kg
// handed over (0 when there is no site at all, or mass <= 0).
double spreadSurfaceMass(const SurfaceMoveScratch& scratch, SurfaceSiteKind kind, double mass,
                         const Transform& pose, float fluidCellSize,
                         const std::function<void(const Vec3& world, double kg)>& sink);

}  // namespace corrode
