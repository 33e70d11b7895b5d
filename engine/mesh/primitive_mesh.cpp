#include "mesh/primitive_mesh.h"

#include <cmath>

namespace corrode {

TriMesh makeSphereMesh(float radius, int slices, int stacks) {
    TriMesh m;
    // Poles are single vertices so the mesh is closed (no duplicated seam vertices).
    m.positions.push_back(Vec3(0, radius, 0));
    m.normals.push_back(Vec3(0, 1, 0));
    for (int s = 1; s < stacks; ++s) {
        const float theta = float(kPi) * float(s) / float(stacks);
        for (int i = 0; i < slices; ++i) {
            const float phi = 2.0f * float(kPi) * float(i) / float(slices);
            const Vec3 n(std::sin(theta) * std::cos(phi), std::cos(theta),
                         -std::sin(theta) * std::sin(phi));
            m.positions.push_back(radius * n);
            m.normals.push_back(n);
        }
    }
    m.positions.push_back(Vec3(0, -radius, 0));
    m.normals.push_back(Vec3(0, -1, 0));
    const uint32_t south = uint32_t(m.positions.size() - 1);
    auto ring = [&](int s, int i) { return uint32_t(1 + (s - 1) * slices + (i % slices)); };
    for (int i = 0; i < slices; ++i) m.indices.insert(m.indices.end(), {0, ring(1, i), ring(1, i + 1)});
    for (int s = 1; s < stacks - 1; ++s)
        for (int i = 0; i < slices; ++i) {
            const uint32_t a = ring(s, i), b = ring(s, i + 1), c = ring(s + 1, i), d = ring(s + 1, i + 1);
            m.indices.insert(m.indices.end(), {a, c, d, a, d, b});
        }
    for (int i = 0; i < slices; ++i)
        m.indices.insert(m.indices.end(), {south, ring(stacks - 1, i + 1), ring(stacks - 1, i)});
    return m;
}

TriMesh makeTorusMesh(float R, float r, int nu, int nv) {
    TriMesh m;
    for (int u = 0; u < nu; ++u) {
        const float a = 2.0f * float(kPi) * float(u) / float(nu);
        const Vec3 dir(std::cos(a), 0.0f, -std::sin(a));
        for (int v = 0; v < nv; ++v) {
            const float b = 2.0f * float(kPi) * float(v) / float(nv);
            const Vec3 n = std::cos(b) * dir + std::sin(b) * Vec3(0, 1, 0);
            m.positions.push_back(R * dir + r * n);
            m.normals.push_back(n);
        }
    }
    auto id = [&](int u, int v) { return uint32_t((u % nu) * nv + (v % nv)); };
    for (int u = 0; u < nu; ++u)
        for (int v = 0; v < nv; ++v) {
            const uint32_t a = id(u, v), b = id(u + 1, v), c = id(u, v + 1), d = id(u + 1, v + 1);
            m.indices.insert(m.indices.end(), {a, b, d, a, d, c});
        }
    return m;
}

TriMesh makeBoxMesh(const Vec3& h) {
    TriMesh m;
    const Vec3 axes[3] = {Vec3(1, 0, 0), Vec3(0, 1, 0), Vec3(0, 0, 1)};
    for (int axis = 0; axis < 3; ++axis)
        for (int side = -1; side <= 1; side += 2) {
            const Vec3 n = float(side) * axes[axis];
            const Vec3 u = axes[(axis + 1) % 3], v = axes[(axis + 2) % 3];
            const Vec3 c = n * h;
            const Vec3 du = u * h, dv = v * h;
            const uint32_t base = uint32_t(m.positions.size());
            for (Vec3 p : {c - du - dv, c + du - dv, c + du + dv, c - du + dv}) {
                m.positions.push_back(p);
                m.normals.push_back(n);
            }
            // u x v = n for side +1; flip the winding for side -1.
            if (side > 0) m.indices.insert(m.indices.end(), {base, base + 1, base + 2, base, base + 2, base + 3});
            else m.indices.insert(m.indices.end(), {base, base + 2, base + 1, base, base + 3, base + 2});
        }
    return m;
}

}  // namespace corrode
