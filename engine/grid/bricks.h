#pragma once
// Brick bookkeeping over a dense grid: the grid is cut into kBrickSize^3 bricks, and each brick
// carries flags saying whether it holds part of the surface band (Active) and whether its values
// changed since the flag was last cleared (Dirty). Solvers visit only active bricks, so the cost
// of a step follows the moving surface, not the volume; the mesher re-meshes only dirty bricks.

#include <cstdint>
#include <vector>

#include "core/math.h"
#include "grid/grid3.h"

namespace corrode {

constexpr int kBrickSize = 8;

class BrickMask {
public:
    enum Flag : uint8_t { Active = 1, Dirty = 2 };

    BrickMask() = default;
    explicit BrickMask(const Vec3i& cells) { reset(cells); }

    void reset(const Vec3i& cells);
    const Vec3i& bricks() const { return mBricks; }
    int64_t brickCount() const { return int64_t(mBricks.x) * mBricks.y * mBricks.z; }

    int64_t brickIndex(int bi, int bj, int bk) const {
        return bi + int64_t(mBricks.x) * (bj + int64_t(mBricks.y) * bk);
    }
    Vec3i brickCoord(int64_t b) const {
        return Vec3i(int(b % mBricks.x), int((b / mBricks.x) % mBricks.y),
                     int(b / (int64_t(mBricks.x) * mBricks.y)));
    }
    // Cell range [lo, hi) of brick b, clipped to the grid.
    void cellRange(int64_t b, Vec3i* lo, Vec3i* hi) const;

    uint8_t flags(int64_t b) const { return mFlags[size_t(b)]; }
    bool active(int64_t b) const { return mFlags[size_t(b)] & Active; }
    bool dirty(int64_t b) const { return mFlags[size_t(b)] & Dirty; }
    void set(int64_t b, uint8_t f) { mFlags[size_t(b)] |= f; }
    void clear(int64_t b, uint8_t f) { mFlags[size_t(b)] &= uint8_t(~f); }
    void setAll(uint8_t f);
    void clearAll(uint8_t f);
    // Marks dirty every brick touching the cell box [lo, hi] (inclusive), clipped to the grid.
    void markDirtyCells(const Vec3i& lo, const Vec3i& hi);

    // Indices of bricks with all bits of `f` set, in increasing order.
    std::vector<int64_t> list(uint8_t f) const;
    int64_t count(uint8_t f) const;

private:
    Vec3i mCells{0};
    Vec3i mBricks{0};
    std::vector<uint8_t> mFlags;
};

// A box of cells [lo, hi) in grid indices; empty when any hi <= lo.
struct CellBox {
    Vec3i lo{0}, hi{0};
    bool empty() const { return hi.x <= lo.x || hi.y <= lo.y || hi.z <= lo.z; }
    void add(int i, int j, int k) {
        if (empty()) {
            lo = Vec3i(i, j, k);
            hi = lo + 1;
        } else {
            lo = glm::min(lo, Vec3i(i, j, k));
            hi = glm::max(hi, Vec3i(i + 1, j + 1, k + 1));
        }
    }
    void merge(const CellBox& o) {
        if (o.empty()) return;
        if (empty()) *this = o;
        else {
            lo = glm::min(lo, o.lo);
            hi = glm::max(hi, o.hi);
        }
    }
};

// Calls fn(q) for brick b and each of its 26 neighbours that lies inside the grid (z, then y,
// then x ascending): the bricks whose cells are within one brick of b's.
template <class Fn>
void forEachBrickAround(const BrickMask& mask, int64_t b, Fn&& fn) {
    const Vec3i c = mask.brickCoord(b), nb = mask.bricks();
    for (int dz = -1; dz <= 1; ++dz)
        for (int dy = -1; dy <= 1; ++dy)
            for (int dx = -1; dx <= 1; ++dx) {
                const Vec3i q = c + Vec3i(dx, dy, dz);
                if (q.x < 0 || q.y < 0 || q.z < 0 || q.x >= nb.x || q.y >= nb.y || q.z >= nb.z)
                    continue;
                fn(mask.brickIndex(q.x, q.y, q.z));
            }
}

}  // namespace corrode
