#include "levelset/level_set_fill.h"

#include <algorithm>

#include "core/parallel.h"

namespace corrode {

void fillFromSdf(const std::function<float(const Vec3&)>& sdf, LevelSet* ls) {
    const GridShape& s = ls->shape();
    const float w = ls->bandWidth();
    ScalarGrid& phi = ls->phi;
    // One task per z-slab: each cell is written by exactly one task.
    parallelFor(0, s.size.z, 1, [&](int64_t k0, int64_t k1) {
        for (int k = int(k0); k < int(k1); ++k)
            for (int j = 0; j < s.size.y; ++j)
                for (int i = 0; i < s.size.x; ++i)
                    phi.at(i, j, k) = std::clamp(sdf(s.cellCenter(i, j, k)), -w, w);
    });
    ls->updateActiveBricks();
    ls->bricks.setAll(BrickMask::Dirty);
}

}  // namespace corrode
