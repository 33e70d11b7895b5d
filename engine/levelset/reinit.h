#pragma once
// Reinitialization (redistancing): makes phi a signed distance again inside the narrow band
// without moving its zero crossing, clamps it to +-bandWidth outside, and re-tracks the band.
//
// Sources: Sethian 1999 ("Level Set Methods and Fast Marching Methods", ch. 8) and Osher-Fedkiw
// 2003 (ch. 7): interface cells are initialised from the zero crossings and kept fixed, then the
// eikonal equation |grad phi| = 1 is solved outward and inward from them with the Godunov upwind
// update, second order where two upwind cells are known (Sethian 1999 sec. 8.4). Instead of a
// fast-marching heap the discrete equations are solved by Jacobi iteration over the band's bricks
// (as in the fast iterative method, Jeong-Whitaker 2008), started from the current field: after
// a small advection step phi is already close to a distance, so few sweeps are needed, every
// sweep is vectorized across brick rows and parallel over bricks, and the result does not depend
// on the thread count.
//
// Steps (h = cell width, w = bandCells * h, units metres):
//  1. Interface cells (a 6-neighbour has the other sign): each gets a distance estimate
//     d = |phi| / |grad phi|, with |grad phi| from the one-sided differences toward the interface
//     (per axis the steeper side; across a sign change (|phi_c| + |phi_n|) / h, so with crossings
//     on every axis d is the distance to the plane through the linearly interpolated edge
//     crossings, h / sqrt(sum_a 1/t_a^2), as in OpenVDB's FastSweeping). The two cells of each
//     crossing edge are then scaled by one common factor  s_e = (d_c + d_n) / (|phi_c| + |phi_n|)
//     (a cell averages s_e over its crossing edges): this restores the distance scale but keeps
//     each edge's crossing fraction where the factors agree. Writing phi = d directly would move
//     curved crossings a little on every pass (inside and outside estimates are biased in
//     opposite directions, a slow curvature flow). Exact for planes, so plates keep their
//     thickness. These cells stay fixed below.
//  2. Every other cell of the band's bricks: Jacobi sweeps of the Godunov update,
//     sum_a alpha_a (u - beta_a)^2 = h^2 over the upwind axes (alpha = 1, beta = u1 first order;
//     alpha = 9/4, beta = (4 u1 - u2) / 3 second order), u = |phi|, keeping each cell's sign
//     (no cell changes sign, so no crossing moves), clamped to w. A row is swept again only while
//     a value its update reads changes by more than kReinitTolerance * h; after
//     ceil(bandCells) sweeps (by then every cell within bandCells - 1 of the surface has heard
//     from the interface), only by more than kReinitSettleCells * h / 2, so sweeping goes on
//     only where cells still move (a warm field, e.g. after one advection step, needs 3 sweeps
//     for bandCells 3 and then a few thousand rows one or two more; a field far from a
//     distance runs to convergence). Sweeping ends once no cell moves by more than
//     kReinitSettleCells * h.
//  3. The bricks visited are the Active bricks plus any neighbour brick whose face cells came
//     within w - h / sqrt(3) of the surface (where the band spills over after the surface moved;
//     checked on every brick after the first sweep, then on the bricks that changed); a brick
//     added is swept in full from the next sweep on. Active flags are rebuilt
//     exactly as LevelSet::updateActiveBricks() would set them (a brick is Active iff it holds a
//     cell with |phi| < w), from those bricks only, so the cost follows the band, not the
//     volume. Bricks where a write changed a value (the starting field, a sweep, the clamp of a
//     brick added) are marked Dirty.
//
// Preconditions: Active flags are current on entry (no cell with |phi| < w or a sign change lies
// in a brick that is not Active: after updateActiveBricks(), or a previous reinitialize()
// followed by advectNormal()), and 1 <= bandCells <= 8.

#include <cstdint>
#include <vector>

#include "levelset/level_set.h"

