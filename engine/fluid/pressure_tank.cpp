#include "fluid/pressure_tank.h"

#include <algorithm>
#include <cmath>

namespace corrode {

namespace {
// A small deterministic hash to [-1, 1] (the same on every platform).
float noise(uint32_t seed, uint32_t a, uint32_t b, uint32_t c, uint32_t axis) {
    uint32_t h = seed * 0x9E3779B9u ^ (a * 0x85EBCA6Bu) ^ (b * 0xC2B2AE35u) ^ (c * 0x27D4EB2Fu) ^
                 (axis * 0x165667B1u);
    h ^= h >> 15;
    h *= 0x2C1B3C6Du;
    h ^= h >> 12;
    h *= 0x297A2D39u;
    h ^= h >> 15;
    return float(h & 0xFFFFFFu) / float(0xFFFFFFu) * 2.0f - 1.0f;
}
}  // namespace

void buildTankProblem(const TankProblemDef& def, PoissonProblem* P) {
    const Vec3i n = def.size;
    P->resize(n);
    const Vec3 nf(n);
    auto liquidPhi = [&](const Vec3& x) {  // < 0 in the liquid (cells)
        if (def.closed) return -1e9f;
        return x.y - (0.5f * nf.y + 0.08f * (x.x - 0.5f * nf.x));
    };
    const Vec3 sc(0.7f * nf.x, 0.22f * nf.y, 0.3f * nf.z);
    const float sr = 0.12f * nf.y + 0.7f;
    auto spherePhi = [&](const Vec3& x) { return glm::length(x - sc) - sr; };  // > 0 outside
    auto boxSolid = [&](const Vec3& x) {
        return x.x > 0.3f * nf.x && x.x < 0.5f * nf.x && x.y > 0.1f * nf.y && x.y < 0.32f * nf.y &&
               x.z > 0.4f * nf.z && x.z < 0.65f * nf.z;
    };
    auto centre = [](int i, int j, int k) { return Vec3(i + 0.5f, j + 0.5f, k + 0.5f); };
    auto idx = [&](int i, int j, int k) {
        return size_t(i + int64_t(n.x) * (j + int64_t(n.y) * k));
    };
    // 0 liquid, 1 air, 2 solid (outside the box counts as solid).
    auto kind = [&](int i, int j, int k) {
        if (i < 0 || j < 0 || k < 0 || i >= n.x || k >= n.z) return 2;
        if (j >= n.y) return def.closed ? 2 : 1;
        const Vec3 c = centre(i, j, k);
        if (boxSolid(c) || spherePhi(c) < 0.0f) return 2;
        return liquidPhi(c) < 0.0f ? 0 : 1;
    };
    for (int k = 0; k < n.z; ++k)
        for (int j = 0; j < n.y; ++j)
            for (int i = 0; i < n.x; ++i) P->active[idx(i, j, k)] = kind(i, j, k) == 0 ? 1 : 0;
    // Face weight between (i,j,k) and its neighbour along `axis` in direction s (+1/-1), and the
    // velocity on it (positive along +axis).
    auto faceWeight = [&](int i, int j, int k, int axis, int s) {
        if (def.unitWeights) return 1.0f;
        Vec3 f = centre(i, j, k);
        f[axis] += 0.5f * float(s);
        return std::clamp(spherePhi(f) + 0.5f, 0.0f, 1.0f);
    };
    auto faceVel = [&](int i, int j, int k, int axis) {  // the face on the - side of cell (i,j,k)
        const float v = 0.3f * noise(def.seed, uint32_t(i + 1), uint32_t(j + 1), uint32_t(k + 1),
                                     uint32_t(axis));
        return axis == 1 ? v - 0.5f : v;
    };
    for (int k = 0; k < n.z; ++k)
        for (int j = 0; j < n.y; ++j)
            for (int i = 0; i < n.x; ++i) {
                const size_t c = idx(i, j, k);
                if (!P->active[c]) continue;
                float diag = 0, div = 0;
                for (int axis = 0; axis < 3; ++axis)
                    for (int s = -1; s <= 1; s += 2) {
                        Vec3i nb(i, j, k);
                        nb[axis] += s;
                        const int kn = kind(nb.x, nb.y, nb.z);
                        if (kn == 2) continue;  // solid: no flux, no term
                        const float w = faceWeight(i, j, k, axis, s);
                        const float u =
                            s > 0 ? faceVel(nb.x, nb.y, nb.z, axis) : faceVel(i, j, k, axis);
                        div += float(s) * w * u;
                        if (kn == 0) {
                            diag += w;
                            if (s > 0) (axis == 0 ? P->ax : axis == 1 ? P->ay : P->az)[c] = w;
                        } else {
                            // Ghost fluid: theta = phi_i / (phi_i - phi_air), clamped.
                            const float pi = liquidPhi(centre(i, j, k));
                            const float pa = liquidPhi(centre(nb.x, nb.y, nb.z));
                            const float theta = std::max(0.05f, pi / (pi - pa));
                            diag += w / theta;
                        }
                    }
                P->diag[c] = diag;
                P->rhs[c] = -div;
            }
}

}  // namespace corrode
