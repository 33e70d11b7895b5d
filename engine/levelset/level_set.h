#pragma once
// A solid's level set: a dense cell-centred signed-distance grid (metres, phi < 0 inside) with
// brick flags that follow the surface.
//
// Conventions shared by every level-set tool in engine/levelset and engine/mesh:
// - Inside the narrow band (|phi| < bandCells * h) phi is a signed distance. Outside the band
//   values are clamped to +-bandCells * h but keep the correct sign, so inside/outside queries,
//   volume and connected components work on the whole grid.
// - BrickMask::Active marks bricks that hold band cells (after updateActiveBricks); solvers visit
//   only those. BrickMask::Dirty marks bricks whose phi changed and that must be re-meshed; the
//   mesher clears it.
// - The grid's outermost layer of cells should be outside (phi > 0) so meshes close; shapes are
//   built with at least bandCells of padding.

#include "grid/bricks.h"
#include "grid/grid3.h"

namespace corrode {

struct LevelSet {
    ScalarGrid phi;
    BrickMask bricks;
    float bandCells = 4.0f;  // half-width of the narrow band, in cells

    LevelSet() = default;
    explicit LevelSet(const GridShape& shape, float band = 4.0f) { reset(shape, band); }

    void reset(const GridShape& shape, float band = 4.0f) {
        bandCells = band;
        phi.reset(shape, band * shape.spacing);
        bricks.reset(shape.size);
        bricks.setAll(BrickMask::Dirty);
    }
    float spacing() const { return phi.spacing(); }
    float bandWidth() const { return bandCells * phi.spacing(); }  // metres
    const GridShape& shape() const { return phi.shape(); }

    // Marks Active the bricks holding a cell with |phi| < bandWidth, and clears it elsewhere.
    void updateActiveBricks() {
        const float w = bandWidth();
        for (int64_t b = 0; b < bricks.brickCount(); ++b) {
            Vec3i lo, hi;
            bricks.cellRange(b, &lo, &hi);
            bool near = false;
            for (int k = lo.z; k < hi.z && !near; ++k)
                for (int j = lo.y; j < hi.y && !near; ++j)
                    for (int i = lo.x; i < hi.x; ++i)
                        if (std::abs(phi.at(i, j, k)) < w) {
                            near = true;
                            break;
                        }
            if (near) bricks.set(b, BrickMask::Active);
            else bricks.clear(b, BrickMask::Active);
        }
    }
};

}  // namespace corrode
