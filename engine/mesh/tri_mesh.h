#pragma once
// Indexed triangle mesh with per-vertex normals, in a body's local frame. Triangles are wound
// counter-clockwise seen from outside (normals point out of the solid, towards phi > 0).

#include <cstdint>
#include <string>
#include <vector>

#include "core/math.h"

namespace corrode {

struct TriMesh {
    std::vector<Vec3> positions;
    std::vector<Vec3> normals;
    std::vector<uint32_t> indices;  // 3 per triangle

    size_t triangleCount() const { return indices.size() / 3; }
    void clear() {
        positions.clear();
        normals.clear();
        indices.clear();
    }
};

// Closed-surface properties, used by tests and diagnostics.
struct MeshTopology {
    int64_t vertices = 0, edges = 0, faces = 0;
    int64_t boundaryEdges = 0;      // edges with one face: 0 for a closed mesh
    int64_t nonManifoldEdges = 0;   // edges with more than two faces
    int64_t misorientedEdges = 0;   // edges traversed twice in the same direction
    int64_t eulerCharacteristic() const { return vertices - edges + faces; }
    bool closedAndOriented() const {
        return boundaryEdges == 0 && nonManifoldEdges == 0 && misorientedEdges == 0;
    }
};

MeshTopology computeTopology(const TriMesh& mesh);
double computeArea(const TriMesh& mesh);
// Signed enclosed volume (divergence theorem); positive for an outward-oriented closed mesh.
double computeEnclosedVolume(const TriMesh& mesh);

}  // namespace corrode
