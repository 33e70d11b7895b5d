#pragma once
// Test boxes for the rigid-body tests: an analytic box SDF sampled on a cell-centred grid in the
// body's local frame (clamped to a 4-cell band like a LevelSet), points on its faces, and its
// closed-form mass properties. The box centre need not be the local origin, so the tests see
// a grid frame that differs from the centre-of-mass frame.

#include <algorithm>
#include <cmath>
#include <vector>

#include "core/math.h"
#include "grid/grid3.h"
#include "rigid/rigid_body.h"
#include "rigid/rigid_shape.h"

namespace corrode {
namespace testing_boxes {

// Exact signed distance to the box |p - c| <= he (m).
inline float boxSdf(const Vec3& p, const Vec3& center, const Vec3& he) {
    const Vec3 q = glm::abs(p - center) - he;
    const float outside = glm::length(glm::max(q, Vec3(0.0f)));
    const float inside = std::min(std::max(q.x, std::max(q.y, q.z)), 0.0f);
    return outside + inside;
}

struct TestBox {
    Vec3 center{0.0f};  // m, local
    Vec3 half{0.1f};    // m, half extents
    float spacing = 0.02f;
    float bandCells = 4.0f;
    ScalarGrid phi;
    std::vector<Vec3> points;  // on the faces, about one per cell

    TestBox(const Vec3& c, const Vec3& he, float h) : center(c), half(he), spacing(h) {
        const int pad = int(bandCells) + 2;
        GridShape s;
        s.spacing = h;
        s.size = Vec3i(glm::ceil(2.0f * he / h)) + 2 * pad;
        s.origin = c - 0.5f * Vec3(s.size) * h;
        phi.reset(s);
        const float band = bandCells * h;
        for (int k = 0; k < s.size.z; ++k)
            for (int j = 0; j < s.size.y; ++j)
                for (int i = 0; i < s.size.x; ++i)
                    phi.at(i, j, k) =
                        std::clamp(boxSdf(s.cellCenter(i, j, k), c, he), -band, band);
        // Face points: an n x m lattice on each face, edges and corners included.
        const Vec3i cells = glm::max(Vec3i(glm::round(2.0f * he / h)), Vec3i(1));
        for (int axis = 0; axis < 3; ++axis) {
            const int u = (axis + 1) % 3, v = (axis + 2) % 3;
            for (int side = -1; side <= 1; side += 2)
                for (int a = 0; a <= cells[u]; ++a)
                    for (int b = 0; b <= cells[v]; ++b) {
                        Vec3 p;
                        p[axis] = side * he[axis];
                        p[u] = -he[u] + 2.0f * he[u] * float(a) / float(cells[u]);
                        p[v] = -he[v] + 2.0f * he[v] * float(b) / float(cells[v]);
                        points.push_back(c + p);
                    }
        }
    }
    RigidShape shape() const {
        RigidShape r;
        r.phi = &phi;
        r.band = bandCells * spacing;
        r.surfacePoints = &points;
        r.localMin = center - half;
        r.localMax = center + half;
        return r;
    }
    float mass(float density) const { return density * 8.0f * half.x * half.y * half.z; }
    // Closed form about the centre: I_xx = m (b^2 + c^2) / 3 for half extents (a, b, c).
    Mat3 inertia(float density) const {
        const float m = mass(density);
        const Vec3 h2 = half * half;
        Mat3 I(0.0f);
        I[0][0] = m * (h2.y + h2.z) / 3.0f;
        I[1][1] = m * (h2.x + h2.z) / 3.0f;
        I[2][2] = m * (h2.x + h2.y) / 3.0f;
        return I;
    }
    // A dynamic body for this box with density (kg/m^3) whose centre sits at `worldCenter`.
    RigidBody body(float density, const Vec3& worldCenter, const Quat& rotation = Quat(1, 0, 0, 0)) const {
        RigidBody b;
        b.setMassProperties(mass(density), center, inertia(density));
        b.pose.rotation = rotation;
        b.setWorldCom(worldCenter);
        return b;
    }
};

// Lowest world y of a box body (m): the lowest of its 8 corners.
inline float lowestY(const TestBox& box, const RigidBody& b) {
    float y = 1e30f;
    for (int c = 0; c < 8; ++c) {
        const Vec3 s((c & 1) ? 1.0f : -1.0f, (c & 2) ? 1.0f : -1.0f, (c & 4) ? 1.0f : -1.0f);
        y = std::min(y, b.pose.toWorld(box.center + s * box.half).y);
    }
    return y;
}

}  // namespace testing_boxes
}  // namespace corrode
