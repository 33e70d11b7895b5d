#pragma once
// Fills a LevelSet from an analytic signed-distance function. A small helper for tests and simple
// scenes; the full primitive / CSG library lives in engine/model.

#include <functional>

#include "core/math.h"
#include "levelset/level_set.h"

namespace corrode {

// Sets phi(i,j,k) = clamp(sdf(cellCentre(i,j,k)), -bandWidth, +bandWidth) for every cell, then
// updates the Active bricks and marks every brick Dirty. `sdf` takes a position in the grid's
// local frame (metres) and returns a signed distance in metres, negative inside. The grid shape
// and bandCells of `ls` must already be set (LevelSet::reset).
void fillFromSdf(const std::function<float(const Vec3&)>& sdf, LevelSet* ls);

}  // namespace corrode
