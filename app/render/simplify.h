#pragma once
// Mesh simplification for drawing (meshoptimizer): a body's surface reduced to what the screen
// resolves, as a second index list over the same vertices (so per-vertex fields and the full
// mesh, which exports keep using, stay as they are).

#include <cstdint>
#include <vector>

#include "mesh/tri_mesh.h"

namespace corrode {

// World length that spans `pixels` pixels at `distance` (m) for a perspective camera of vertical
// field of view fovY (radians) drawn `heightPx` pixels high.
float worldErrorForPixels(float pixels, float distance, float fovY, int heightPx);

struct SimplifyResult {
    size_t triangles = 0;   // in *indices
    float error = 0.0f;     // m, the deviation meshoptimizer reports (absolute)
};

// Writes into *indices the triangles of `mesh` simplified so that no surface point moves more than
// about `targetError` metres (meshopt_simplify, quadric error, borders free). `scratch` is reused.
SimplifyResult simplifyForDrawing(const TriMesh& mesh, float targetError, std::vector<uint32_t>* indices);

// Area-weighted vertex normals of the triangles `indices` over mesh.positions (one per vertex;
// vertices no triangle uses keep the mesh's own normal).
void simplifiedNormals(const TriMesh& mesh, const std::vector<uint32_t>& indices, std::vector<Vec3>* normals);

}  // namespace corrode
