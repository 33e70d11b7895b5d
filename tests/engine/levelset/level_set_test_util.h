#pragma once
// Helpers shared by the level-set tests: analytic shapes and measurements of the zero crossing.

#include <cmath>
#include <cstring>
#include <vector>

#include "core/parallel.h"
#include "levelset/level_set.h"
#include "levelset/kernels.h"
#include "levelset/level_set_fill.h"

namespace corrode {
namespace testutil {

// Restores the thread count when a test changes it.
using ThreadGuard = ScopedThreadCount;  // restores the thread count on exit

// Restores the 16-lane kernel setting (levelset/kernels.h) when a test changes it.
struct WideKernelsGuard {
    bool saved = wideKernelsEnabled();
    ~WideKernelsGuard() { setWideKernels(saved); }
};

inline GridShape cubeShape(int n, float h) { return GridShape{Vec3i(n), Vec3(0.0f), h}; }

// A sphere level set: centre and radius in metres.
inline LevelSet makeSphere(int n, float h, const Vec3& centre, float radius, float band = 4.0f) {
    LevelSet ls(cubeShape(n, h), band);
    fillFromSdf([&](const Vec3& p) { return glm::length(p - centre) - radius; }, &ls);
    return ls;
}

// Zero crossings of phi along every x, y and z cell edge with a sign change, by linear
// interpolation, in local coordinates (metres).
inline std::vector<Vec3> zeroCrossings(const ScalarGrid& phi) {
    std::vector<Vec3> out;
    const Vec3i n = phi.size();
    const GridShape& s = phi.shape();
    for (int k = 0; k < n.z; ++k)
        for (int j = 0; j < n.y; ++j)
            for (int i = 0; i < n.x; ++i)
                for (int axis = 0; axis < 3; ++axis) {
                    Vec3i q(i, j, k);
                    q[axis] += 1;
                    if (q[axis] >= n[axis]) continue;
                    const float a = phi.at(i, j, k), b = phi.at(q.x, q.y, q.z);
                    if ((a < 0.0f) == (b < 0.0f)) continue;
                    const float t = a / (a - b);
                    const Vec3 pa = s.cellCenter(i, j, k), pb = s.cellCenter(q.x, q.y, q.z);
                    out.push_back(pa + (pb - pa) * t);
                }
    return out;
}

// Mean distance of the zero crossings from `centre` (a sphere's measured radius), metres.
inline double crossingRadius(const ScalarGrid& phi, const Vec3& centre) {
    const std::vector<Vec3> c = zeroCrossings(phi);
    double sum = 0;
    for (const Vec3& p : c) sum += glm::length(p - centre);
    return c.empty() ? 0.0 : sum / double(c.size());
}

inline bool bitwiseEqual(const ScalarGrid& a, const ScalarGrid& b) {
    return a.size() == b.size() &&
           std::memcmp(a.data().data(), b.data().data(), sizeof(float) * a.data().size()) == 0;
}

inline std::vector<uint8_t> brickFlags(const BrickMask& m) {
    std::vector<uint8_t> f(size_t(m.brickCount()));
    for (int64_t b = 0; b < m.brickCount(); ++b) f[size_t(b)] = m.flags(b);
    return f;
}

}  // namespace testutil
}  // namespace corrode
