#pragma once
// Math types shared by the engine: GLM vectors (right-handed, Y-up, SI units).

#include <glm/glm.hpp>
#include <glm/gtc/quaternion.hpp>

namespace corrode {

using Vec3 = glm::vec3;
using Vec3d = glm::dvec3;
using Vec3i = glm::ivec3;
using Mat3 = glm::mat3;
using Mat3d = glm::dmat3;
using Quat = glm::quat;

constexpr double kPi = 3.14159265358979323846;

}  // namespace corrode
