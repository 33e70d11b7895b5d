#pragma once
// Analytic level sets and mesh checks for the mesh tests. Fields are filled directly from a
// signed-distance lambda (the primitive library lives elsewhere).

#include <algorithm>
#include <cmath>
#include <map>
#include <random>
#include <utility>
#include <vector>

#include "levelset/level_set.h"
#include "mesh/tri_mesh.h"

namespace corrode::test {

// LevelSet of n^3 cells of width h, origin 0, phi = sdf(cell centre) clamped to the band, with
// Active flags current and every brick Dirty.
template <class Sdf>
LevelSet makeLevelSet(const Vec3i& n, float h, const Sdf& sdf) {
    GridShape shape;
    shape.size = n;
    shape.spacing = h;
    LevelSet ls(shape);
    const float w = ls.bandWidth();
    for (int k = 0; k < n.z; ++k)
        for (int j = 0; j < n.y; ++j)
            for (int i = 0; i < n.x; ++i)
                ls.phi.at(i, j, k) = std::clamp(float(sdf(shape.cellCenter(i, j, k))), -w, w);
    ls.updateActiveBricks();
    return ls;
}

inline auto sphereSdf(const Vec3& centre, float radius) {
    return [=](const Vec3& p) { return glm::length(p - centre) - radius; };
}

// Torus around the Y axis.
inline auto torusSdf(const Vec3& centre, float major, float minor) {
    return [=](const Vec3& p) {
        const Vec3 d = p - centre;
        const float q = std::sqrt(d.x * d.x + d.z * d.z) - major;
        return std::sqrt(q * q + d.y * d.y) - minor;
    };
}

inline auto boxSdf(const Vec3& centre, const Vec3& half) {
    return [=](const Vec3& p) {
        const Vec3 q = glm::abs(p - centre) - half;
        return glm::length(glm::max(q, Vec3(0.0f))) + std::min(std::max(q.x, std::max(q.y, q.z)), 0.0f);
    };
}

// Sum of random sines (not a distance field), with the border layer forced outside so the mesh
// must close. Values are in cells, roughly in [-1, 1] * terms.
inline ScalarGrid noiseField(int n, unsigned seed, int terms, float frequency) {
    std::mt19937 rng(seed);
    std::uniform_real_distribution<float> u(-1.0f, 1.0f);
    struct Wave {
        Vec3 k;
        float phase, amp;
    };
    std::vector<Wave> waves;
    for (int t = 0; t < terms; ++t)
        waves.push_back({Vec3(u(rng), u(rng), u(rng)) * frequency, 3.0f * u(rng), u(rng)});
    const float offset = 0.2f * u(rng);
    GridShape shape;
    shape.size = Vec3i(n);
    ScalarGrid g(shape);
    for (int k = 0; k < n; ++k)
        for (int j = 0; j < n; ++j)
            for (int i = 0; i < n; ++i) {
                const bool border = i == 0 || j == 0 || k == 0 || i == n - 1 || j == n - 1 ||
                                    k == n - 1;
                float v = offset;
                for (const Wave& w : waves)
                    v += w.amp * std::sin(glm::dot(w.k, Vec3(float(i), float(j), float(k))) + w.phase);
                g.at(i, j, k) = border ? 1.0f : v;
            }
    return g;
}

// Number of vertices whose incident triangles do not form one closed fan (a pinched vertex or
// an open fan). computeTopology checks edges; this checks vertex links. Assumes the mesh passed
// the edge checks.
inline int64_t countNonManifoldVertices(const TriMesh& mesh) {
    // For each vertex: map from "previous" neighbour to "next" neighbour around its triangles.
    std::vector<std::vector<std::pair<uint32_t, uint32_t>>> fan(mesh.positions.size());
    for (size_t f = 0; f + 2 < mesh.indices.size(); f += 3)
        for (int e = 0; e < 3; ++e) {
            const uint32_t v = mesh.indices[f + size_t(e)];
            const uint32_t a = mesh.indices[f + size_t((e + 1) % 3)];
            const uint32_t b = mesh.indices[f + size_t((e + 2) % 3)];
            fan[v].push_back({a, b});
        }
    int64_t bad = 0;
    for (const auto& links : fan) {
        if (links.empty()) continue;
        std::map<uint32_t, uint32_t> next;
        for (const auto& [a, b] : links) next[a] = b;
        // Walk from the first link: a single cycle visits every link once.
        size_t steps = 0;
        uint32_t at = links[0].first;
        do {
            auto it = next.find(at);
            if (it == next.end()) break;
            at = it->second;
            ++steps;
        } while (at != links[0].first && steps <= links.size());
        if (at != links[0].first || steps != links.size() || next.size() != links.size()) ++bad;
    }
    return bad;
}

}  // namespace corrode::test
