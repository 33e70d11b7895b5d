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

}  // namespace corrode
