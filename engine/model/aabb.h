#pragma once
// Axis-aligned bounding box in a body's local frame (metres). An empty box has min > max; an
// unbounded one (a half-space) has infinite components.

#include <cmath>
#include <limits>

#include "core/math.h"

namespace corrode {

struct Aabb {
    Vec3 min{std::numeric_limits<float>::infinity()};
    Vec3 max{-std::numeric_limits<float>::infinity()};

    static Aabb everything() {
        const float inf = std::numeric_limits<float>::infinity();
        return Aabb{Vec3(-inf), Vec3(inf)};
    }
    bool empty() const { return min.x > max.x || min.y > max.y || min.z > max.z; }
    bool finite() const {
        return std::isfinite(min.x) && std::isfinite(min.y) && std::isfinite(min.z) &&
               std::isfinite(max.x) && std::isfinite(max.y) && std::isfinite(max.z);
    }
    Vec3 center() const { return 0.5f * (min + max); }
    Vec3 extent() const { return max - min; }
    void expand(const Vec3& p) {
        min = glm::min(min, p);
        max = glm::max(max, p);
    }
    Aabb padded(float r) const { return empty() ? *this : Aabb{min - Vec3(r), max + Vec3(r)}; }
    bool contains(const Vec3& p) const {
        return p.x >= min.x && p.y >= min.y && p.z >= min.z && p.x <= max.x && p.y <= max.y &&
               p.z <= max.z;
    }
};

// Smallest box holding both.
inline Aabb mergedBounds(const Aabb& a, const Aabb& b) {
    return Aabb{glm::min(a.min, b.min), glm::max(a.max, b.max)};
}
// Overlap of both (empty() when they are disjoint).
inline Aabb overlapBounds(const Aabb& a, const Aabb& b) {
    return Aabb{glm::max(a.min, b.min), glm::min(a.max, b.max)};
}

}  // namespace corrode
