#include "render/camera.h"

#include <algorithm>
#include <cmath>

#include <glm/gtc/matrix_transform.hpp>

namespace corrode {

OrbitCamera OrbitCamera::lookAt(const glm::vec3& eye, const glm::vec3& target, float fovYRadians) {
    OrbitCamera c;
    c.target = target;
    const glm::vec3 d = eye - target;
    c.distance = std::max(glm::length(d), 1e-3f);
    c.pitch = std::asin(std::clamp(d.y / c.distance, -1.0f, 1.0f));
    c.yaw = std::atan2(d.x, d.z);
    c.fovY = fovYRadians;
    return c;
}

glm::vec3 OrbitCamera::eye() const {
    const float cp = std::cos(pitch);
    return target + distance * glm::vec3(cp * std::sin(yaw), std::sin(pitch), cp * std::cos(yaw));
}

glm::mat4 OrbitCamera::view() const { return glm::lookAt(eye(), target, glm::vec3(0, 1, 0)); }

glm::mat4 OrbitCamera::projection(float aspect) const {
    return glm::perspective(fovY, aspect, nearPlane, farPlane);
}

void OrbitCamera::orbit(float dYaw, float dPitch) {
    yaw += dYaw;
    pitch = std::clamp(pitch + dPitch, -1.5f, 1.5f);
}

void OrbitCamera::zoom(float factor) { distance = std::clamp(distance * factor, 0.05f, 150.0f); }

void OrbitCamera::pan(float dx, float dy) {
    const glm::mat4 v = view();
    const glm::vec3 right(v[0][0], v[1][0], v[2][0]);
    const glm::vec3 up(v[0][1], v[1][1], v[2][1]);
    target += distance * (-dx * right + dy * up);
}

void OrbitCamera::keepAbove(float height, float clearance) {
    target.y = std::max(target.y, height);
    const float need = height + clearance - target.y;  // eye.y - target.y must be at least this
    if (distance > 0.0f && distance * std::sin(pitch) < need)
        pitch = std::clamp(std::asin(std::clamp(need / distance, -1.0f, 1.0f)), -1.5f, 1.5f);
}

void OrbitCamera::ray(float px, float py, float width, float height, glm::vec3* origin,
                      glm::vec3* dir) const {
    const glm::mat4 inv = glm::inverse(projection(width / height) * view());
    const float x = 2.0f * (px + 0.5f) / width - 1.0f;
    const float y = 1.0f - 2.0f * (py + 0.5f) / height;
    glm::vec4 a = inv * glm::vec4(x, y, -1.0f, 1.0f);
    glm::vec4 b = inv * glm::vec4(x, y, 1.0f, 1.0f);
    a /= a.w;
    b /= b.w;
    *origin = glm::vec3(a);
    *dir = glm::normalize(glm::vec3(b - a));
}

}  // namespace corrode
