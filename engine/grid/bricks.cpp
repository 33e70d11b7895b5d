#include "grid/bricks.h"

#include <algorithm>

namespace corrode {

void BrickMask::reset(const Vec3i& cells) {
    mCells = cells;
    mBricks = (cells + (kBrickSize - 1)) / kBrickSize;
    mFlags.assign(size_t(brickCount()), 0);
}

void BrickMask::cellRange(int64_t b, Vec3i* lo, Vec3i* hi) const {
    const Vec3i c = brickCoord(b);
    *lo = c * kBrickSize;
    *hi = glm::min(*lo + kBrickSize, mCells);
}

void BrickMask::setAll(uint8_t f) {
    for (auto& x : mFlags) x |= f;
}

void BrickMask::clearAll(uint8_t f) {
    for (auto& x : mFlags) x &= uint8_t(~f);
}

void BrickMask::markDirtyCells(const Vec3i& lo, const Vec3i& hi) {
    const Vec3i l = glm::max(lo, Vec3i(0)) / kBrickSize;
    const Vec3i h = glm::min(hi, mCells - 1) / kBrickSize;
    for (int k = l.z; k <= h.z; ++k)
        for (int j = l.y; j <= h.y; ++j)
            for (int i = l.x; i <= h.x; ++i) set(brickIndex(i, j, k), Dirty);
}

std::vector<int64_t> BrickMask::list(uint8_t f) const {
    std::vector<int64_t> out;
    for (int64_t b = 0; b < brickCount(); ++b)
        if ((mFlags[size_t(b)] & f) == f) out.push_back(b);
    return out;
}

int64_t BrickMask::count(uint8_t f) const {
    return std::count_if(mFlags.begin(), mFlags.end(), [f](uint8_t x) { return (x & f) == f; });
}

}  // namespace corrode
