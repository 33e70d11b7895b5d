// Speed extension off the surface (advect.h declares extendSpeed; see there for the method).
#include <algorithm>
#include <cmath>

#include "core/assert.h"
#include "core/parallel.h"
#include "levelset/advect.h"

namespace corrode {
namespace {

void collectActiveBricks(const BrickMask& mask, std::vector<int64_t>* bricks) {
    bricks->clear();
    for (int64_t b = 0; b < mask.brickCount(); ++b)
        if (mask.active(b)) bricks->push_back(b);
}

}  // namespace

void extendSpeed(const LevelSet& ls, ScalarGrid* speed, ReinitScratch* scratch) {
    thread_local ReinitScratch tScratch;
    ReinitScratch& s = scratch ? *scratch : tScratch;
    CORRODE_ASSERT(speed->size() == ls.shape().size, "speed grid must match the level set");
    const Vec3i n = ls.shape().size;
    if (n.x < 2 || n.y < 2 || n.z < 2) return;  // no interpolation cube fits
    const float h = ls.spacing();
    const float w = ls.bandWidth();
    const int64_t sy = n.x, sz = int64_t(n.x) * n.y;
    const float* phi = ls.phi.data().data();
    float* F = speed->data().data();
    collectActiveBricks(ls.bricks, &s.bricks);
    const int64_t count = int64_t(s.bricks.size());
    parallelFor(0, count, 4, [&](int64_t b0, int64_t b1) {
        for (int64_t bi = b0; bi < b1; ++bi) {
            Vec3i lo, hi;
            ls.bricks.cellRange(s.bricks[size_t(bi)], &lo, &hi);
            for (int k = lo.z; k < hi.z; ++k)
                for (int j = lo.y; j < hi.y; ++j)
                    for (int i = lo.x; i < hi.x; ++i) {
                        const int64_t id = i + sy * j + sz * k;
                        const float pc = phi[id];
                        const float ac = std::abs(pc);
                        if (ac < h || ac >= w) continue;  // a source, or beyond the band
                        // Normal: central differences, one-sided where a neighbour is clamped
                        // or outside the grid.
                        const int c[3] = {i, j, k};
                        const int64_t st[3] = {1, sy, sz};
                        Vec3 g(0.0f);
                        for (int a = 0; a < 3; ++a) {
                            const bool hasM = c[a] > 0 && std::abs(phi[id - st[a]]) < w;
                            const bool hasP = c[a] + 1 < n[a] && std::abs(phi[id + st[a]]) < w;
                            if (hasM && hasP) g[a] = 0.5f * (phi[id + st[a]] - phi[id - st[a]]);
                            else if (hasP) g[a] = phi[id + st[a]] - pc;
                            else if (hasM) g[a] = pc - phi[id - st[a]];
                        }
                        const float len = glm::length(g);
                        if (!(len > 0.0f)) continue;
                        // Closest surface point, in index coordinates: x - phi grad phi / |grad phi|.
                        const Vec3 p = Vec3(float(i), float(j), float(k)) - (pc / h) * (g / len);
                        // The interpolation cube, kept inside the grid (the foot point lies
                        // within bandCells + 1 cells of this cell).
                        const Vec3 f = glm::clamp(glm::floor(p), Vec3(0.0f), Vec3(n - 2));
                        const Vec3 t = glm::clamp(p - f, Vec3(0.0f), Vec3(1.0f));
                        const int64_t q0 = int64_t(f.x) + sy * int64_t(f.y) + sz * int64_t(f.z);
                        const int64_t off[8] = {0, 1, sy, sy + 1, sz, sz + 1, sz + sy, sz + sy + 1};
                        const float wx[2] = {1.0f - t.x, t.x}, wy[2] = {1.0f - t.y, t.y},
                                    wz[2] = {1.0f - t.z, t.z};
                        float sumW = 0.0f, sumWF = 0.0f, lo0 = 0.0f, hi0 = 0.0f;
                        bool first = true;
                        for (int corner = 0; corner < 8; ++corner) {
                            const int64_t qi = q0 + off[corner];
                            if (!(std::abs(phi[qi]) < h)) continue;  // only the caller's values
                            const float wt = wx[corner & 1] * wy[(corner >> 1) & 1] * wz[corner >> 2];
                            if (!(wt > 0.0f)) continue;
                            const float fq = F[qi];
                            sumW += wt;
                            sumWF += wt * fq;
                            lo0 = first ? fq : std::min(lo0, fq);
                            hi0 = first ? fq : std::max(hi0, fq);
                            first = false;
                        }
                        if (!(sumW > 0.0f)) continue;  // no source around the foot point
                        F[id] = lo0 == hi0 ? lo0 : sumWF / sumW;
                    }
        }
    });
}

}  // namespace corrode
