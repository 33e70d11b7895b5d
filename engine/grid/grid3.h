#pragma once
// Dense cell-centred 3D grid in a body's local frame.
//
// Sample (i, j, k) sits at the cell centre  origin + (i + 0.5, j + 0.5, k + 0.5) * spacing,
// where `origin` is the local position of the grid's min corner. Storage is x-fastest:
// index = i + nx * (j + ny * k). The grid owns only its values; its pose in the world belongs
// to the body (see Transform).

#include <algorithm>
#include <cmath>
#include <cstdint>
#include <vector>

#include "core/assert.h"
#include "core/math.h"
#include "core/memory.h"

namespace corrode {

// Geometry of a grid: size in cells, min corner and cell width (metres).
struct GridShape {
    Vec3i size{0};
    Vec3 origin{0.0f};
    float spacing = 1.0f;

    int64_t cellCount() const { return int64_t(size.x) * size.y * size.z; }
    Vec3 cellCenter(int i, int j, int k) const {
        return origin + (Vec3(float(i), float(j), float(k)) + 0.5f) * spacing;
    }
    // Continuous index coordinates: cell centre (i,j,k) maps to (i,j,k).
    Vec3 toIndex(const Vec3& local) const { return (local - origin) / spacing - 0.5f; }
    Vec3 extent() const { return Vec3(size) * spacing; }
    bool contains(int i, int j, int k) const {
        return i >= 0 && j >= 0 && k >= 0 && i < size.x && j < size.y && k < size.z;
    }
    bool operator==(const GridShape& o) const {
        return size == o.size && origin == o.origin && spacing == o.spacing;
    }
};

template <class T>
class Grid3 {
public:
    Grid3() = default;
    explicit Grid3(const GridShape& shape, T fill = T{}) { reset(shape, fill); }
    // Copies get storage of their own advised for huge pages (core/memory.h), like reset().
    Grid3(const Grid3& o) : mShape(o.mShape) { copyValues(o); }
    Grid3& operator=(const Grid3& o) {
        if (this != &o) {
            mShape = o.mShape;
            copyValues(o);
        }
        return *this;
    }
    // A moved-from grid is empty, shape included: code that reuses a grid whose shape matches
    // (extractPieces) must not mistake a moved-from one for storage it can write into.
    Grid3(Grid3&& o) noexcept : mShape(o.mShape), mData(std::move(o.mData)) { o.clearAfterMove(); }
    Grid3& operator=(Grid3&& o) noexcept {
        if (this != &o) {
            mShape = o.mShape;
            mData = std::move(o.mData);
            o.clearAfterMove();
        }
        return *this;
    }

    void reset(const GridShape& shape, T fill = T{}) {
        CORRODE_ASSERT(shape.size.x >= 0 && shape.size.y >= 0 && shape.size.z >= 0, "grid size");
        CORRODE_ASSERT(shape.spacing > 0.0f, "grid spacing");
        mShape = shape;
        reserveLarge(&mData, static_cast<size_t>(shape.cellCount()));
        mData.assign(static_cast<size_t>(shape.cellCount()), fill);
    }
    void fill(T value) { std::fill(mData.begin(), mData.end(), value); }

    // Takes `storage` (capacity of at least shape.cellCount()) as this grid's, with this shape.
    // Values are unspecified (whatever the storage held; zeros past its old size): the caller
    // writes every one. For recycled storage (grid/storage_pool.h), whose pages are already
    // mapped.
    void adopt(const GridShape& shape, std::vector<T>&& storage) {
        CORRODE_ASSERT(shape.size.x >= 0 && shape.size.y >= 0 && shape.size.z >= 0, "grid size");
        CORRODE_ASSERT(shape.spacing > 0.0f, "grid spacing");
        CORRODE_ASSERT(storage.capacity() >= static_cast<size_t>(shape.cellCount()), "storage too small");
        mShape = shape;
        mData = std::move(storage);
        mData.resize(static_cast<size_t>(shape.cellCount()));  // no write when it shrinks
    }
    // Hands over the storage (values and all); the grid is left empty, shape included.
    std::vector<T> releaseStorage() {
        std::vector<T> out = std::move(mData);
        clearAfterMove();
        return out;
    }

