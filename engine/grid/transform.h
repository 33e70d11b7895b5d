#pragma once
// A similarity transform (uniform scale, rotation, translation) from a body's local frame to the
// world: world = translation + rotation * (scale * local). Paper 4.1: each solid's grids have
// their own resolution and pose; rigid motion changes the pose, never the grids.

#include <limits>

#include "core/math.h"

namespace corrode {

struct Transform {
    Vec3 translation{0.0f};
    Quat rotation{1.0f, 0.0f, 0.0f, 0.0f};  // unit quaternion (w, x, y, z)
    float scale = 1.0f;                      // uniform, > 0

    Vec3 toWorld(const Vec3& local) const { return translation + rotation * (scale * local); }
    Vec3 toLocal(const Vec3& world) const {
        return (glm::inverse(rotation) * (world - translation)) / scale;
    }
    // Directions (no translation, no scale): normals keep unit length.
    Vec3 dirToWorld(const Vec3& local) const { return rotation * local; }
    Vec3 dirToLocal(const Vec3& world) const { return glm::inverse(rotation) * world; }

    // 4x4 column-major matrix for renderers.
    glm::mat4 matrix() const {
        glm::mat4 m = glm::mat4_cast(rotation);
        m[0] *= scale;
        m[1] *= scale;
        m[2] *= scale;
        m[3] = glm::vec4(translation, 1.0f);
        return m;
    }
};

// The axis-aligned box around the 8 corners of the box [lo, hi], each mapped by f (a Vec3 -> Vec3
// function): the box of a body's local box in the world, or in another body's frame. The one
// place that does this (bounds, broad phases, quick rejects).
template <class F>
void mapBoxCorners(const Vec3& lo, const Vec3& hi, const F& f, Vec3* outLo, Vec3* outHi) {
    Vec3 mn(std::numeric_limits<float>::max()), mx(-std::numeric_limits<float>::max());
    for (int c = 0; c < 8; ++c) {
        const Vec3 q = f(Vec3((c & 1) ? hi.x : lo.x, (c & 2) ? hi.y : lo.y, (c & 4) ? hi.z : lo.z));
        mn = glm::min(mn, q);
        mx = glm::max(mx, q);
    }
    *outLo = mn;
    *outHi = mx;
}

// The world box (m) of the local box [lo, hi] through `pose`.
inline void boxToWorld(const Vec3& lo, const Vec3& hi, const Transform& pose, Vec3* outLo, Vec3* outHi) {
    mapBoxCorners(lo, hi, [&](const Vec3& p) { return pose.toWorld(p); }, outLo, outHi);
}

// The box, in the local frame of `frame`, of the local box [lo, hi] seen through `pose`.
inline void boxThroughPoses(const Vec3& lo, const Vec3& hi, const Transform& pose, const Transform& frame,
                            Vec3* outLo, Vec3* outHi) {
    mapBoxCorners(lo, hi, [&](const Vec3& p) { return frame.toLocal(pose.toWorld(p)); }, outLo, outHi);
}

}  // namespace corrode
