#include "fluid/fluid_scenes.h"

#include <algorithm>

namespace corrode {

float boxDistance(const Vec3& p, const Vec3& lo, const Vec3& hi) {
    const Vec3 c = 0.5f * (lo + hi), half = 0.5f * (hi - lo);
    const Vec3 q = glm::abs(p - c) - half;
    return glm::length(glm::max(q, Vec3(0.0f))) + std::min(std::max(q.x, std::max(q.y, q.z)), 0.0f);
}

FluidScene damBreakScene(const Vec3i& resolution, int columnCells, float a) {
    FluidScene s;
    s.config.resolution = resolution;
    s.config.spacing = a / float(columnCells);
    s.config.origin = Vec3(0.0f);
    const float h = s.config.spacing;
    const Vec3 hi(a, 2.0f * a, float(resolution.z) * h + h);  // through the whole z depth
    s.liquid.push_back(
        [hi](const Vec3& p) { return boxDistance(p, Vec3(-1.0f, -1.0f, -1.0f), hi); });
    return s;
}

FluidScene tankScene(const Vec3i& resolution, float h, float fill) {
    FluidScene s;
    s.config.resolution = resolution;
    s.config.spacing = h;
    const float level = fill * float(resolution.y) * h;
    s.liquid.push_back([level](const Vec3& p) { return p.y - level; });
    return s;
}

}  // namespace corrode
