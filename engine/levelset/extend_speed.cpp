// Speed extension off the surface (advect.h declares extendSpeed; see there for the method).
//
// Cost: a band cell's new value depends only on F at the source cells of its interpolation cube,
// which lies within reach() cells of it along every axis. Where F is zero (bitwise +0) on every
// cell within that reach, the cell would be written +0 again, or left alone, and already holds +0:
// such cells are skipped. Each brick's non-zero F is bounded by a box (one quick pass over the
// bricks and their neighbours); a brick visits only its part of the union of its own and its 26
// neighbours' boxes, grown by the reach. The corrosion step leaves F non-zero only on the
// interface cells that reacted, so the cost follows the acid rather than the band. The result is
// bitwise the same as visiting every band cell.
#include <algorithm>
#include <cmath>
#include <cstdint>
#include <cstring>

#include "core/assert.h"
#include "core/parallel.h"
#include "levelset/advect.h"

namespace corrode {
namespace {

// A box of cells [lo, hi); empty when any hi <= lo.
struct Box {
    Vec3i lo{0}, hi{0};
    bool empty() const { return hi.x <= lo.x || hi.y <= lo.y || hi.z <= lo.z; }
};

// Per-brick boxes of non-zero F, reused between calls (one set per calling thread).
struct ExtendScratch {
    std::vector<uint8_t> listed;     // per brick of the grid: in `scan`
    std::vector<int64_t> scan;       // Active bricks and their neighbours
    std::vector<Box> nonZero;        // per brick of the grid (valid for bricks in `scan`)
};

void collectActiveBricks(const BrickMask& mask, std::vector<int64_t>* bricks) {
    bricks->clear();
    for (int64_t b = 0; b < mask.brickCount(); ++b)
        if (mask.active(b)) bricks->push_back(b);
}

// Bounding box of the cells of brick b whose F is not +0 (bit pattern 0).
Box nonZeroBox(const BrickMask& mask, int64_t b, const float* F, int64_t sy, int64_t sz) {
    Vec3i lo, hi;
    mask.cellRange(b, &lo, &hi);
    Box box;
    box.lo = hi;
    box.hi = lo;
    const int len = hi.x - lo.x;
    for (int k = lo.z; k < hi.z; ++k)
        for (int j = lo.y; j < hi.y; ++j) {
            const float* row = F + (lo.x + sy * j + sz * k);
            uint32_t any = 0;
            for (int x = 0; x < len; ++x) {  // vectorises: an OR over the bit patterns
                uint32_t u;
                std::memcpy(&u, row + x, sizeof u);
                any |= u;
            }
            if (!any) continue;
            int first = 0, last = len - 1;
            auto nz = [&](int x) {
                uint32_t u;
                std::memcpy(&u, row + x, sizeof u);
                return u != 0;
            };
            while (!nz(first)) ++first;
            while (!nz(last)) --last;
            box.lo = glm::min(box.lo, Vec3i(lo.x + first, j, k));
            box.hi = glm::max(box.hi, Vec3i(lo.x + last + 1, j + 1, k + 1));
        }
    return box;
}

}  // namespace

void extendSpeed(const LevelSet& ls, ScalarGrid* speed, ReinitScratch* scratch) {
    thread_local ReinitScratch tScratch;
    thread_local ExtendScratch tExtend;
    ReinitScratch& s = scratch ? *scratch : tScratch;
    ExtendScratch& ex = tExtend;  // the calling thread's: the workers below use it by reference
    CORRODE_ASSERT(speed->size() == ls.shape().size, "speed grid must match the level set");
    const Vec3i n = ls.shape().size;
    if (n.x < 2 || n.y < 2 || n.z < 2) return;  // no interpolation cube fits
    const float h = ls.spacing();
    const float w = ls.bandWidth();
    const int64_t sy = n.x, sz = int64_t(n.x) * n.y;
    const float* phi = ls.phi.data().data();
    float* F = speed->data().data();
    const BrickMask& mask = ls.bricks;
    collectActiveBricks(mask, &s.bricks);
    const int64_t count = int64_t(s.bricks.size());

    // Reach of a band cell's interpolation cube, in cells along each axis: the foot point lies
    // within |phi| / h <= bandCells cells, its cube one more; one cell more covers rounding.
    // Beyond a brick's width the neighbour boxes would not cover it: then every cell is visited.
    const int reach = int(std::ceil(ls.bandCells)) + 2;
    const bool skipZero = reach <= kBrickSize;
    const Vec3i nb = mask.bricks();
    if (skipZero) {
        ex.listed.assign(size_t(mask.brickCount()), 0);
        ex.nonZero.resize(size_t(mask.brickCount()));
        ex.scan.clear();
        for (int64_t b : s.bricks) {
            const Vec3i c = mask.brickCoord(b);
            for (int dz = -1; dz <= 1; ++dz)
                for (int dy = -1; dy <= 1; ++dy)
                    for (int dx = -1; dx <= 1; ++dx) {
                        const Vec3i q = c + Vec3i(dx, dy, dz);
                        if (q.x < 0 || q.y < 0 || q.z < 0 || q.x >= nb.x || q.y >= nb.y ||
                            q.z >= nb.z)
                            continue;
                        const int64_t qi = mask.brickIndex(q.x, q.y, q.z);
                        if (ex.listed[size_t(qi)]) continue;
                        ex.listed[size_t(qi)] = 1;
                        ex.scan.push_back(qi);
                    }
        }
        parallelFor(0, int64_t(ex.scan.size()), 8, [&](int64_t b0, int64_t b1) {
            for (int64_t q = b0; q < b1; ++q) {
                const int64_t b = ex.scan[size_t(q)];
                ex.nonZero[size_t(b)] = nonZeroBox(mask, b, F, sy, sz);
            }
        });
    }

    parallelFor(0, count, 4, [&](int64_t b0, int64_t b1) {
        for (int64_t bi = b0; bi < b1; ++bi) {
            const int64_t b = s.bricks[size_t(bi)];
            Vec3i lo, hi;
            mask.cellRange(b, &lo, &hi);
            if (skipZero) {
                // The cells within reach of a non-zero F: the grown neighbour boxes, clipped.
                Box work;
                const Vec3i c = mask.brickCoord(b);
                for (int dz = -1; dz <= 1; ++dz)
                    for (int dy = -1; dy <= 1; ++dy)
                        for (int dx = -1; dx <= 1; ++dx) {
                            const Vec3i q = c + Vec3i(dx, dy, dz);
                            if (q.x < 0 || q.y < 0 || q.z < 0 || q.x >= nb.x || q.y >= nb.y ||
                                q.z >= nb.z)
                                continue;
                            const Box& o = ex.nonZero[size_t(mask.brickIndex(q.x, q.y, q.z))];
                            if (o.empty()) continue;
                            if (work.empty()) {
                                work = o;
                            } else {
                                work.lo = glm::min(work.lo, o.lo);
                                work.hi = glm::max(work.hi, o.hi);
                            }
                        }
                if (work.empty()) continue;  // F is +0 all around: nothing changes
                lo = glm::max(lo, work.lo - reach);
                hi = glm::min(hi, work.hi + reach);
                if (!(lo.x < hi.x && lo.y < hi.y && lo.z < hi.z)) continue;
            }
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