    const GridShape& shape() const { return mShape; }
    const Vec3i& size() const { return mShape.size; }
    float spacing() const { return mShape.spacing; }
    int64_t cellCount() const { return mShape.cellCount(); }

    int64_t index(int i, int j, int k) const {
        return int64_t(i) + int64_t(mShape.size.x) * (int64_t(j) + int64_t(mShape.size.y) * k);
    }
    T& at(int i, int j, int k) { return mData[static_cast<size_t>(index(i, j, k))]; }
    const T& at(int i, int j, int k) const { return mData[static_cast<size_t>(index(i, j, k))]; }
    T& operator[](int64_t n) { return mData[static_cast<size_t>(n)]; }
    const T& operator[](int64_t n) const { return mData[static_cast<size_t>(n)]; }

    // Value with indices clamped to the grid (constant extrapolation past the border).
    const T& clamped(int i, int j, int k) const {
        i = std::clamp(i, 0, mShape.size.x - 1);
        j = std::clamp(j, 0, mShape.size.y - 1);
        k = std::clamp(k, 0, mShape.size.z - 1);
        return at(i, j, k);
    }

    // Trilinear interpolation at a local position; clamped at the border.
    T sample(const Vec3& local) const {
        const Vec3 g = mShape.toIndex(local);
        const Vec3 f = glm::floor(g);
        const int i = int(f.x), j = int(f.y), k = int(f.z);
        const float tx = g.x - f.x, ty = g.y - f.y, tz = g.z - f.z;
        auto lerp = [](const T& a, const T& b, float t) { return a + (b - a) * t; };
        const T c00 = lerp(clamped(i, j, k), clamped(i + 1, j, k), tx);
        const T c10 = lerp(clamped(i, j + 1, k), clamped(i + 1, j + 1, k), tx);
        const T c01 = lerp(clamped(i, j, k + 1), clamped(i + 1, j, k + 1), tx);
        const T c11 = lerp(clamped(i, j + 1, k + 1), clamped(i + 1, j + 1, k + 1), tx);
        return lerp(lerp(c00, c10, ty), lerp(c01, c11, ty), tz);
    }

    std::vector<T>& data() { return mData; }
    const std::vector<T>& data() const { return mData; }

private:
    void copyValues(const Grid3& o) {
        reserveLarge(&mData, o.mData.size());
        mData.assign(o.mData.begin(), o.mData.end());
    }

    void clearAfterMove() {
        mShape = GridShape{};
        mData.clear();
    }

    GridShape mShape;
    std::vector<T> mData;
};

using ScalarGrid = Grid3<float>;

// Central-difference gradient of a scalar grid at cell (i,j,k), one-sided at the border.
inline Vec3 gradientAt(const ScalarGrid& g, int i, int j, int k) {
    const Vec3i n = g.size();
    auto d = [&](int axis) {
        Vec3i lo(i, j, k), hi(i, j, k);
        lo[axis] = std::max(lo[axis] - 1, 0);
        hi[axis] = std::min(hi[axis] + 1, n[axis] - 1);
        const int span = hi[axis] - lo[axis];
        if (span == 0) return 0.0f;
        return (g.at(hi.x, hi.y, hi.z) - g.at(lo.x, lo.y, lo.z)) / (float(span) * g.spacing());
    };
    return Vec3(d(0), d(1), d(2));
}

// Gradient at a local position: central differences of trilinear samples, half a cell apart.
inline Vec3 gradient(const ScalarGrid& g, const Vec3& local) {
    const float h = 0.5f * g.spacing();
    return Vec3(g.sample(local + Vec3(h, 0, 0)) - g.sample(local - Vec3(h, 0, 0)),
                g.sample(local + Vec3(0, h, 0)) - g.sample(local - Vec3(0, h, 0)),
                g.sample(local + Vec3(0, 0, h)) - g.sample(local - Vec3(0, 0, h))) /
           (2.0f * h);
}

// Unit normal (gradient direction) at a local position; +Y when the gradient vanishes.
inline Vec3 normal(const ScalarGrid& g, const Vec3& local) {
    const Vec3 n = gradient(g, local);
    const float len = glm::length(n);
    return len > 1e-12f ? n / len : Vec3(0, 1, 0);
}

}  // namespace corrode
