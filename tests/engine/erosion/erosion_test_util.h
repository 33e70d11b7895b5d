#pragma once
// Helpers shared by the erosion tests: level sets from analytic SDF lambdas, a thread-count guard.

#include <algorithm>
#include <cmath>

#include "core/parallel.h"
#include "levelset/level_set.h"

namespace corrode {
namespace erosiontest {

// Restores the thread count when a test changes it.
using ThreadGuard = ScopedThreadCount;  // restores the thread count on exit

// phi = clamp(sdf(cell centre), -w, w), Active bricks updated.
template <class SdfFn>
LevelSet makeLevelSet(const GridShape& shape, const SdfFn& sdf, float band = 4.0f) {
    LevelSet ls(shape, band);
    const float w = ls.bandWidth();
    for (int k = 0; k < shape.size.z; ++k)
        for (int j = 0; j < shape.size.y; ++j)
            for (int i = 0; i < shape.size.x; ++i)
                ls.phi.at(i, j, k) = std::clamp(sdf(shape.cellCenter(i, j, k)), -w, w);
    ls.updateActiveBricks();
    return ls;
}

inline GridShape gridOf(const Vec3i& n, float h) { return GridShape{n, Vec3(0.0f), h}; }

}  // namespace erosiontest
}  // namespace corrode
