#include "shoot/aim.h"

#include <algorithm>
#include <cmath>

namespace corrode {

namespace {

float targetDistance(const ProjectileTarget& t, const Vec3& world) {
    return t.phi->sample(t.pose.toLocal(world)) * t.pose.scale;
}

Vec3 targetNormal(const ProjectileTarget& t, const Vec3& world) {
    return glm::normalize(t.pose.dirToWorld(normal(*t.phi, t.pose.toLocal(world))));
}

}  // namespace

RayHit raycastScene(const std::vector<ProjectileTarget>& targets, bool ground, float groundHeight,
                    const Vec3& origin, const Vec3& dir, float maxDistance) {
    RayHit best;
    float limit = maxDistance;
    if (ground && dir.y < -1e-6f && origin.y > groundHeight) {
        const float t = (groundHeight - origin.y) / dir.y;
        if (t < limit) {
            limit = t;
            best.hit = true;
            best.point = origin + dir * t;
            best.normal = Vec3(0, 1, 0);
            best.target = -1;
            best.distance = t;
        }
    }
    for (size_t i = 0; i < targets.size(); ++i) {
        const ProjectileTarget& tg = targets[i];
        if (!tg.phi || tg.phi->cellCount() == 0) continue;
        const float h = tg.phi->spacing() * tg.pose.scale;
        const float eps = 0.05f * h;
        float t = 0.0f;
        for (int step = 0; step < 4096 && t < limit; ++step) {
            const Vec3 p = origin + dir * t;
            const float d = targetDistance(tg, p);
            if (d < eps) {
                // Refine between the last two samples by bisection on the sign of phi.
                float lo = std::max(0.0f, t - std::max(d, eps) - h), hi = t;
                for (int k = 0; k < 20; ++k) {
                    const float mid = 0.5f * (lo + hi);
                    if (targetDistance(tg, origin + dir * mid) < 0.0f) hi = mid;
                    else lo = mid;
                }
                if (targetDistance(tg, origin + dir * lo) < 0.0f) break;  // the ray starts inside
                best.hit = true;
                best.point = origin + dir * hi;
                best.normal = targetNormal(tg, best.point);
                best.target = int(i);
                best.distance = hi;
                limit = hi;
                break;
            }
            t += std::max(d, 0.5f * h);
        }
    }
    return best;
}

bool ballisticDirection(const Vec3& from, const Vec3& to, float speed, const Vec3& gravity, Vec3* dir) {
    const Vec3 d = to - from;
    const float g = glm::length(gravity);
    if (!(g > 1e-9f)) {
        *dir = glm::length(d) > 0.0f ? glm::normalize(d) : Vec3(0, 0, -1);
        return true;
    }
    const Vec3 up = -gravity / g;
    const float y = glm::dot(d, up);
    const Vec3 horizontal = d - up * y;
    const float x = glm::length(horizontal);
    const Vec3 across = x > 1e-6f ? horizontal / x : Vec3(0.0f);
    const double v2 = double(speed) * speed;
    const double disc = v2 * v2 - double(g) * (double(g) * x * x + 2.0 * y * v2);
    if (x <= 1e-6f) {  // straight up or down
        *dir = y >= 0.0f ? up : -up;
        return y <= 0.0f || v2 >= 2.0 * g * y;
    }
    if (disc < 0.0) {
        *dir = glm::normalize(across + up);  // 45 degrees: as far as the ball can go
        return false;
    }
    const double tanTheta = (v2 - std::sqrt(disc)) / (double(g) * x);  // the flatter arc
    const double c = 1.0 / std::sqrt(1.0 + tanTheta * tanTheta);
    *dir = glm::normalize(across * float(c) + up * float(tanTheta * c));
    return true;
}

bool aimShot(const std::vector<ProjectileTarget>& targets, bool ground, float groundHeight, const Vec3& eye,
             const Vec3& dir, const Vec3& muzzle, const ShotParams& params, const Vec3& gravity, Shot* shot,
             RayHit* target) {
    shot->origin = muzzle;
    shot->params = params;
    const RayHit hit = raycastScene(targets, ground, groundHeight, eye, dir);
    if (target) *target = hit;
    if (!hit.hit) {
        shot->direction = dir;
        return false;
    }
    const Vec3 aimPoint = hit.point + hit.normal * params.radius;
    Vec3 d;
    const bool reach = ballisticDirection(muzzle, aimPoint, params.speed, gravity, &d);
    shot->direction = d;
    return reach;
}

}  // namespace corrode
