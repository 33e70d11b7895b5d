#pragma once
// Filling a solid's level set from an SDF shape (paper 4.1: one level set per solid, on its own
// grid). Grids are cell-centred (grid/grid3.h); phi follows the LevelSet conventions
// (levelset/level_set.h): signed distance in the band, clamped to +-bandCells * h beyond it.

#include "grid/grid3.h"
#include "levelset/level_set.h"
#include "model/aabb.h"
#include "model/sdf.h"

namespace corrode {

// Cells of padding fitGridShape leaves on every side of the shape's bounds: ceil(bandCells) + 1,
// so the band fits inside the grid and the outermost layer of cells is outside.
int paddingCells(float bandCells);

// The smallest `resolution` a body's grid may have (scene files and World::addBody check it):
// twice the padding plus 2 cells, so that the shape gets at least 2 cells.
int minResolution(float bandCells);

// A cubic-celled grid around `bounds` (finite, non-empty): `resolution` cells along the longest
// axis of the grid, counting the padding (so resolution = 64 gives a grid 64 cells long on that
// axis), and paddingCells(bandCells) cells of margin on every side; the shorter axes get as many
// cells as the bounds need plus the same margin, and the bounds sit centred in the grid.
// Requires resolution > 2 * paddingCells(bandCells) (asserted; validate user input first).
GridShape fitGridShape(const Aabb& bounds, int resolution, float bandCells);

// Resets *out to `shape` and band `bandCells`, fills phi = clamp(sdf(cell centre), -w, w) with
// w = bandCells * h, in parallel over z slices, and marks the band's bricks Active (all Dirty).
void buildLevelSet(const Sdf& sdf, const GridShape& shape, float bandCells, LevelSet* out);

}  // namespace corrode
