#include "model/build.h"

#include <algorithm>
#include <cmath>

#include "core/assert.h"
#include "core/parallel.h"

namespace corrode {

int paddingCells(float bandCells) { return int(std::ceil(bandCells)) + 1; }

int minResolution(float bandCells) { return 2 * paddingCells(bandCells) + 2; }

GridShape fitGridShape(const Aabb& bounds, int resolution, float bandCells) {
    CORRODE_ASSERT(bounds.finite() && !bounds.empty(), "fitGridShape needs finite, non-empty bounds");
    const int pad = paddingCells(bandCells);
    CORRODE_ASSERT(resolution > 2 * pad, "resolution must exceed twice the padding");
    const Vec3 ext = bounds.extent();
    const float longest = std::max(ext.x, std::max(ext.y, ext.z));
    CORRODE_ASSERT(longest > 0.0f, "bounds have zero extent");
    GridShape s;
    s.spacing = longest / float(resolution - 2 * pad);
    for (int ax = 0; ax < 3; ++ax) {
        // Cells the bounds need on this axis (the longest gets exactly resolution - 2 pad).
        const int inner = ext[ax] == longest
                              ? resolution - 2 * pad
                              : std::max(1, int(std::ceil(ext[ax] / s.spacing - 1e-4f)));
        s.size[ax] = inner + 2 * pad;
        s.origin[ax] = bounds.center()[ax] - 0.5f * float(s.size[ax]) * s.spacing;
    }
    return s;
}

void buildLevelSet(const Sdf& sdf, const GridShape& shape, float bandCells, LevelSet* out) {
    out->reset(shape, bandCells);
    const float w = out->bandWidth();
    ScalarGrid& phi = out->phi;
    parallelFor(0, shape.size.z, 1, [&](int64_t k0, int64_t k1) {
        for (int k = int(k0); k < int(k1); ++k)
            for (int j = 0; j < shape.size.y; ++j)
                for (int i = 0; i < shape.size.x; ++i)
                    phi.at(i, j, k) = std::clamp(sdf.eval(shape.cellCenter(i, j, k)), -w, w);
    });
    out->updateActiveBricks();
}

}  // namespace corrode
