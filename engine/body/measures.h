#pragma once
// Rigid-body properties of a solid from its level set and co-located density (Wojtan et al.
// 2007, section 4.2, eqs 3-5): volume, mass, centre of mass and inertia tensor. Everything is in
// the body's local frame (the grids' frame), SI units, accumulated in double precision per brick
// and summed in brick order, so results are bitwise identical for any thread count. The
// per-brick sums can be kept (MassCache): after a step that moved the surface in a few bricks,
// only those are summed again, and the result is bitwise what a full computation gives.
//
// Two ways to count a cell:
// - VolumeMethod::CellCount, the paper's: a cell is in D when phi < 0 and counts fully
//   (dV = h^3 per inside cell). Off by up to half a cell layer over the surface: O(h / size),
//   measured at 64^3 0.3 % for spheres and up to 4 % for boxes whose faces sit near cell
//   centres.
// - VolumeMethod::SubCell: each cell counts with a weight w(phi) from a smoothed step of
//   half-width 1.5 h (cellOccupancy). With a sin-smoothed step H_e of half-width e (Osher &
//   Fedkiw), the sum of H_e(-phi) over cells is exact for a flat surface at any offset against the
//   grid when e is a multiple of h/2 from h on (the kernel's spectrum vanishes at the grid
//   frequencies), but it is biased by +2 A' * 0.0327 e^2 (A' = dArea/dOffset: curvature, and
//   above all sharp edges): +0.3 % for a box at 64^3. The bias is linear in e^2, so the
//   combination w = 1.8 H_h(-phi) - 0.8 H_1.5h(-phi) cancels it (1.8 * 1 - 0.8 * 2.25 = 0) and
//   keeps the flat-surface exactness. Volume measured at 64^3: spheres < 0.001 %, boxes with
//   sharp edges < 0.03 % (axis-aligned at any sub-cell offset, or rotated)
//   (tests/engine/body/measures_test.cpp). The weights overshoot slightly (w in [-0.051, 1.051]
//   near the surface): they are quadrature weights, not fractions. No per-cell self-inertia
//   (rho h^5 / 6) is added: with smooth weights the midpoint sum of w rho r^2 is already a
//   high-order quadrature, and adding it measured worse (+0.057 % on a 64^3 sphere, against
//   0.0005 % without). Inertia errors at 64^3: spheres < 0.001 %, boxes < 0.1 %. It needs phi
//   to be a signed distance within 1.5 h of the surface (the LevelSet band); after a lossy
//   redistancing the accuracy follows that of phi.

#include <cmath>
#include <cstdint>
#include <vector>

#include "core/math.h"
#include "grid/grid3.h"
#include "levelset/level_set.h"

namespace corrode {

enum class VolumeMethod : uint8_t { CellCount, SubCell };

// Half-width of the sub-cell weights' support, in cells: cells with |phi| >= 1.5 h weigh 0 or 1.
constexpr float kOccupancyWidthCells = 1.5f;

// Sin-smoothed step H_e(x) of half-width e: 0 for x <= -e, 1 for x >= e, C1 in between.
inline float smoothStep(float x, float e) {
    if (x <= -e) return 0.0f;
    if (x >= e) return 1.0f;
    const float s = x / e;
    return 0.5f * (1.0f + s + std::sin(float(kPi) * s) * float(1.0 / kPi));
}

// Weight of a cell for the sub-cell method: 1.8 H_h(-phi) - 0.8 H_1.5h(-phi) (see above); 1 for
// phi <= -1.5 h, 0 for phi >= 1.5 h, 0.5 at phi = 0, w(phi) + w(-phi) = 1.
inline float cellOccupancy(float phi, float h) {
    const float eps = kOccupancyWidthCells * h;
    if (phi <= -eps) return 1.0f;
    if (phi >= eps) return 0.0f;
    return 1.8f * smoothStep(-phi, h) - 0.8f * smoothStep(-phi, kOccupancyWidthCells * h);
}

struct MassProperties {
    double volume = 0.0;           // m^3
    double mass = 0.0;             // kg
    Vec3d centerOfMass{0.0};       // m, local frame (eq 4); the grid centre when mass is 0
    Mat3d inertia{0.0};            // kg m^2, about the centre of mass, local axes (eq 5)
    int64_t insideCells = 0;       // cells with phi < 0 (the paper's D), for either method
};

// Sums over the weighted cells of one brick, relative to the grid centre (which keeps the second
// moments well conditioned).
struct MassMoments {
    double weight = 0.0;  // sum of w (cells)
    double mass = 0.0;    // sum of w rho
    double mx = 0.0, my = 0.0, mz = 0.0;                                      // sum of w rho r
    double sxx = 0.0, syy = 0.0, szz = 0.0, sxy = 0.0, sxz = 0.0, syz = 0.0;  // sum w rho r r^T
    int64_t inside = 0;

    MassMoments& operator+=(const MassMoments& o) {
        weight += o.weight;
        mass += o.mass;
        mx += o.mx;
        my += o.my;
        mz += o.mz;
        sxx += o.sxx;
        syy += o.syy;
        szz += o.szz;
        sxy += o.sxy;
        sxz += o.sxz;
        syz += o.syz;
        inside += o.inside;
        return *this;
    }
};

// Per-brick moments of one solid, kept between updates (a body's derived state: never saved,
// rebuilt by the first update).
struct MassCache {
    std::vector<MassMoments> bricks;  // per brick of the level set
    GridShape shape;
    VolumeMethod method = VolumeMethod::SubCell;
    bool valid = false;
};

// Volume (m^3) only; no density needed.
double computeVolume(const LevelSet& levelSet, VolumeMethod method);

// Eqs 3-5 with `density` (kg/m^3, same GridShape as the level set).
MassProperties computeMassProperties(const LevelSet& levelSet, const ScalarGrid& density,
                                     VolumeMethod method);

// The same, summing again only the bricks in `changed` (the only ones whose phi or density
// changed since the cache was filled) when *cache is valid for this grid and method; every brick
// otherwise (also when `changed` is null). Bitwise equal to computeMassProperties.
MassProperties updateMassProperties(const LevelSet& levelSet, const ScalarGrid& density,
                                    VolumeMethod method, const std::vector<int64_t>* changed,
                                    MassCache* cache);

// Filling a cache row by row where the grids are written (extractPieces measures each piece as
// it crops it, while each row is still in cache): prepareMassCache sizes *cache for this level
// set and method (valid = false); then each brick's moments start from MassMoments{}, and
// addRowMoments adds row (j, k) (phiRow and densityRow point at its cell 0) to the bricks it
// crosses, rowBricks[0 .. bricks().x) (the bricks (bi, j / kBrickSize, k / kBrickSize)), the rows
// of a brick given in order of k, then j. That is exactly how updateMassProperties sums a
// brick, so once every brick is filled and valid is set, the cache gives bitwise what
// computeMassProperties gives. Different bricks may be filled in parallel.
void prepareMassCache(const LevelSet& levelSet, VolumeMethod method, MassCache* cache);
void addRowMoments(const MassCache& cache, const float* phiRow, const float* densityRow, int j,
                   int k, MassMoments* rowBricks);

// Inertia tensor expressed in rotated axes: R I R^T (local -> world with the body's rotation).
Mat3d rotateInertia(const Mat3d& inertia, const Mat3d& rotation);
Mat3d rotateInertia(const Mat3d& inertia, const Quat& rotation);

}  // namespace corrode
