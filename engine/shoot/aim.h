#pragma once
// Aiming the acid gun (paper section 6): what the cursor's ray points at, and the launch that
// makes a ball fired under gravity land there.

#include <vector>

#include "core/math.h"
#include "shoot/projectiles.h"

namespace corrode {

struct RayHit {
    bool hit = false;
    Vec3 point{0.0f};         // m, world: on the surface
    Vec3 normal{0, 1, 0};     // world, unit, out of the solid (or the ground's up)
    int target = -1;          // index into the targets; -1: the ground
    float distance = 0.0f;    // m along the ray
};

// The first surface along the ray from `origin` along unit `dir` within maxDistance: the solids'
// level sets (sphere tracing, each in its own frame through its pose; clamped values beyond the
// band are lower bounds of the distance, so the march never steps through a surface) and, when
// `ground`, the plane y = groundHeight.
RayHit raycastScene(const std::vector<ProjectileTarget>& targets, bool ground, float groundHeight,
                    const Vec3& origin, const Vec3& dir, float maxDistance = 100.0f);

// The unit launch direction of a ball fired at `speed` (m/s) from `from` under `gravity` (m/s^2)
// whose centre passes through `to`: the flatter of the two ballistic arcs. Returns false when `to`
// is out of reach at that speed (then *dir points at `to` 45 degrees up, the longest throw).
bool ballisticDirection(const Vec3& from, const Vec3& to, float speed, const Vec3& gravity, Vec3* dir);

// A shot from `muzzle` that lands on the point the ray from `eye` along `dir` meets: aimed at the
// point lifted by the ball's radius along the surface normal, so the ball's surface touches it.
// Returns false (and aims along the ray) when the ray meets nothing or the point is out of reach.
bool aimShot(const std::vector<ProjectileTarget>& targets, bool ground, float groundHeight, const Vec3& eye,
             const Vec3& dir, const Vec3& muzzle, const ShotParams& params, const Vec3& gravity, Shot* shot,
             RayHit* target = nullptr);

}  // namespace corrode
