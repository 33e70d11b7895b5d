#include "levelset/reinit.h"

#include <algorithm>
#include <cmath>
#include <cstring>

#include "core/assert.h"
#include "core/memory.h"
#include "core/parallel.h"
#include "levelset/brick_kernels.h"

namespace corrode {
namespace {

constexpr int kB = kBrickSize;
constexpr int kHalo = 2;                          // the second-order update reads 2 cells out
constexpr int kTileFloats = (kB + 2 * kHalo) * (kB + 2 * kHalo) * (kB + 2 * kHalo);
// slotFlags bits: the slot holds a band cell (set by the flags pass at the end), and a write
// changed one of its cells (the starting field, a sweep's commit, or the clamp of a new slot).
constexpr uint8_t kSlotBand = 1, kSlotChanged = 2;
// The `fixed` flags of a row without interface cells.
alignas(32) constexpr float kNoFixedCells[kBrickSize] = {};

// ---- Step 1: interface cells -------------------------------------------------------------

// Distance estimate d = |phi| h / sqrt(g2) of 8 consecutive cells (see reinit.h, step 1), and
// whether each has a 6-neighbour of the other sign (1) or not (0).
CORRODE_INLINE void interfaceDistanceRow(const float* __restrict c, int64_t sy, int64_t sz,
                                         float h, float* __restrict d, float* __restrict cross) {
    for (int x = 0; x < kB; ++x) {
        const float* p = c + x;
        const float pc = p[0];
        const bool inside = pc < 0.0f;
        const float ac = std::abs(pc);
        float g2 = 0.0f, cr = 0.0f;
        auto axis = [&](int64_t st) {
            const float pm = p[-st], pp = p[st];
            const bool om = (pm < 0.0f) != inside, op = (pp < 0.0f) != inside;
            // One-sided descent of |phi| toward the interface, in phi units per cell.
            const float dm = om ? ac + std::abs(pm) : ac - std::abs(pm);
            const float dp = op ? ac + std::abs(pp) : ac - std::abs(pp);
            const float best = std::max(std::max(dm, dp), 0.0f);
            g2 += best * best;
            cr = (om || op) ? 1.0f : cr;
        };
        axis(1);
        axis(sy);
        axis(sz);
        // d = |phi_c| / |grad phi|, |grad phi| = sqrt(g2) / h. g2 > 0 on interface cells.
        d[x] = g2 > 0.0f ? ac * h / std::sqrt(g2) : 0.0f;
        cross[x] = cr;
    }
}

CORRODE_KERNEL_CLONES void interfaceDistanceRowK(const float* __restrict c, int64_t sy,
                                                 int64_t sz, float h, float* __restrict d,
                                                 float* __restrict cross) {
    interfaceDistanceRow(c, sy, sz, h, d, cross);
}

// Final values of the interface cells of a row: phi_c * mean over crossing edges of
// s_e = (d_c + d_n) / (|phi_c| + |phi_n|), clamped to the band. d0: the row's estimates; dLeft,
// dRight: those of the cells past its ends along x; dn: the rows across y and z (-y, +y, -z, +z).
CORRODE_KERNEL_CLONES void interfaceScaleRow(const float* __restrict c, int64_t sy, int64_t sz,
                                             const float* __restrict d0, float dLeft,
                                             float dRight, const float* const* dn, float w,
                                             float* __restrict value) {
    // The row's estimates shifted by one cell each way, joined in registers (a vector load of
    // an array written piecewise would stall: see gatherLanes in brick_kernels.h).
    Lanes8 row;
    std::memcpy(&row, d0, sizeof(row));
    const Lanes8 ends = {dLeft, dRight, 0.0f, 0.0f, 0.0f, 0.0f, 0.0f, 0.0f};
    const Lanes8 left = __builtin_shufflevector(row, ends, 8, 0, 1, 2, 3, 4, 5, 6);
    const Lanes8 right = __builtin_shufflevector(row, ends, 1, 2, 3, 4, 5, 6, 7, 9);
    alignas(32) float dl[kB], dr[kB];
    std::memcpy(dl, &left, sizeof(dl));
    std::memcpy(dr, &right, sizeof(dr));
    const float* __restrict dd[6] = {dl, dr, dn[0], dn[1], dn[2], dn[3]};
    const int64_t off[6] = {-1, 1, -sy, sy, -sz, sz};
    for (int x = 0; x < kB; ++x) {
        const float pc = c[x];
        const bool inside = pc < 0.0f;
        const float ac = std::abs(pc);
        float sum = 0.0f, count = 0.0f;
        for (int dir = 0; dir < 6; ++dir) {
            const float pn = c[x + off[dir]];
            const bool other = (pn < 0.0f) != inside;
            const float den = ac + std::abs(pn);
            const float se = (d0[x] + dd[dir][x]) / (den > 0.0f ? den : 1.0f);
            sum += other ? se : 0.0f;
            count += other ? 1.0f : 0.0f;
        }
        const float v = std::min(ac * sum / std::max(count, 1.0f), w);
        value[x] = inside ? -v : v;
    }
}

// Row masks of a brick (bit y + 8 z), from its source rows (src: the brick's first cell, strides
// 1, sy, sz, valid at least one cell past every face): `cross`, the rows holding an interface
// cell (a cell with a 6-neighbour of the other sign); `band`, those holding a cell with
// |phi| < w; `past`, those holding one with |phi| > w. Works on sign bits: each row and each
// row next to the brick is read once.
struct BrickRows {
    uint64_t cross = 0, band = 0, past = 0;
};
CORRODE_INLINE BrickRows brickRows(const float* src, int64_t sy, int64_t sz, float w) {
    // Inside bits of rows y, z in [-1, 8] (x in [0, 8)); the corner rows are never read.
    uint32_t in[kB + 2][kB + 2];
    for (int z = -1; z <= kB; ++z)
        for (int y = -1; y <= kB; ++y) {
            const bool edgeY = y < 0 || y >= kB, edgeZ = z < 0 || z >= kB;
            if (edgeY && edgeZ) continue;
            in[z + 1][y + 1] = insideBits8(src + z * sz + y * sy);
        }
    BrickRows r;
    for (int z = 0; z < kB; ++z)
        for (int y = 0; y < kB; ++y) {
            const float* row = src + z * sz + y * sy;
            const uint32_t own = in[z + 1][y + 1];
            // The row's x neighbours: cells -1 .. 6 and 1 .. 8, as bits of the cells they border.
            const uint32_t left = ((own << 1) | uint32_t(row[-1] < 0.0f)) & 0xffu;
            const uint32_t right = (own >> 1) | (uint32_t(row[kB] < 0.0f) << (kB - 1));
            const uint32_t other = (own ^ left) | (own ^ right) | (own ^ in[z + 1][y]) |
                                   (own ^ in[z + 1][y + 2]) | (own ^ in[z][y + 1]) |
                                   (own ^ in[z + 2][y + 1]);
            uint32_t inBand, pastBand;
            rangeBits8(row, w, &inBand, &pastBand);
            const uint64_t bit = uint64_t(1) << (y + kB * z);
            if (other) r.cross |= bit;
            if (inBand) r.band |= bit;
            if (pastBand) r.past |= bit;
        }
    return r;
}

// ---- Step 2: Jacobi sweeps of the Godunov update -----------------------------------------

// One axis of the update: upwind value u1 (the smaller of the two neighbours, relative to the
// cell's side), and the second-order pair when the next cell on that side, u2 <= u1.
CORRODE_INLINE void upwindAxis(const float* p, int64_t st, float s, float* alpha, float* beta) {
    const float vm1 = s * p[-st], vp1 = s * p[st];
    const float vm2 = s * p[-2 * st], vp2 = s * p[2 * st];
    const bool left = vm1 <= vp1;
    const float u1 = left ? vm1 : vp1;
    const float u2 = left ? vm2 : vp2;
    const bool second = u2 <= u1;
    *alpha = second ? 2.25f : 1.0f;  // ((3/2)^2: (3u - 4u1 + u2) / 2h = (3/2)(u - beta) / h)
    *beta = second ? (4.0f * u1 - u2) * (1.0f / 3.0f) : u1;
}

// Orders two axes by beta (alpha travels along).
CORRODE_INLINE void sortPair(float* a0, float* b0, float* a1, float* b1) {
    const bool swap = *b1 < *b0;
    const float a = swap ? *a1 : *a0, b = swap ? *b1 : *b0;
    *a1 = swap ? *a0 : *a1;
    *b1 = swap ? *b0 : *b1;
    *a0 = a;
    *b0 = b;
}

// Largest of the first `lanes` of 8 non-negative values.
CORRODE_INLINE float rowMax(const float* v, int lanes) {
    if (lanes == kB)
        return std::max(std::max(std::max(v[0], v[1]), std::max(v[2], v[3])),
                        std::max(std::max(v[4], v[5]), std::max(v[6], v[7])));
    float m = 0.0f;
    for (int x = 0; x < lanes; ++x) m = std::max(m, v[x]);
    return m;
}

// One Jacobi sweep of kLanes cells: out = sign * min(u, w) for free cells, phi for fixed cells,
// and change = |out - phi|. With `monotone` != 0 a free cell's |phi| never grows. A brick row
// (kPacked false) reads the field through qx, its first cell, with strides 1, sy, sz; packed
// rows (kPacked true, jacobiPair) read one array per axis, qx, qy and qz pointing at its centre
// line, with a stride of kLanes cells between stencil offsets.
template <int kLanes, bool kPacked>
CORRODE_INLINE void jacobiLanes(const float* __restrict qx, const float* __restrict qy,
                                const float* __restrict qz, int64_t sy, int64_t sz,
                                const float* __restrict fixed, float h, float w, float monotone,
                                float* __restrict out, float* __restrict change) {
    const float* cy = kPacked ? qy : qx;
    const float* cz = kPacked ? qz : qx;
    const int64_t stX = kPacked ? kLanes : 1, stY = kPacked ? kLanes : sy;
    const int64_t stZ = kPacked ? kLanes : sz;
    for (int x = 0; x < kLanes; ++x) {
        const float pc = qx[x];
        const float s = pc < 0.0f ? -1.0f : 1.0f;
        float a0, b0, a1, b1, a2, b2;
        upwindAxis(qx + x, stX, s, &a0, &b0);
        upwindAxis(cy + x, stY, s, &a1, &b1);
        upwindAxis(cz + x, stZ, s, &a2, &b2);
        sortPair(&a0, &b0, &a1, &b1);
        sortPair(&a1, &b1, &a2, &b2);
        sortPair(&a0, &b0, &a1, &b1);
        // Solve sum_a alpha_a (u - beta_a)^2 = h^2 over the axes with beta_a < u (Godunov):
        // one axis (u = beta + h / sqrt(alpha)) where that stays below beta_1, else two where
        // their root stays below beta_2, else three. The two-axis quadratic
        // g(u) = A2 u^2 - 2 B2 u + C2 grows for u above beta_0 and beta_1, so its root is at most
        // beta_2 exactly where g(beta_2) >= 0: the test needs no root, and each lane takes one
        // square root and one division, for the quadratic it uses.
        const float u1 = b0 + h * (a0 != 1.0f ? (2.0f / 3.0f) : 1.0f);
        const float A2 = a0 + a1, B2 = a0 * b0 + a1 * b1;
        const float C2 = a0 * b0 * b0 + a1 * b1 * b1 - h * h;
        const float A3 = A2 + a2, B3 = B2 + a2 * b2, C3 = C2 + a2 * b2 * b2;
        const bool two = (A2 * b2 - (B2 + B2)) * b2 + C2 >= 0.0f;
        const float A = two ? A2 : A3, B = two ? B2 : B3, C = two ? C2 : C3;
        const float un = (B + std::sqrt(std::max(B * B - A * C, 0.0f))) / A;
        float u = std::min(u1 <= b1 ? u1 : un, w);
        // Late sweeps only lower values (|phi| = s phi here): a decreasing sequence bounded
        // below always settles, where second-order Jacobi updates can cycle.
        u = monotone != 0.0f ? std::min(u, s * pc) : u;
        const float v = s * u;
        const float o = fixed[x] != 0.0f ? pc : v;
        out[x] = o;
        change[x] = std::abs(o - pc);
    }
}

// One Jacobi sweep of a brick row (see jacobiLanes). Returns the largest change over the row's
// first `lanes` cells (the rest lie past the grid). Inlined into sweepRows (the vectorized
// clone) with the reduction, so the row's changes never leave registers.
CORRODE_INLINE float jacobiRow(const float* __restrict c, int64_t sy, int64_t sz,
                               const float* __restrict fixed, float h, float w, float monotone,
                               int lanes, float* __restrict out) {
    float change[kB];
    jacobiLanes<kB, false>(c, c, c, sy, sz, fixed, h, w, monotone, out, change);
    return rowMax(change, lanes);
}

// True when a sweep can change some cell of the row: a cell is inside the band, or a
// 6-neighbour is closer than w - h / sqrt(3) (the smallest Godunov step is h / sqrt(3)).
CORRODE_INLINE bool rowNeedsSweep(const float* c, int64_t sy, int64_t sz, float h, float w) {
    const float near = w - 0.57735f * h;
    int count = (std::abs(c[-1]) < near) + (std::abs(c[kB]) < near);
    for (int x = 0; x < kB; ++x) {
        const float own = std::abs(c[x]);
        const float nb = std::min(std::min(std::abs(c[x - sy]), std::abs(c[x + sy])),
                                  std::min(std::abs(c[x - sz]), std::abs(c[x + sz])));
        count += (own < w) | (nb < near);  // integer sum: vectorizes, a float one would not
    }
    return count != 0;
}

// The Jacobi sweeps of two whole rows at once in 16 lanes (the wide kernel): each row's stencil
// (+-1, +-2 cells along each axis) packed into one array per axis, as packPieces does for the
// advection's WENO stencils. Each lane computes exactly what it would in its own row.
constexpr int kWide = 2 * kB;
// (Called only by the wide kernel: where it is not built, clang would note the body unused.)
[[maybe_unused]] CORRODE_INLINE void jacobiPair(const float* const c[2], int64_t sy, int64_t sz,
                               const float* const fixed[2], float h, float w, float monotone,
                               float* __restrict o, float* __restrict change) {
    alignas(64) float px[2 * kHalo + 1][kWide], py[2 * kHalo + 1][kWide],
        pz[2 * kHalo + 1][kWide], fp[kWide];
    for (int d = -kHalo; d <= kHalo; ++d) {
        gatherLanes<kB, kWide>(c, d, px[d + kHalo]);
        if (d == 0) continue;
        gatherLanes<kB, kWide>(c, d * sy, py[d + kHalo]);
        gatherLanes<kB, kWide>(c, d * sz, pz[d + kHalo]);
    }
    gatherLanes<kB, kWide>(fixed, 0, fp);
    jacobiLanes<kWide, true>(px[kHalo], py[kHalo], pz[kHalo], 0, 0, fp, h, w, monotone, o, change);
}

// One sweep over the rows `rows` of a brick (src: the brick's first cell, strides 1, sy, sz,
// valid kHalo cells past every face; dim: the brick's cells inside the grid). Rows outside
// `live` are screened first (rowNeedsSweep) and join it when they pass; a row that once needed
// a sweep is not screened again: where it no longer does, its cells sit at +-w and the sweep
// leaves them there. `fixed` holds the interface flags of the rows in `iface`. Returns the rows
// whose values changed, those that moved by more than rowTol, and the largest change. The whole
// loop is one kernel (see brick_kernels.h), so its constants stay in registers from row to row.
struct SweepResult {
    uint64_t changed = 0, moved = 0, live = 0;
    float worst = 0.0f;
};
template <bool kPairs>
CORRODE_INLINE SweepResult sweepRowsBody(const float* src, int64_t sy, int64_t sz, uint64_t rows,
                                         uint64_t live, uint64_t iface, const float* fixed,
                                         int dimX, int dimY, int dimZ, float h, float w,
                                         float monotone, float rowTol, float* out) {
    SweepResult result;
    // Rows inside the grid: y < dimY in every z plane below dimZ.
    const uint64_t yRows = (uint64_t(1) << dimY) - 1;
    const uint64_t zRows = dimZ >= kB ? ~uint64_t(0) : (uint64_t(1) << (kB * dimZ)) - 1;
    rows &= (yRows * 0x0101010101010101ull) & zRows;
    // Screening and sweeping are separate loops: with the screen inside the sweep loop the
    // compiler no longer vectorizes jacobiRow.
    for (uint64_t screen = rows & ~live; screen; screen &= screen - 1) {
        const int r = __builtin_ctzll(screen);
        if (rowNeedsSweep(brickRow(src, r, sy, sz), sy, sz, h, w))
            live |= uint64_t(1) << r;
    }
    auto note = [&](int r, float worst) {
        const uint64_t bit = uint64_t(1) << r;
        result.worst = std::max(result.worst, worst);
        if (worst > 0.0f) result.changed |= bit;
        if (worst > rowTol) result.moved |= bit;
    };
    uint64_t todo = rows & live;
    if constexpr (kPairs) {
        // Whole rows two at a time; an odd one out (and partial rows) below, alone.
        while (dimX == kB && (todo & (todo - 1))) {
            int r[2];
            const float* c[2];
            const float* fx[2];
            for (int k = 0; k < 2; ++k) {
                r[k] = __builtin_ctzll(todo);
                todo &= todo - 1;
                c[k] = brickRow(src, r[k], sy, sz);
                fx[k] = (iface >> r[k]) & 1 ? fixed + kB * r[k] : kNoFixedCells;
            }
            alignas(64) float o[kWide], change[kWide];
            jacobiPair(c, sy, sz, fx, h, w, monotone, o, change);
            for (int k = 0; k < 2; ++k) {
                std::memcpy(out + kB * r[k], o + kB * k, sizeof(float) * kB);
                note(r[k], rowMax(change + kB * k, kB));
            }
        }
    }
    for (; todo; todo &= todo - 1) {
        const int r = __builtin_ctzll(todo);
        const int l0 = kB * r;
        const float* rowFixed = (iface >> r) & 1 ? fixed + l0 : kNoFixedCells;
        note(r, jacobiRow(brickRow(src, r, sy, sz), sy, sz, rowFixed, h, w, monotone, dimX,
                          out + l0));
    }
    result.live = live;
    return result;
}
// The compiled variants: 8 lanes (AVX2 or the baseline), and 16 (AVX-512: kernels.h).
#define CORRODE_SWEEP_KERNEL(attributes, name, pairs)                                           \
    attributes SweepResult name(const float* src, int64_t sy, int64_t sz, uint64_t rows,        \
                                uint64_t live, uint64_t iface, const float* fixed, int dimX,    \
                                int dimY, int dimZ, float h, float w, float monotone,           \
                                float rowTol, float* out) {                                     \
        return sweepRowsBody<pairs>(src, sy, sz, rows, live, iface, fixed, dimX, dimY, dimZ, h, \
                                    w, monotone, rowTol, out);                                  \
    }
CORRODE_SWEEP_KERNEL(CORRODE_KERNEL_CLONES, sweepRows, false)
#if defined(CORRODE_WIDE_KERNELS)
CORRODE_SWEEP_KERNEL(CORRODE_WIDE_KERNEL, sweepRowsWide, true)
#endif
#undef CORRODE_SWEEP_KERNEL

// clamp(src, -w, w) of a row's 8 cells into dst (the pointers never alias). It compiles to
// scalar min/max in the passes below; a vectorized form measured no faster there.
CORRODE_INLINE void clampRow(const float* __restrict src, float w, float* __restrict dst) {
    for (int x = 0; x < kB; ++x) dst[x] = std::clamp(src[x], -w, w);
}

// A row of the starting field: the interface cells' values where `fixed`, elsewhere the entry
// values clamped to the band. Returns how many of the first `lanes` cells differ from their
// entry values (the rest lie past the grid). min/max (not std::clamp, the same values) and an
// integer count keep the loop vectorized.
CORRODE_KERNEL_CLONES int startRow(const float* __restrict fixed, const float* __restrict value,
                                   const float* __restrict old, float w, int lanes,
                                   float* __restrict out) {
    int changed = 0;
    for (int x = 0; x < kB; ++x) {
        const float o = fixed[x] != 0.0f ? value[x] : std::min(std::max(old[x], -w), w);
        out[x] = o;
        changed += int(o != old[x]) & int(x < lanes);
    }
    return changed;
}

// A brick row's cells: a copy of constant size (inlined) for a whole row, the usual case.
CORRODE_INLINE void copyRow(float* dst, const float* src, size_t bytes) {
    if (bytes == sizeof(float) * kB) std::memcpy(dst, src, sizeof(float) * kB);
    else std::memcpy(dst, src, bytes);
}

void copyBrickOut(const float* slotData, const BrickMask& mask, int64_t brick, const Vec3i& n,
                  float* phi) {
    Vec3i lo, hi;
    mask.cellRange(brick, &lo, &hi);
    const int64_t sy = n.x, sz = int64_t(n.x) * n.y;
    for (int z = 0; z < hi.z - lo.z; ++z)
        for (int y = 0; y < hi.y - lo.y; ++y)
            copyRow(phi + (lo.x + sy * (lo.y + y) + sz * (lo.z + z)), slotData + kB * (y + kB * z),
                    sizeof(float) * size_t(hi.x - lo.x));
}

void copyBrickIn(const float* phi, const BrickMask& mask, int64_t brick, const Vec3i& n,
                 float* slotData) {
    Vec3i lo, hi;
    mask.cellRange(brick, &lo, &hi);
    const int64_t sy = n.x, sz = int64_t(n.x) * n.y;
    for (int z = 0; z < hi.z - lo.z; ++z)
        for (int y = 0; y < hi.y - lo.y; ++y)
            copyRow(slotData + kB * (y + kB * z), phi + (lo.x + sy * (lo.y + y) + sz * (lo.z + z)),
                    sizeof(float) * size_t(hi.x - lo.x));
}

// Row masks: bit y + 8 z of a uint64_t stands for row (y, z) of a brick.
constexpr uint64_t kLowRows[3] = {0, 0x0101010101010101ull, 0x0303030303030303ull};  // y < d

// Rows of a brick whose second-order update reads a row in `own` (+-1, +-2 in y and z, the row
// itself), plus those reading rows of the face neighbours' masks (-x, +x, -y, +y, -z, +z; 0
// when absent): x neighbours read a row's end cells, y and z neighbours their last two rows.
inline uint64_t readersOf(uint64_t own, const uint64_t nbMask[6]) {
    uint64_t m = own | nbMask[0] | nbMask[1];
    for (int d = 1; d <= 2; ++d) {
        const uint64_t keepUp = ~(kLowRows[d]), keepDown = ~(kLowRows[d] << (8 - d));
        m |= (own << d) & keepUp;      // row y - d changed -> row y reads it
        m |= (own >> d) & keepDown;    // row y + d changed
        m |= own << (8 * d);           // z - d
        m |= own >> (8 * d);           // z + d
        m |= (nbMask[2] >> (8 - d)) & kLowRows[d];           // -y brick's top rows -> our y < d
        m |= (nbMask[3] & kLowRows[d]) << (8 - d);           // +y brick's bottom rows -> y >= 8-d
        m |= nbMask[4] >> (8 * (8 - d));                     // -z brick's top planes -> z < d
        m |= nbMask[5] << (8 * (8 - d));                     // +z brick's bottom planes
    }
    return m;
}

// Whether a cell of brick face f (-x, +x, -y, +y, -z, +z) of a slot's values lies within
// `near` of the surface; dim: the brick's cells inside the grid. Whole bricks count over the 64
// face cells without a branch (vectorized).
bool faceNear(const float* out, int f, const Vec3i& dim, float near) {
    if (dim == Vec3i(kB)) {
        int count = 0;
        const int axis = f / 2, layer = (f & 1) ? kB - 1 : 0;
        if (axis == 0) {
            for (int r = 0; r < kB * kB; ++r) count += std::abs(out[layer + kB * r]) < near;
        } else if (axis == 1) {
            for (int z = 0; z < kB; ++z)
                for (int x = 0; x < kB; ++x) count += std::abs(out[x + kB * (layer + kB * z)]) < near;
        } else {
            for (int c = 0; c < kB * kB; ++c) count += std::abs(out[c + kB * kB * layer]) < near;
        }
        return count != 0;
    }
    const int axis = f / 2;
    Vec3i flo(0), fhi = dim;  // the face layer of this brick toward the face
    if (f & 1) flo[axis] = dim[axis] - 1;
    else fhi[axis] = 1;
    for (int z = flo.z; z < fhi.z; ++z)
        for (int y = flo.y; y < fhi.y; ++y)
            for (int x = flo.x; x < fhi.x; ++x)
                if (std::abs(out[x + kB * (y + kB * z)]) < near) return true;
    return false;
}

// Per-slot buffers only grow (their contents are rewritten before use), so a warm scratch never
// allocates or clears.
template <class V>
void growTo(V* v, size_t size) {
    if (v->size() < size) resizeLarge(v, size);
}

// The per-slot buffers for `slots` visited bricks (ifaceValue, per Active slot, apart).
void growSlots(ReinitScratch* s, size_t slots) {
    growTo(&s->old, slots * kBrickCells);
    growTo(&s->out, slots * kBrickCells);
    growTo(&s->fixed, slots * kBrickCells);
    growTo(&s->slotChange, slots);
    growTo(&s->slotFlags, slots);
    growTo(&s->dirty, slots);
    growTo(&s->next, slots);
    growTo(&s->commitRows, slots);
    growTo(&s->spillFaces, slots);
}

}  // namespace

void reserveReinitScratch(int64_t slots, ReinitScratch* scratch) {
    const size_t n = size_t(std::max<int64_t>(slots, 0));
    growSlots(scratch, n);
    growTo(&scratch->ifaceValue, n * kBrickCells);
}

void reinitialize(LevelSet* ls, ReinitScratch* scratch) {
    thread_local ReinitScratch tScratch;
    ReinitScratch& s = scratch ? *scratch : tScratch;
#ifdef CORRODE_MUTANT_REINIT_SKIPPED
    (void)s;
    return;  // mutant (scripts/mutants.sh): reinitialization skipped
#endif
    CORRODE_ASSERT(ls->bandCells >= 1.0f && ls->bandCells <= 8.0f,
                   "reinitialize needs 1 <= bandCells <= 8");
    const GridShape& shape = ls->shape();
    s.sweeps = 0;
    if (shape.cellCount() == 0) return;
    const Vec3i n = shape.size;
    const float h = ls->spacing();
    const float w = ls->bandWidth();
    BrickMask& mask = ls->bricks;
    float* phi = ls->phi.data().data();
    const int64_t brickCount = mask.brickCount();
    const Vec3i nb = mask.bricks();

    // Slots: the Active bricks first.
    s.bricks.clear();
    s.slotOf.assign(size_t(brickCount), -1);
    for (int64_t b = 0; b < brickCount; ++b)
        if (mask.active(b)) {
            s.slotOf[size_t(b)] = int32_t(s.bricks.size());
            s.bricks.push_back(b);
        }
    // Held bricks (ReinitScratch::held): read as they are, never visited or added.
    if (int64_t(s.held.size()) == brickCount)
        for (int64_t b = 0; b < brickCount; ++b)
            if (s.held[size_t(b)] && s.slotOf[size_t(b)] == -1) s.slotOf[size_t(b)] = -3;
    const int64_t activeCount = int64_t(s.bricks.size());
    auto resizeSlots = [&](size_t slots) { growSlots(&s, slots); };
    resizeSlots(size_t(activeCount));

    // Slot neighbours across the 6 faces (-x, +x, -y, +y, -z, +z), -1 when not visited.
    auto linkSlots = [&]() {
        const int64_t slots = int64_t(s.bricks.size());
        s.faceSlot.resize(size_t(slots) * 6);
        parallelFor(0, slots, 4 * brickGrain(slots), [&](int64_t b0, int64_t b1) {
            for (int64_t slot = b0; slot < b1; ++slot) {
                const Vec3i c = mask.brickCoord(s.bricks[size_t(slot)]);
                for (int f = 0; f < 6; ++f) {
                    Vec3i q = c;
                    q[f / 2] += (f & 1) ? 1 : -1;
                    int32_t v = -1;
                    if (q.x >= 0 && q.y >= 0 && q.z >= 0 && q.x < nb.x && q.y < nb.y && q.z < nb.z)
                        v = std::max(s.slotOf[size_t(mask.brickIndex(q.x, q.y, q.z))], int32_t(-1));
                    s.faceSlot[size_t(slot) * 6 + f] = v;
                }
            }
        });
    };
    linkSlots();

    // 1. Interface cells of the Active bricks, from the field as it is on entry; every other
    //    cell starts from its current value (clamped to the band). First each cell's distance
    //    estimate d (kept in `out` for now) and its interface flag, then the edge scale factors,
    //    which need the neighbours' d (interface neighbours lie in Active bricks too).
    s.ifaceRows.assign(size_t(activeCount), 0);
    s.clampRows.assign(size_t(activeCount), 0);
    s.liveRows.assign(size_t(activeCount), 0);
    // Both passes of step 1 read one cell around the rows they visit (a gathered tile needs
    // only those rows).
    uint16_t allRowsNear[kB + 2 * kHalo];
    tileRowsRead<kHalo, 1>(~uint64_t(0), allRowsNear);
    parallelFor(0, activeCount, brickGrain(activeCount), [&](int64_t b0, int64_t b1) {
        float tile[kTileFloats];
        for (int64_t slot = b0; slot < b1; ++slot) {
            Vec3i lo, hi;
            mask.cellRange(s.bricks[size_t(slot)], &lo, &hi);
            int64_t sy, sz;
            const float* src = brickSource<kHalo>(phi, n, lo, TileBorder::Clamp, w, tile, &sy,
                                                  &sz, allRowsNear);
            float* old = s.old.data() + slot * kBrickCells;
            float* dist = s.out.data() + slot * kBrickCells;
            float* fixed = s.fixed.data() + slot * kBrickCells;
            const BrickRows masks = brickRows(src, sy, sz, w);
            for (int r = 0; r < kB * kB; ++r) {
                const float* row = brickRow(src, r, sy, sz);
                const int l0 = kB * r;
                if (masks.cross & (uint64_t(1) << r)) {
                    // Interface cells: their entry values, distance estimates (kept in `out`
                    // until the scale step below has read them) and flags.
                    std::memcpy(old + l0, row, sizeof(float) * kB);
                    interfaceDistanceRowK(row, sy, sz, h, dist + l0, fixed + l0);
                } else {
                    // No interface cell: the row starts the sweeps from its clamped values.
                    clampRow(row, w, dist + l0);
                }
            }
            s.ifaceRows[size_t(slot)] = masks.cross;
            s.clampRows[size_t(slot)] = masks.past;
            s.slotFlags[size_t(slot)] = 0;
            s.liveRows[size_t(slot)] = masks.band;
        }
    });
    // (only grows, as the slot buffers: a call with more slots than the last one would otherwise
    // zero the new part, serially, before the rows below write it; only interface rows written
    // here are read)
    growTo(&s.ifaceValue, size_t(activeCount) * kBrickCells);
    parallelFor(0, activeCount, brickGrain(activeCount), [&](int64_t b0, int64_t b1) {
        float tile[kTileFloats];
        for (int64_t slot = b0; slot < b1; ++slot) {
            uint64_t rows = s.ifaceRows[size_t(slot)];
            if (rows == 0) continue;
            Vec3i lo, hi;
            mask.cellRange(s.bricks[size_t(slot)], &lo, &hi);
            int64_t sy, sz;
            uint16_t tileRows[kB + 2 * kHalo];
            tileRowsRead<kHalo, 1>(rows, tileRows);
            const float* src = brickSource<kHalo>(phi, n, lo, TileBorder::Clamp, w, tile, &sy,
                                                  &sz, tileRows);
            const float* dist = s.out.data() + slot * kBrickCells;
            const int32_t* fs = s.faceSlot.data() + slot * 6;
            float* value = s.ifaceValue.data() + slot * kBrickCells;
            // d of cell (x, y, z) of this brick's neighbourhood; |phi| where the brick holding
            // it was not Active (then it is no interface cell and never a crossing neighbour
            // of a healthy field). Only the values of interface cells are used: the others
            // hold their clamped phi here.
            auto dAt = [&](int x, int y, int z) {
                int f = -1;
                if (x < 0) f = 0; else if (x >= kB) f = 1;
                else if (y < 0) f = 2; else if (y >= kB) f = 3;
                else if (z < 0) f = 4; else if (z >= kB) f = 5;
                if (f < 0) return dist[x + kB * (y + kB * z)];
                const int32_t o = fs[f];
                if (o < 0) return std::abs(src[x + sy * y + sz * z]);
                const int xx = (x + kB) % kB, yy = (y + kB) % kB, zz = (z + kB) % kB;
                return s.out[size_t(o) * kBrickCells + size_t(xx + kB * (yy + kB * zz))];
            };
            while (rows) {
                const int r = __builtin_ctzll(rows);
                rows &= rows - 1;
                const int y = r % kB, z = r / kB;
                const float* row = src + z * sz + y * sy;
                // The rows across y and z: a whole row of this slot or of a face neighbour's,
                // else (no Active neighbour) |phi| cell by cell, into `tmp`. Along x the kernel
                // shifts the row itself, given the end cells from the x neighbours.
                float tmp[4][kB];
                auto rowAt = [&](int yy, int zz, float* dst) -> const float* {
                    int f = -1;
                    if (yy < 0) f = 2; else if (yy >= kB) f = 3;
                    else if (zz < 0) f = 4; else if (zz >= kB) f = 5;
                    if (f < 0) return dist + kB * (yy + kB * zz);
                    if (fs[f] >= 0) {
                        const int wy = (yy + kB) % kB, wz = (zz + kB) % kB;
                        return s.out.data() + size_t(fs[f]) * kBrickCells +
                               size_t(kB * (wy + kB * wz));
                    }
                    for (int x = 0; x < kB; ++x) dst[x] = std::abs(src[x + sy * yy + sz * zz]);
                    return dst;
                };
                const float* dn[4] = {rowAt(y - 1, z, tmp[0]), rowAt(y + 1, z, tmp[1]),
                                      rowAt(y, z - 1, tmp[2]), rowAt(y, z + 1, tmp[3])};
                interfaceScaleRow(row, sy, sz, dist + kB * r, dAt(-1, y, z), dAt(kB, y, z), dn, w,
                                  value + kB * r);
            }
        }
    });
    // The starting field: fixed interface values, everything else as it was (clamped). Only the
    // rows holding interface cells or cells past the band differ from phi.
    parallelFor(0, activeCount, 4 * brickGrain(activeCount), [&](int64_t b0, int64_t b1) {
        const int64_t gy = n.x, gz = int64_t(n.x) * n.y;
        for (int64_t slot = b0; slot < b1; ++slot) {
            const uint64_t iface = s.ifaceRows[size_t(slot)];
            uint64_t rows = iface | s.clampRows[size_t(slot)];
            if (rows == 0) continue;
            const float* old = s.old.data() + slot * kBrickCells;
            const float* value = s.ifaceValue.data() + slot * kBrickCells;
            const float* fixed = s.fixed.data() + slot * kBrickCells;
            float* out = s.out.data() + slot * kBrickCells;
            Vec3i lo, hi;
            mask.cellRange(s.bricks[size_t(slot)], &lo, &hi);
            const Vec3i dim = hi - lo;
            const size_t bytes = sizeof(float) * size_t(dim.x);
            // Clamping changes a cell past the band; an interface row may keep its values.
            bool changed = s.clampRows[size_t(slot)] != 0;
            while (rows) {
                const int r = __builtin_ctzll(rows);
                rows &= rows - 1;
                const int l0 = kB * r;
                const int y = r % kB, z = r / kB;
                const bool inside = y < dim.y && z < dim.z;
                if (iface & (uint64_t(1) << r))
                    changed |= startRow(fixed + l0, value + l0, old + l0, w, inside ? dim.x : 0,
                                        out + l0) != 0;
                if (inside)
                    copyRow(phi + (lo.x + gy * (lo.y + y) + gz * (lo.z + z)), out + l0, bytes);
            }
            s.slotFlags[size_t(slot)] = changed ? kSlotChanged : 0;
        }
    });

    // 2. Jacobi sweeps, driven by change: a row is swept again only when a value its update
    //    reads (+-1, +-2 cells along each axis) changed by more than the tolerance, so rows far
    //    from any change cost nothing and skipping them is exact up to the tolerance. After
    //    each sweep, a neighbour brick is added wherever a face cell of a changed brick came
    //    within w - h / sqrt(3) of the surface (the band spills over); its rows are swept next.
    //    Every sweep screens out the rows that cannot change (no band cell, no neighbour near
    //    the band: all their cells sit at +-w and stay there), also when a change marked them.
    int maxSweeps = 3 * (int(std::ceil(1.7320508f * ls->bandCells)) + 3);
    if (s.sweepLimit > 0) maxSweeps = std::min(maxSweeps, s.sweepLimit);
    const float tol = kReinitTolerance * h;
    const float settle = kReinitSettleCells * h;
    const float nearFace = w - 0.57735f * h;
    s.dirty.assign(size_t(activeCount), ~uint64_t(0));
    s.next.assign(size_t(activeCount), 0);
    s.commitRows.assign(size_t(activeCount), 0);
    const int monotoneFrom = int(std::ceil(1.7320508f * ls->bandCells)) + 3;
    // Information travels one cell per sweep from the fixed interface cells: after
    // ceil(bandCells) sweeps every cell within bandCells - 1 of the surface has heard from it.
    const int settleSweeps = int(std::ceil(ls->bandCells));
    auto rowSweep = sweepRows;  // the sweep kernel (kernels.h)
#if defined(CORRODE_WIDE_KERNELS)
    if (wideKernelsEnabled()) rowSweep = sweepRowsWide;
#endif
    for (int sweep = 0; sweep < maxSweeps; ++sweep) {
        const int64_t slots = int64_t(s.bricks.size());
        const float monotone = sweep >= monotoneFrom ? 1.0f : 0.0f;
        // Once the first settleSweeps sweeps are done, only rows still moving by more than half
        // the settle limit drive further sweeps (see the early stop below): where a few cells
        // settle slowly (seams of a union, the band's spill), the rest of the band stops.
        const float rowTol = sweep + 1 >= settleSweeps ? 0.5f * settle : tol;
        // Rows that cannot change are skipped (exact: their cells are all at +-w and the update
        // keeps them there).
        parallelFor(0, slots, brickGrain(slots), [&](int64_t b0, int64_t b1) {
            float tile[kTileFloats];
            for (int64_t slot = b0; slot < b1; ++slot) {
                const uint64_t rows = s.dirty[size_t(slot)];
                if (rows == 0) {
                    s.slotChange[size_t(slot)] = 0.0f;
                    s.commitRows[size_t(slot)] = 0;
                    s.next[size_t(slot)] = 0;
                    continue;
                }
                Vec3i lo, hi;
                mask.cellRange(s.bricks[size_t(slot)], &lo, &hi);
                int64_t sy, sz;
                // A gathered tile needs only the rows this sweep reads.
                uint16_t tileRows[kB + 2 * kHalo];
                tileRowsRead<kHalo>(rows, tileRows);
                const float* src = brickSource<kHalo>(phi, n, lo, TileBorder::Far, 4.0f * w, tile,
                                                      &sy, &sz, tileRows);
                const Vec3i dim = hi - lo;
                const SweepResult res =
                    rowSweep(src, sy, sz, rows, s.liveRows[size_t(slot)], s.ifaceRows[size_t(slot)],
                             s.fixed.data() + slot * kBrickCells, dim.x, dim.y, dim.z, h, w,
                             monotone, rowTol, s.out.data() + slot * kBrickCells);
                s.liveRows[size_t(slot)] = res.live;
                s.commitRows[size_t(slot)] = res.changed;
                s.next[size_t(slot)] = res.moved;
                s.slotChange[size_t(slot)] = res.worst;
            }
        });
        ++s.sweeps;
        // The changed rows go back to phi. While a changed slot's values are at hand: does the
        // band spill across a face into a brick not visited yet (a bit per face)? Checked on
        // the slot's own copy of its values (`out` equals phi there after the commit). And the
        // next sweep's rows: those reading a row that moved by more than the tolerance, in this
        // brick or across a face (s.next holds the moved rows of every slot by now).
        parallelFor(0, slots, 4 * brickGrain(slots), [&](int64_t b0, int64_t b1) {
            const int64_t gy = n.x, gz = int64_t(n.x) * n.y;
            for (int64_t slot = b0; slot < b1; ++slot) {
                const int32_t* fs = s.faceSlot.data() + slot * 6;
                uint64_t nbMask[6];
                for (int f = 0; f < 6; ++f) nbMask[f] = fs[f] >= 0 ? s.next[size_t(fs[f])] : 0;
                s.dirty[size_t(slot)] = readersOf(s.next[size_t(slot)], nbMask);
                uint64_t rows = s.commitRows[size_t(slot)];
                s.spillFaces[size_t(slot)] = 0;
                if (rows != 0) s.slotFlags[size_t(slot)] |= kSlotChanged;
                // Every slot's faces are checked after the first sweep (the surface may have
                // moved toward a brick before this call, leaving nothing to change in the
                // sweeps), later only those of the slots whose values changed.
                if (rows == 0 && sweep != 0) continue;
                Vec3i lo, hi;
                mask.cellRange(s.bricks[size_t(slot)], &lo, &hi);
                const float* out = s.out.data() + slot * kBrickCells;
                const size_t bytes = sizeof(float) * size_t(hi.x - lo.x);
                while (rows) {
                    const int r = __builtin_ctzll(rows);
                    rows &= rows - 1;
                    copyRow(phi + (lo.x + gy * (lo.y + r % kB) + gz * (lo.z + r / kB)), out + kB * r, bytes);
                }
                const Vec3i c = mask.brickCoord(s.bricks[size_t(slot)]);
                uint8_t faces = 0;
                for (int f = 0; f < 6; ++f) {
                    if (fs[f] != -1) continue;
                    const int q = c[f / 2] + ((f & 1) ? 1 : -1);
                    if (q < 0 || q >= nb[f / 2]) continue;
                    if (faceNear(out, f, hi - lo, nearFace)) faces |= uint8_t(1u << f);
                }
                s.spillFaces[size_t(slot)] = faces;
            }
        });
        bool more = false;
        float sweepWorst = 0.0f;
        for (int64_t slot = 0; slot < slots; ++slot) {
            more |= s.dirty[size_t(slot)] != 0;
            sweepWorst = std::max(sweepWorst, s.slotChange[size_t(slot)]);
        }
        // Early stop for fields that are already near a distance (after an advection step):
        // after `settleSweeps` sweeps the cells within bandCells - 1 of the surface have
        // settled, the rows still moving by more than half the settle limit go on sweeping,
        // and once no cell moved by more than kReinitSettleCells the rest differs from the
        // converged values by less than about half that (in the outermost cell layer; a few
        // thousandths of a cell nearer the surface). Fields far from a distance keep moving by
        // more and run to convergence.
        if (sweep + 1 >= settleSweeps && sweepWorst <= settle) more = false;
        for (int64_t slot = 0; slot < slots; ++slot) {
            const uint8_t faces = s.spillFaces[size_t(slot)];
            if (faces == 0) continue;
            const Vec3i c = mask.brickCoord(s.bricks[size_t(slot)]);
            for (int f = 0; f < 6; ++f) {
                if (!(faces & (1u << f))) continue;
                Vec3i q = c;
                q[f / 2] += (f & 1) ? 1 : -1;
                const int64_t qb = mask.brickIndex(q.x, q.y, q.z);
                if (s.slotOf[size_t(qb)] == -1) {
                    s.slotOf[size_t(qb)] = -2;  // to add (once)
                    s.added.push_back(qb);
                }
            }
        }
        const int64_t before = slots;
        std::sort(s.added.begin(), s.added.end());  // new slots in increasing brick order
        for (int64_t b : s.added) {
            s.slotOf[size_t(b)] = int32_t(s.bricks.size());
            s.bricks.push_back(b);
        }
        s.added.clear();
        const int64_t after = int64_t(s.bricks.size());
        if (after == before) {
            if (!more) break;
            continue;
        }
        // The new slots are swept in full next, whatever moved around them (each sweep sets every
        // slot's moved and changed rows itself).
        resizeSlots(size_t(after));
        std::fill(s.dirty.begin() + before, s.dirty.begin() + after, ~uint64_t(0));
        s.ifaceRows.resize(size_t(after), 0);   // no interface cells outside Active bricks
        s.liveRows.resize(size_t(after), 0);
        for (int64_t slot = before; slot < after; ++slot) {
            float* old = s.old.data() + slot * kBrickCells;
            std::fill(old, old + kBrickCells, w);
            copyBrickIn(phi, mask, s.bricks[size_t(slot)], n, old);
            float* out = s.out.data() + slot * kBrickCells;
            int changed = 0;  // cells past the grid hold w in both
            for (int l = 0; l < kBrickCells; ++l) {
                out[l] = std::clamp(old[l], -w, w);
                changed += out[l] != old[l];
            }
            copyBrickOut(out, mask, s.bricks[size_t(slot)], n, phi);
            s.slotFlags[size_t(slot)] = changed ? kSlotChanged : 0;
        }
        linkSlots();
        // Rows of visited bricks next to a new brick read it: sweep them again.
        for (int64_t slot = 0; slot < before; ++slot) {
            const int32_t* fs = s.faceSlot.data() + slot * 6;
            for (int f = 0; f < 6; ++f)
                if (fs[f] >= before) s.dirty[size_t(slot)] = ~uint64_t(0);
        }
    }
    const int64_t slots = int64_t(s.bricks.size());

    // 3. Flags: Active exactly where a band cell lies, Dirty where a write changed a cell.
    parallelFor(0, slots, 4 * brickGrain(slots), [&](int64_t b0, int64_t b1) {
        for (int64_t slot = b0; slot < b1; ++slot) {
            const int64_t brick = s.bricks[size_t(slot)];
            Vec3i lo, hi;
            mask.cellRange(brick, &lo, &hi);
            const float* cur = s.out.data() + slot * kBrickCells;  // equals phi (see the commit)
            int band = 0;
            const Vec3i dim = hi - lo;
            if (dim == Vec3i(kB)) {
                for (int l = 0; l < kBrickCells; ++l) band += std::abs(cur[l]) < w;  // vectorizes
            } else {
                for (int z = 0; z < dim.z; ++z)
                    for (int y = 0; y < dim.y; ++y)
                        for (int x = 0; x < dim.x; ++x)
                            band += std::abs(cur[x + kB * (y + kB * z)]) < w;
            }
            s.slotFlags[size_t(slot)] |= band ? kSlotBand : 0;
        }
    });
    for (int64_t slot = 0; slot < slots; ++slot) {
        const int64_t brick = s.bricks[size_t(slot)];
        const uint8_t f = s.slotFlags[size_t(slot)];
        if (f & kSlotBand) mask.set(brick, BrickMask::Active);
        else mask.clear(brick, BrickMask::Active);
        if (f & kSlotChanged) mask.set(brick, BrickMask::Dirty);
    }
}

}  // namespace corrode
