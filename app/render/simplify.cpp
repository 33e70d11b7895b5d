#include "render/simplify.h"

#include <meshoptimizer.h>

#include <algorithm>
#include <cmath>

namespace corrode {

float worldErrorForPixels(float pixels, float distance, float fovY, int heightPx) {
    return pixels * 2.0f * std::max(distance, 1e-3f) * std::tan(0.5f * fovY) / float(std::max(heightPx, 1));
}

SimplifyResult simplifyForDrawing(const TriMesh& mesh, float targetError, std::vector<uint32_t>* indices) {
    SimplifyResult r;
    indices->resize(mesh.indices.size());
    if (mesh.indices.empty() || mesh.positions.empty()) {
        indices->clear();
        return r;
    }
    const float* pos = &mesh.positions[0].x;
    const size_t stride = sizeof(mesh.positions[0]);
    // meshoptimizer's error is relative to the mesh's extent.
    const float scale = std::max(meshopt_simplifyScale(pos, mesh.positions.size(), stride), 1e-9f);
    float relError = 0.0f;
    const size_t n = meshopt_simplify(indices->data(), mesh.indices.data(), mesh.indices.size(), pos,
                                      mesh.positions.size(), stride, 0, targetError / scale, 0, &relError);
    indices->resize(n);
    r.triangles = n / 3;
    r.error = relError * scale;
    return r;
}

void simplifiedNormals(const TriMesh& mesh, const std::vector<uint32_t>& indices, std::vector<Vec3>* normals) {
    const size_t n = mesh.positions.size();
    normals->assign(n, Vec3(0.0f));
    for (size_t t = 0; t + 2 < indices.size(); t += 3) {
        const uint32_t a = indices[t], b = indices[t + 1], c = indices[t + 2];
        // The cross product's length is twice the area: area weighting for free.
        const Vec3 f = glm::cross(mesh.positions[b] - mesh.positions[a], mesh.positions[c] - mesh.positions[a]);
        (*normals)[a] += f;
        (*normals)[b] += f;
        (*normals)[c] += f;
    }
    for (size_t i = 0; i < n; ++i) {
        const float len = glm::length((*normals)[i]);
        if (len > 1e-20f)
            (*normals)[i] /= len;
        else
            (*normals)[i] = i < mesh.normals.size() ? mesh.normals[i] : Vec3(0, 1, 0);
    }
}

}  // namespace corrode
