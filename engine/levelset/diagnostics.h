#pragma once
// Health checks of a level set (after OpenVDB's tools/Diagnostics.h checkLevelSet): an empty
// string when the field follows the conventions of level_set.h, otherwise one line per problem,
// each naming what is wrong, where, and how much. For tests and debug builds; it visits the
// whole grid, so it is not for the hot path.
//
// Checks (h = cell width, w = bandCells * h):
//  - grid and brick mask sizes agree;
//  - every value is finite (reports the first bad cell and the count);
//  - clamping: no |phi| > w (values beyond the band must be clamped to +-w), and no sign change
//    between two cells that are both clamped (a surface with no band around it);
//  - Active flags: no band cell (|phi| < w) in a brick that is not Active;
//  - band thickness: bandCells >= 2, and every interface cell (a 6-neighbour has the other sign)
//    has its same-sign neighbours inside the band, i.e. at least two band cells on each side of
//    the interface;
//  - signed distance: |grad phi| within [1 - gradTolerance, 1 + gradTolerance] (default 0.5) for non-interface band cells with
//    |phi| < w - h/2, using the upwind (Godunov) norm of |phi|, sqrt(sum_axes max(u - u_min,0)^2)/h,
//    which is exactly 1 for a signed distance to a plane and stays meaningful on the medial axis.
//    Fails when more than 1% of those cells are out of range (a few ridge cells are normal).

#include <string>

#include "levelset/level_set.h"

namespace corrode {

// gradTolerance: the eikonal tolerance above; the default suits any healthy field after motion,
// the reinitialization tests ask for much tighter right after a redistancing.
std::string checkLevelSet(const LevelSet& ls, float gradTolerance = 0.5f);

}  // namespace corrode
