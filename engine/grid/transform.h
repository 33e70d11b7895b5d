#pragma once
// A similarity transform (uniform scale, rotation, translation) from a body's local frame to the
// world: world = translation + rotation * (scale * local). Paper 4.1: each solid's grids have
// their own resolution and pose; rigid motion changes the pose, never the grids.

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

}  // namespace corrode
