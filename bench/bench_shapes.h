#pragma once
// The shapes and the speed field shared by the Corrode and OpenVDB benchmarks, so that a pair of
// benchmarks with the same shape and resolution does the same work at the same voxel size.
//
// Both shapes fit a unit-ish domain: the grid spans [-1, 1]^3 m with `resolution` cells per axis
// (voxel h = 2 / resolution), the sphere has radius 0.78 m (about 50 voxels at 128^3), and the
// blobs are a union of 5 spheres.

#include <cmath>
#include <string>

#include "core/math.h"
#include "levelset/level_set.h"

namespace corrode::bench {

enum class Shape { Sphere, Blobs };

struct Ball {
    Vec3 center;
    float radius;
};

inline int ballCount(Shape s) { return s == Shape::Sphere ? 1 : 5; }
inline Ball ball(Shape s, int i) {
    if (s == Shape::Sphere) return {Vec3(0.0f), 0.78f};
    static const Ball blobs[5] = {{Vec3(0.0f, 0.0f, 0.0f), 0.45f},
                                  {Vec3(0.42f, 0.18f, 0.05f), 0.33f},
                                  {Vec3(-0.38f, -0.22f, 0.12f), 0.36f},
                                  {Vec3(0.05f, 0.40f, -0.33f), 0.30f},
                                  {Vec3(-0.10f, -0.35f, -0.40f), 0.28f}};
    return blobs[i];
}
inline float shapeSdf(Shape s, const Vec3& p) {
    float d = 1e30f;
    for (int i = 0; i < ballCount(s); ++i) {
        const Ball b = ball(s, i);
        d = std::min(d, glm::length(p - b.center) - b.radius);
    }
    return d;
}
inline const char* shapeName(Shape s) { return s == Shape::Sphere ? "sphere" : "blobs"; }
inline float voxelSize(int resolution) { return 2.0f / float(resolution); }

// Spatially varying corrosion speed (m/s, > 0 removes material): between 0.5 and 1.5 times F0.
constexpr float kSpeedF0 = 0.05f;
inline float corrosionSpeed(const Vec3& p) {
    return kSpeedF0 * (1.0f + 0.5f * std::sin(7.0f * p.x) * std::sin(5.0f * p.y) * std::sin(3.0f * p.z));
}
// corrosionSpeed at every cell centre of a grid of that shape (Corrode's speed field).
ScalarGrid corrosionSpeedGrid(const GridShape& shape);
// One step moves the surface about half a voxel at the fastest point, so every scheme needs
// one CFL sub-step of its own: dt = 0.5 h / (1.5 F0).
inline float stepDt(int resolution) { return 0.5f * voxelSize(resolution) / (1.5f * kSpeedF0); }

// The field every benchmark of `s` at `resolution` starts from, Corrode's and OpenVDB's alike:
// shapeSdf sampled at the cell centres of the [-1, 1]^3 grid (band half-width 3 cells), then
// redistanced by reinitialize() until it settles. A union of balls sampled as the min of their
// distances is no distance inside, near the seams; starting both libraries from the same
// settled values makes each step the steady-state work, on identical input. Built once, cached.
const LevelSet& startField(Shape s, int resolution);

}  // namespace corrode::bench
