#pragma once
// Motion of a level set along its normal: the level-set equation (Wojtan et al. 2007, eq. 2,
// phi_t + V . grad phi = 0) for a velocity along the normal, V = -F n with n = grad phi / |grad phi|:
//
//     phi_t = F |grad phi|                                                             (2)
//
// F is a per-cell speed in m/s, positive where material is removed (the surface moves inward,
// corrosion and erosion: Wojtan et al. sec. 5-6, u_interface = -(d[Mg]/dt) n) and negative where
// material is deposited (sedimentation, sec. 5.2). In the Osher-Fedkiw form phi_t + a |grad phi| = 0
// the outward normal speed is a = -F.
//
// Discretisation (Osher-Fedkiw 2003, ch. 3 and 6):
//  - |grad phi| by the Godunov upwind Hamiltonian, chosen per cell by the sign of F
//    (F > 0, a < 0:  sum_axes max(min(D-,0)^2, max(D+,0)^2);
//     F < 0, a > 0:  sum_axes max(max(D-,0)^2, min(D+,0)^2)),
//  - one-sided differences D-, D+ either first order (Upwind1, forward Euler in time) or fifth-
//    order WENO (Weno5Rk3: Jiang-Peng 2000, "Weighted ENO schemes for Hamilton-Jacobi equations",
//    SIAM J. Sci. Comput. 21(6); Osher-Fedkiw sec. 3.4) with third-order TVD Runge-Kutta
//    (Shu-Osher; Osher-Fedkiw sec. 3.5),
//  - CFL-limited sub-steps, dt_sub = cfl * h / max|F| over the band, capped at maxSubsteps. The
//    sub-step size is fixed at the start of a call (a dt equal to cfl h / max|F| up to 1e-5
//    relative stays one sub-step); a re-track between sub-steps (AdvectSettings::retrackCells)
//    rebuilds the band but does not re-extend the speed.
//
// Narrow band: only cells with |phi| < bandWidth inside Active bricks are updated; all other
// cells keep their values. The cost follows the surface, not the volume. Updated values are
// clamped to +-bandWidth. Bricks whose values change are marked Dirty. Boundary cells use
// constant extrapolation past the grid (Grid3::clamped).
//
// The speed grid must have the level set's shape and hold F on every band cell: fill it near the
// surface and call extendSpeed() so the whole band moves together. After advection call
// reinitialize() (reinit.h): the pipeline is  speed -> extendSpeed -> advectNormal -> reinitialize.

#include <cstdint>
#include <vector>

#include "levelset/level_set.h"
#include "levelset/reinit.h"

