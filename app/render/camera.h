#pragma once
// Orbit camera around a target point (right-handed, Y-up). Angles in radians, distances in m.

#include <glm/glm.hpp>

namespace corrode {

struct OrbitCamera {
    glm::vec3 target{0.0f};
    float distance = 5.0f;
    float yaw = 0.0f;    // about +Y; 0 looks from +Z towards -Z
    float pitch = 0.3f;  // elevation above the XZ plane, clamped to (-1.5, 1.5)
    float fovY = 0.785f; // vertical field of view
    float nearPlane = 0.02f, farPlane = 200.0f;

    static OrbitCamera lookAt(const glm::vec3& eye, const glm::vec3& target, float fovYRadians);

    glm::vec3 eye() const;
    glm::mat4 view() const;
    glm::mat4 projection(float aspect) const;

    void orbit(float dYaw, float dPitch);
    void zoom(float factor);              // distance *= factor
    void pan(float dx, float dy);         // in units of the distance, in the view plane
    // Keeps the target at or above y = height and the eye at least `clearance` above it (raises
    // the pitch): orbit and pan never take the view under the ground.
    void keepAbove(float height, float clearance = 0.05f);
    // World-space ray through a pixel (x right, y down, in [0,w) x [0,h)).
    void ray(float px, float py, float width, float height, glm::vec3* origin, glm::vec3* dir) const;
};

}  // namespace corrode