namespace corrode {

// A row is swept again only while a value it reads changes by more than this many cells.
constexpr float kReinitTolerance = 1e-4f;
// After ceil(bandCells) sweeps, a row is swept again only while a value it reads moved by more
// than half this many cells, and sweeping stops once no cell moved by more than this many cells
// in the last sweep (a field already near a distance, as after an advection step: the remaining
// difference to the converged values is below about this size in the outermost cell layer of
// the band and a few thousandths of a cell nearer the surface, below the scheme's own O(h) error
// of a few hundredths of a cell; measured on the benchmarks' sphere at 128^3 over 20 steps: 0.048
// and 0.004 cells). Fields far from a distance run to convergence.
constexpr float kReinitSettleCells = 0.05f;

// Buffers kept between calls so that reinitialization does not allocate once warm. One scratch
// per concurrent caller; it holds no state that survives a call.
struct ReinitScratch {
    std::vector<int64_t> bricks;     // bricks visited: the Active ones (increasing), then the
                                     // bricks the band spilled into, in the order added
    std::vector<int32_t> slotOf;     // per brick: slot in the per-slot buffers, or -1
    std::vector<int64_t> added;      // bricks the band spills into in this sweep
    std::vector<int32_t> faceSlot;   // per slot: the slots across its 6 faces, or -1
    std::vector<uint64_t> dirty;     // per slot: rows (bit y + 8 z) to sweep next
    std::vector<uint64_t> next;      // per slot: rows marked during this sweep
    std::vector<uint64_t> commitRows;  // per slot: rows whose values changed this sweep
    std::vector<uint64_t> ifaceRows;   // per slot: rows holding interface cells
    std::vector<uint64_t> clampRows;   // per Active slot: rows holding cells past the band
    std::vector<uint64_t> liveRows;    // per slot: rows known to need sweeping (not screened)
    std::vector<float> ifaceValue;     // per Active slot: interface cells' new values
    std::vector<float> old;          // per slot, 512 cells: phi on entry (on the rows in
                                     // ifaceRows only, all of a slot the band spilled into)
    std::vector<float> out;          // per slot: the sweep's result
    std::vector<float> fixed;        // per Active slot: 1 for interface cells, else 0 (set
                                     // on the rows in ifaceRows only)
    std::vector<float> slotChange;   // per slot: largest change in the last sweep (cells)
    std::vector<uint8_t> slotFlags;  // per slot: bit 0 band cell present, bit 1 a cell changed
    std::vector<uint8_t> spillFaces; // per slot: faces (bit f) the band spills across
    int sweeps = 0;                  // Jacobi sweeps run by the last call (for tests/benchmarks)
    // Optional input, per brick of the grid (empty: none). A non-zero brick that is not Active
    // is held: its phi is read as it is (a neighbour's values across a face) and it is never
    // visited, swept or added where the band spills. A partial redistancing (the Active flags
    // narrowed to the bricks that moved) holds the rest of the band, which is already a
    // distance, so that the band does not spill into it and its interface cells stay put.
    std::vector<uint8_t> held;
    // Optional input: at most this many Jacobi sweeps (0: no limit). A re-track between the
    // shifts of one advection (advect.h, AdvectScheme::NormalShift) stops after ceil(bandCells)
    // sweeps: by then every band cell has heard from the interface, and the redistancing that
    // follows the whole motion settles the rest.
    int sweepLimit = 0;
};

// Reinitializes ls->phi in place (see the file comment). Uses `scratch` when given, else a
// per-thread scratch.
void reinitialize(LevelSet* ls, ReinitScratch* scratch = nullptr);

// Grows (and writes once, mapping their pages) the scratch's per-slot buffers for `slots` visited
// bricks, so that a later call visiting at most that many allocates and faults nothing: a body's
// first redistancing otherwise maps them in its frame (the sand castle's first erosion
// redistancing: ~40% of the page faults of its first second of erosion). The buffers only grow.
void reserveReinitScratch(int64_t slots, ReinitScratch* scratch);

}  // namespace corrode
