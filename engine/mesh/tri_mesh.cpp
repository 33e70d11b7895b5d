#include "mesh/tri_mesh.h"

#include <algorithm>
#include <unordered_map>

namespace corrode {

MeshTopology computeTopology(const TriMesh& mesh) {
    MeshTopology t;
    t.vertices = int64_t(mesh.positions.size());
    t.faces = int64_t(mesh.triangleCount());
    // Undirected edge -> (uses, net direction). A consistently oriented manifold edge is used
    // once in each direction.
    struct Use { int count = 0; int forward = 0; };
    std::unordered_map<uint64_t, Use> edges;
    edges.reserve(mesh.indices.size());
    for (size_t f = 0; f + 2 < mesh.indices.size(); f += 3) {
        for (int e = 0; e < 3; ++e) {
            const uint32_t a = mesh.indices[f + e], b = mesh.indices[f + (e + 1) % 3];
            const uint64_t key = (uint64_t(std::min(a, b)) << 32) | std::max(a, b);
            Use& u = edges[key];
            ++u.count;
            u.forward += a < b ? 1 : -1;
        }
    }
    t.edges = int64_t(edges.size());
    for (const auto& [key, u] : edges) {
        if (u.count == 1) ++t.boundaryEdges;
        else if (u.count > 2) ++t.nonManifoldEdges;
        else if (u.forward != 0) ++t.misorientedEdges;
    }
    return t;
}

double computeArea(const TriMesh& mesh) {
    double area = 0;
    for (size_t f = 0; f + 2 < mesh.indices.size(); f += 3) {
        const Vec3d a = mesh.positions[mesh.indices[f]];
        const Vec3d b = mesh.positions[mesh.indices[f + 1]];
        const Vec3d c = mesh.positions[mesh.indices[f + 2]];
        area += 0.5 * glm::length(glm::cross(b - a, c - a));
    }
    return area;
}

double computeEnclosedVolume(const TriMesh& mesh) {
    double v = 0;
    for (size_t f = 0; f + 2 < mesh.indices.size(); f += 3) {
        const Vec3d a = mesh.positions[mesh.indices[f]];
        const Vec3d b = mesh.positions[mesh.indices[f + 1]];
        const Vec3d c = mesh.positions[mesh.indices[f + 2]];
        v += glm::dot(a, glm::cross(b, c)) / 6.0;
    }
    return v;
}

}  // namespace corrode