namespace corrode {

enum class AdvectScheme {
    Upwind1,   // first-order upwind differences, forward Euler: cheap, diffusive
    Weno5Rk3,  // fifth-order WENO differences, third-order TVD Runge-Kutta
    // phi += F dt on every band cell, no CFL sub-steps: the exact solution of (2) while phi is a
    // signed distance (|grad phi| = 1) and F is constant along the normals (extendSpeed), until
    // characteristics cross; the redistancing that follows (reinitialize) settles those. A
    // motion larger than max(retrackCells, bandCells - 1.5) cells is split into that many cells'
    // worth of shifts with a re-track between (not re-extending F); retrackCells <= 0 never
    // splits. Cost: one pass over the band per call, whatever F dt / h. A re-track between
    // shifts visits only the bricks within ceil(bandCells) + 1 cells of a cell the shift changed
    // (the rest is held, ReinitScratch::held) and stops after ceil(bandCells) sweeps
    // (ReinitScratch::sweepLimit): enough for the next shift; the redistancing after the call
    // settles the band (AdvectSettings::lightRetracks; false re-tracks the whole band).
    NormalShift,
};

struct AdvectSettings {
    AdvectScheme scheme = AdvectScheme::Weno5Rk3;
    float cfl = 0.5f;      // sub-step CFL number max|F| dt_sub / h, in (0, 1]; clamped
    int maxSubsteps = 32;  // sub-step cap per call, >= 1
    // Re-track the band (reinitialize) between sub-steps once the surface may have moved more
    // than this many cells since the last re-track, so it never leaves the band. Cells; <= 0
    // never re-tracks. The default lets one or two sub-steps at cfl 0.5 run without re-tracking.
    float retrackCells = 1.0f;
    // NormalShift only: a re-track between shifts visits only the bricks within the band of a
    // cell the shift changed and stops after ceil(bandCells) sweeps (enough for the next shift;
    // the redistancing after the call settles the band). false: the whole band, to convergence
    // (the results of c3420d9 bitwise; the wall's strong shots cost 1.3x more instructions).
    bool lightRetracks = true;
};

struct AdvectResult {
    int substeps = 0;          // sub-steps taken
    bool capHit = false;       // maxSubsteps reached: only substeps * dtSub of dt was advanced
    float timeAdvanced = 0.0f; // seconds actually advanced (== dt unless capHit)
    int retracks = 0;          // reinitializations run between sub-steps
};

// Buffers kept between calls (one scratch per concurrent caller); holds no state across calls.
struct AdvectScratch {
    std::vector<int64_t> bricks;  // Active bricks
    std::vector<float> phi0;      // per brick slot, 512 cells: phi at the start of the sub-step
    std::vector<float> out;       // per brick slot: the stage result, copied back after the stage
    std::vector<uint8_t> changed; // per brick slot
    std::vector<uint64_t> rows;   // per brick slot: rows holding band cells
    std::vector<uint64_t> halves; // per brick slot: band rows whose band cells lie in lanes 0-3, 4-7
    std::vector<float> speed;     // per brick slot: F on the band rows, gathered once per call
    std::vector<CellBox> changedBox;  // per brick slot: the cells a shift changed (NormalShift)
    std::vector<uint8_t> reach;   // per brick of the grid: re-tracked between shifts (NormalShift)
    std::vector<int64_t> released;  // Active bricks held during a NormalShift re-track
    ReinitScratch reinit;         // for re-tracking
};

// Advances ls->phi by dt seconds of equation (2) with speed F = speed (m/s). Returns the sub-step
// count and whether the cap was hit. F == 0 everywhere (or dt == 0) leaves phi bitwise unchanged.
// `reextend` (NormalShift only): null, or the speed grid itself: F is then extended along the
// normals again (extendSpeed) after each re-track between shifts, so every shift moves the band
// of the surface as it then stands, not of the surface the step started from (without it a step
// carries the surface at most ~bandCells from where it started, however many shifts).
AdvectResult advectNormal(const ScalarGrid& speed, float dt, const AdvectSettings& settings,
                          LevelSet* ls, AdvectScratch* scratch = nullptr,
                          ScalarGrid* reextend = nullptr);

// Extends a speed defined at the surface to the whole band, constant along the normals (the
// solution of grad F . grad phi = 0, Adalsteinsson-Sethian 1999, J. Comput. Phys. 148), by the
// closest-point construction: each band cell takes F at its closest surface point
// x - phi(x) grad phi(x) / |grad phi(x)|, interpolated trilinearly from the source cells around
// that point (weights renormalised over the sources). grad phi: central differences, one-sided
// next to clamped cells. One pass, no ordering, parallel over the Active bricks.
//
// The caller must fill F on every cell with |phi| < h (the sources: they surround every surface
// point, since a surface point is within sqrt(3)/2 h of some cell centre); those cells keep
// their values. Every other cell with |phi| < bandWidth in an Active brick is overwritten; cells
// beyond the band are untouched. phi should be a signed distance (call after reinitialize()).
// `scratch` only lends its brick list.
void extendSpeed(const LevelSet& ls, ScalarGrid* speed, ReinitScratch* scratch = nullptr);

}  // namespace corrode
