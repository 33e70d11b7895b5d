#include "render/simplify.h"

#include <meshoptimizer.h>

#include <algorithm>
#include <cmath>

namespace corrode {

float worldErrorForPixels(float pixels, float distance, float fovY, int heightPx) {
    return pixels * 2.0f * std::max(distance, 1e-3f) * std::tan(0.5f * fovY) / float(std::max(heightPx, 1));
}

SimplifyResult simplifyForDrawing(const TriMesh& mesh, float targetError, std::vector<uint32_t>* indices,
                                  SimplifyScratch* scratch, float featureCurvature, float featureErrorScale) {
    SimplifyResult r;
    indices->clear();
    if (mesh.indices.empty() || mesh.positions.empty()) return r;
    // Split the triangles: "detailed" ones, whose vertex normals turn faster than the feature
    // curvature across them (pits, cut edges, rounded rims), are simplified to a tighter error
    // (featureErrorScale times the target), since meshoptimizer 0.18 weighs positions only and
    // would flatten their shading at the full target; the smooth rest gets the target. Each part
    // has its border locked, so the two still meet.
    const bool haveNormals = mesh.normals.size() == mesh.positions.size();
    std::vector<uint32_t>& smooth = scratch->smooth;
    std::vector<uint32_t>& detailed = scratch->detailed;
    smooth.clear();
    detailed.clear();
    for (size_t t = 0; t + 2 < mesh.indices.size(); t += 3) {
        const uint32_t a = mesh.indices[t], b = mesh.indices[t + 1], c = mesh.indices[t + 2];
        bool feature = false;
        if (haveNormals) {
            const Vec3 &na = mesh.normals[a], &nb = mesh.normals[b], &nc = mesh.normals[c];
            const Vec3 &pa = mesh.positions[a], &pb = mesh.positions[b], &pc = mesh.positions[c];
            // Turn (rad, from the smallest cosine) over the longest edge (m): a curvature bound.
            const float cosMin = std::clamp(std::min({glm::dot(na, nb), glm::dot(nb, nc), glm::dot(na, nc)}), -1.0f, 1.0f);
            const float edge = std::sqrt(std::max({glm::dot(pb - pa, pb - pa), glm::dot(pc - pb, pc - pb),
                                                   glm::dot(pa - pc, pa - pc)}));
            feature = std::acos(cosMin) > featureCurvature * edge;
        }
        std::vector<uint32_t>& dst = feature ? detailed : smooth;
        dst.push_back(a);
        dst.push_back(b);
        dst.push_back(c);
    }
    const float* pos = &mesh.positions[0].x;
    const size_t stride = sizeof(mesh.positions[0]);
    // meshoptimizer's error is relative to the mesh's extent.
    const float scale = std::max(meshopt_simplifyScale(pos, mesh.positions.size(), stride), 1e-9f);
    float relError = 0.0f;
    indices->resize(smooth.size() + detailed.size());
    size_t n = 0, k = 0;
    if (!smooth.empty())
        n = meshopt_simplify(indices->data(), smooth.data(), smooth.size(), pos, mesh.positions.size(), stride, 0,
                             targetError / scale, meshopt_SimplifyLockBorder, &relError);
    if (!detailed.empty())
        k = meshopt_simplify(indices->data() + n, detailed.data(), detailed.size(), pos, mesh.positions.size(),
                             stride, 0, featureErrorScale * targetError / scale, meshopt_SimplifyLockBorder, nullptr);
    indices->resize(n + k);
    r.triangles = indices->size() / 3;
    r.featureTriangles = k / 3;
    r.error = relError * scale;
    return r;
}

size_t simplifyForCasting(const TriMesh& mesh, const std::vector<uint32_t>& drawIndices, float targetError,
                          std::vector<uint32_t>* indices) {
    indices->resize(drawIndices.size());
    if (drawIndices.empty() || mesh.positions.empty()) {
        indices->clear();
        return 0;
    }
    const float* pos = &mesh.positions[0].x;
    const size_t stride = sizeof(mesh.positions[0]);
    const float scale = std::max(meshopt_simplifyScale(pos, mesh.positions.size(), stride), 1e-9f);
    const size_t n = meshopt_simplify(indices->data(), drawIndices.data(), drawIndices.size(), pos,
                                      mesh.positions.size(), stride, 0, targetError / scale, 0, nullptr);
    indices->resize(n);
    return n / 3;
}

}  // namespace corrode
