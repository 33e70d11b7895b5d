#pragma once
// The fluid's staggered (MAC) grid, paper section 3.
//
// The fluid lives in a box with its own frame (fluid -> world through a Transform, identity by
// default). `cells` is the cell-centred grid of pressure, liquid level set and scalars: cell
// (i, j, k) has its centre at cells.cellCenter(i, j, k). The three velocity components live on
// the faces, each on a Grid3 of its own whose origin is shifted half a cell back along its axis:
//
//   u: (nx + 1) x ny x nz, u(i, j, k) on the face between cells (i - 1, j, k) and (i, j, k)
//   v: nx x (ny + 1) x nz
//   w: nx x ny x (nz + 1)
//
// so u.shape().cellCenter(i, j, k) is the position of that face, and Grid3::sample interpolates
// each component trilinearly at any position of the fluid frame.

#include "grid/grid3.h"

namespace corrode {

// Shape of the face grid of component `axis` (0 = u, 1 = v, 2 = w) of a cell grid.
inline GridShape faceShape(const GridShape& cells, int axis) {
    GridShape s = cells;
    s.size[axis] += 1;
    s.origin[axis] -= 0.5f * cells.spacing;
    return s;
}

struct MacGrid {
    GridShape cells;
    ScalarGrid u, v, w;  // m/s, on the faces

    void reset(const GridShape& cellShape) {
        cells = cellShape;
        u.reset(faceShape(cellShape, 0));
        v.reset(faceShape(cellShape, 1));
        w.reset(faceShape(cellShape, 2));
    }
    ScalarGrid& component(int axis) { return axis == 0 ? u : (axis == 1 ? v : w); }
    const ScalarGrid& component(int axis) const { return axis == 0 ? u : (axis == 1 ? v : w); }

    // Velocity at a position of the fluid frame (each component trilinear, clamped at the border).
    Vec3 velocity(const Vec3& p) const { return Vec3(u.sample(p), v.sample(p), w.sample(p)); }
    // Velocity at the centre of cell (i, j, k): the average of its two faces per axis.
    Vec3 cellVelocity(int i, int j, int k) const {
        return 0.5f * Vec3(u.at(i, j, k) + u.at(i + 1, j, k), v.at(i, j, k) + v.at(i, j + 1, k),
                           w.at(i, j, k) + w.at(i, j, k + 1));
    }
};

}  // namespace corrode
