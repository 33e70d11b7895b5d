#include "levelset/advect.h"

#include <algorithm>
#include <cmath>
#include <cstring>

#include "core/assert.h"
#include "core/memory.h"
#include "core/parallel.h"
#include "levelset/brick_kernels.h"

namespace corrode {
namespace {

constexpr int kB = kBrickSize;            // cells per brick edge
constexpr int kCells = kBrickCells;       // cells per brick slot
constexpr int kPad = 3;                   // WENO5 stencil half-width
constexpr int kTile = kB + 2 * kPad;      // gathered tile edge for bricks near the grid border

// Fifth-order WENO approximations of both one-sided derivatives of one axis (Jiang-Peng 2000,
// "Weighted ENO schemes for Hamilton-Jacobi equations", SIAM J. Sci. Comput. 21(6), eqs. 2.6-2.8;
// the same scheme as Osher-Fedkiw 2003 eqs. 3.28-3.35, written so that D- and D+ share their
// work): with the slopes e_k between cells k - 3 and k - 2 (k = 0..5, the cell at 3) and their
// differences a_k = e_{k+1} - e_k,
//     D- = C - Phi(a0, a1, a2, a3),   D+ = C + Phi(a4, a3, a2, a1),
//     C = (-e1 + 7 e2 + 7 e3 - e4) / 12 (fourth-order central),
//     Phi(a, b, c, d) = w0 (a - 2b + c) / 3 + (w2 - 1/2)(b - 2c + d) / 6,
// with weights w_k = alpha_k / sum alpha, alpha = (1, 6, 3) / (eps + IS_k)^2, IS0 = 13 (a-b)^2 +
// 3 (a-3b)^2, IS1 = 13 (b-c)^2 + 3 (b+c)^2, IS2 = 13 (c-d)^2 + 3 (3c-d)^2 (12 times Osher-Fedkiw's
// S_k, so eps is 12 times their 1e-6). The two sides share C, the squares 13 (a1-a2)^2 and
// 13 (a2-a3)^2 and the term b - 2c + d. Working in slopes (differences / h) makes the scheme
// independent of the unit of length and the voxel size, and keeps the products of the squared
// indicators far from float underflow.
//
// The code carries r_k = (eps + IS_k) / 3, which scales every alpha_k by the same 9 and so leaves
// the weights as they are: each r_k is then one fused multiply-add away from a square,
// 13/3 (a-b)^2 + (a-3b)^2 + eps/3, and eps costs no addition of its own.
constexpr float kWenoEps = 12.0f * 1e-6f;
constexpr float kThirdEps = kWenoEps / 3.0f;
constexpr float kThirteenThirds = 13.0f / 3.0f;
// Phi from r0, r1, r2 (see above), u3 = (a - 2b + c) / 3 and v6 = (b - 2c + d) / 6:
// w0 u3 + (w2 - 1/2) v6 with w_k = alpha_k / sum, multiplied through by q0 q1 q2 (q_k = r_k^2):
// alpha_0 -> q1 q2, alpha_1 -> 6 q0 q2, alpha_2 -> 3 q0 q1.
CORRODE_INLINE float wenoPhi(float r0, float r1, float r2, float u3, float v6) {
    const float q0 = r0 * r0, q1 = r1 * r1, q2 = r2 * r2;
    const float w0 = q1 * q2, b1 = q0 * q2, b2 = q0 * q1;
    const float sum = w0 + 6.0f * b1 + 3.0f * b2;
    return (w0 * u3 + (3.0f * b2 - 0.5f * sum) * v6) / sum;
}
// D- and D+ at cell c along stride st.
CORRODE_INLINE void weno5Pair(const float* c, int64_t st, float invH, float* dm, float* dp) {
    const float e0 = (c[-2 * st] - c[-3 * st]) * invH, e1 = (c[-st] - c[-2 * st]) * invH;
    const float e2 = (c[0] - c[-st]) * invH, e3 = (c[st] - c[0]) * invH;
    const float e4 = (c[2 * st] - c[st]) * invH, e5 = (c[3 * st] - c[2 * st]) * invH;
    const float a0 = e1 - e0, a1 = e2 - e1, a2 = e3 - e2, a3 = e4 - e3, a4 = e5 - e4;
    const float central = (7.0f / 12.0f) * (e2 + e3) - (1.0f / 12.0f) * (e1 + e4);
    const float x01 = a0 - a1, x12 = a1 - a2, x23 = a2 - a3, x34 = a3 - a4;
    const float s12 = kThirteenThirds * x12 * x12 + kThirdEps;
    const float s23 = kThirteenThirds * x23 * x23 + kThirdEps;
    const float m0 = a0 - 3.0f * a1, m1 = a1 + a2, m2 = 3.0f * a2 - a3;
    const float p0 = a4 - 3.0f * a3, p1 = a3 + a2, p2 = 3.0f * a2 - a1;
    const float v6 = (1.0f / 6.0f) * (x12 - x23);  // (b - 2c + d) / 6 of both sides
    *dm = central - wenoPhi(kThirteenThirds * x01 * x01 + (m0 * m0 + kThirdEps), m1 * m1 + s12,
                            m2 * m2 + s23, (1.0f / 3.0f) * (x01 - x12), v6);
    *dp = central + wenoPhi(kThirteenThirds * x34 * x34 + (p0 * p0 + kThirdEps), p1 * p1 + s23,
                            p2 * p2 + s12, (1.0f / 3.0f) * (x23 - x34), v6);
}

// Godunov |grad phi|^2 contribution of one axis from the one-sided derivatives dm = D-, dp = D+.
// removal (F > 0, outward speed a = -F < 0): max(min(dm,0)^2, max(dp,0)^2)
// deposition (F < 0, a > 0):                 max(max(dm,0)^2, min(dp,0)^2)
// Both are the square of one non-negative number, max(-s dm, s dp, 0) with s = +1 for removal
// and -1 for deposition (squaring and its rounding are monotonic on non-negative numbers, so the
// square of the largest equals the largest square, bit for bit).
CORRODE_INLINE float godunovAxis(float dm, float dp, bool removal) {
    const float sdm = removal ? -dm : dm, sdp = removal ? dp : -dp;
    const float m = std::max(std::max(sdm, sdp), 0.0f);
    return m * m;
}

enum class Stage { Euler, Rk1, Rk2, Rk3 };

struct StageArgs {
    const float* phi = nullptr;    // stage input, dense
    const float* speed = nullptr;  // F per brick slot (gatherBand), 512 cells each
    Vec3i n{0};
    const BrickMask* mask = nullptr;
    const int64_t* bricks = nullptr;
    const float* phi0 = nullptr;       // per slot: the band rows at the sub-step start (gatherBand)
    float* out = nullptr;
    uint8_t* changed = nullptr;
    const uint64_t* rows = nullptr;    // per slot: bit y + 8 z set for rows holding a band cell
    const uint64_t* halves = nullptr;  // per slot: the lonely rows, low and high (gatherBand)
    float dt = 0, h = 1, w = 1;
    Stage stage = Stage::Euler;
    bool wide = false;  // the 16-lane kernels run (wideKernelsEnabled, read once per call)
};

// Godunov |grad phi|^2 term of one axis (stride st) at cell c.
template <bool kWeno>
CORRODE_INLINE float axisGradient2(const float* c, int64_t st, bool removal, float invH) {
    float dm, dp;
    if constexpr (kWeno) {
        weno5Pair(c, st, invH, &dm, &dp);
    } else {
        dm = (c[0] - c[-st]) * invH;
        dp = (c[st] - c[0]) * invH;
    }
    return godunovAxis(dm, dp, removal);
}

// Godunov |grad phi|^2 for kLanes cells. A brick row (kPacked false, 8 lanes) reads the field
// through qx, the row's first cell, valid kPad cells past every face, with strides 1, sy, sz (qy
// and qz unused). Packed pieces of rows (kPacked true, packPieces) read one small array per axis,
// qx, qy and qz pointing at its centre line, with a stride of kLanes cells between stencil
// offsets. Fixed trip count and no branches, so the loops vectorize across the lanes.
template <bool kWeno, bool kPacked, int kLanes = kB>
CORRODE_INLINE void rowGradient2(const float* __restrict qx, const float* __restrict qy,
                                 const float* __restrict qz, int64_t sy, int64_t sz,
                                 const float* __restrict f, float invH, float* __restrict g2) {
    const float* cy = kPacked ? qy : qx;
    const float* cz = kPacked ? qz : qx;
    const int64_t stX = kPacked ? kLanes : 1, stY = kPacked ? kLanes : sy;
    const int64_t stZ = kPacked ? kLanes : sz;
    // One loop per axis (same sum order as ax + ay + az): each keeps few values live, so the
    // vectorized loops do not spill.
    for (int x = 0; x < kLanes; ++x) g2[x] = axisGradient2<kWeno>(qx + x, stX, f[x] > 0.0f, invH);
    for (int x = 0; x < kLanes; ++x) g2[x] += axisGradient2<kWeno>(cy + x, stY, f[x] > 0.0f, invH);
    for (int x = 0; x < kLanes; ++x) g2[x] += axisGradient2<kWeno>(cz + x, stZ, f[x] > 0.0f, invH);
}

// One stage for kLanes cells: Godunov |grad phi|^2 from the stage input (qx, qy, qz, sy, sz as in
// rowGradient2; qx[x] is the cell itself), then the increment of equation (2) from the cells'
// phi at the sub-step start p0 and their speed f, into out. The last stage of a sub-step returns
// whether a cell's value differs from p0 (the others return 0). Everything stays in registers
// from the gradient to the store (the kernels below are its compiled variants, brick_kernels.h).
template <bool kWeno, Stage kStage, bool kPacked, int kLanes = kB>
CORRODE_INLINE int rowStage(const float* __restrict qx, const float* __restrict qy,
                            const float* __restrict qz, int64_t sy, int64_t sz,
                            const float* __restrict f, const float* __restrict p0,
                            float* __restrict out, float invH, float dt, float w) {
    float g2[kLanes];
    rowGradient2<kWeno, kPacked, kLanes>(qx, qy, qz, sy, sz, f, invH, g2);
    constexpr bool kLast = kStage == Stage::Euler || kStage == Stage::Rk3;
    int differs = 0;
    for (int x = 0; x < kLanes; ++x) {
        const float base = p0[x];
        // Equation (2): one explicit increment dt * F * |grad phi|, inside the band. Computed
        // for every lane and then selected, so the loop vectorizes (a conditional square root
        // stays a branch per lane).
        const float kAll = dt * f[x] * std::sqrt(g2[x]);
        const float k = std::abs(base) < w ? kAll : 0.0f;
        float inc;
        if constexpr (kStage == Stage::Euler || kStage == Stage::Rk1) {
            inc = k;
        } else if constexpr (kStage == Stage::Rk2) {
            // Shu-Osher TVD RK3, phi1 = phi0 + k0, phi2 = 3/4 phi0 + 1/4 (phi1 + k1),
            // phi3 = 1/3 phi0 + 2/3 (phi2 + k2), written as increments of phi0 from the stage
            // input (qx: phi1, then phi2), so that zero speed changes nothing and no sum of
            // increments has to be kept per cell.
            inc = 0.25f * ((qx[x] - base) + k);
        } else {
            inc = (2.0f / 3.0f) * ((qx[x] - base) + k);
        }
        const float moved = std::min(std::max(base + inc, -w), w);
        const float o = inc != 0.0f ? moved : base;
        out[x] = o;
        if constexpr (kLast) differs |= o != base;
    }
    return differs;
}

// Half rows: lanes 0-3 or 4-7 of a brick row. A band row whose band cells all lie in one half
// is "lonely" (44% of the band rows of the benchmarks' sphere at 128^3): two lonely halves are
// packed into one 8-lane kernel call (four into a 16-lane one: packPieces), so the WENO
// arithmetic is not spent on the 4 lanes that never change, and the calls drop by a fifth. Each
// lane computes exactly what it would in its own row, so the results are bitwise the same.
constexpr int kHalf = kB / 2;

// Gathers the WENO stencils of kLanes / kPiece pieces of rows (each the pointer to its first
// cell, valid kPad cells past every face, strides 1, sy, sz) into one array per axis:
// px[o + kPad] holds the kLanes cells at offset o along x (piece k in lanes from kPiece k), and
// so on.
template <int kPiece, int kLanes>
CORRODE_INLINE void packPieces(const float* const* c, int64_t sy, int64_t sz,
                               float (*__restrict px)[kLanes], float (*__restrict py)[kLanes],
                               float (*__restrict pz)[kLanes]) {
    for (int o = -kPad; o <= kPad; ++o) {
        gatherLanes<kPiece, kLanes>(c, o, px[o + kPad]);
        gatherLanes<kPiece, kLanes>(c, o * sy, py[o + kPad]);
        gatherLanes<kPiece, kLanes>(c, o * sz, pz[o + kPad]);
    }
}

// The brick rows in `rows` (bit y + 8 z) in one call: src is the brick's first cell (strides 1,
// sy, sz), f, p0 and out the slot's buffers. The loop over the rows is inside the kernel (and the
// loop over the packed pairs inside theirs, below), so the constants stay in registers from row
// to row and a row costs no call: 7% of the advection's instructions at 128^3.
#define CORRODE_ROW_STAGE(name, weno, stage)                                                  \
    CORRODE_KERNEL_CLONES int name(const float* src, int64_t sy, int64_t sz, uint64_t rows,   \
                                   const float* f, const float* p0, float* out, float invH,   \
                                   float dt, float w) {                                       \
        int differs = 0;                                                                      \
        for (; rows; rows &= rows - 1) {                                                      \
            const int r = __builtin_ctzll(rows);                                              \
            const float* q = brickRow(src, r, sy, sz);                                        \
            const int l0 = kB * r;                                                            \
            differs |= rowStage<weno, stage, false>(q, q, q, sy, sz, f + l0, p0 + l0,         \
                                                    out + l0, invH, dt, w);                   \
        }                                                                                     \
        return differs;                                                                       \
    }
CORRODE_ROW_STAGE(rowsStageWenoRk1, true, Stage::Rk1)
CORRODE_ROW_STAGE(rowsStageWenoRk2, true, Stage::Rk2)
CORRODE_ROW_STAGE(rowsStageWenoRk3, true, Stage::Rk3)
CORRODE_ROW_STAGE(rowsStageUpwindEuler, false, Stage::Euler)
// Pieces of the brick's rows packed kLanes / kPiece to a call: `ids` holds `count` (a multiple
// of kLanes / kPiece) piece ids, kB / kPiece per row (half rows: 2 r + half; whole rows: r). Each
// group is packed (packPieces) and run as one kLanes-lane row; the rest of a half row keeps its
// value, as the kernel would leave it.
template <Stage kStage, int kPiece, int kLanes>
CORRODE_INLINE int packedGroups(const float* src, int64_t sy, int64_t sz, const int* ids,
                                int count, const float* __restrict f,
                                const float* __restrict p0, float* __restrict out, float invH,
                                float dt, float w) {
    constexpr int kPer = kLanes / kPiece, kPerRow = kB / kPiece;
    int differs = 0;
    for (int i = 0; i < count; i += kPer) {
        const float* c[kPer];
        const float* cf[kPer];
        const float* cp[kPer];
        int lane[kPer];  // slot index of each piece's first cell
        alignas(64) float fp[kLanes], p0p[kLanes], op[kLanes];
        for (int side = 0; side < kPer; ++side) {
            const int id = ids[i + side], r = id / kPerRow, part = id % kPerRow;
            c[side] = brickRow(src, r, sy, sz) + kPiece * part;
            lane[side] = kB * r + kPiece * part;
            cf[side] = f + lane[side];
            cp[side] = p0 + lane[side];
        }
        gatherLanes<kPiece, kLanes>(cf, 0, fp);
        gatherLanes<kPiece, kLanes>(cp, 0, p0p);
        alignas(64) float px[2 * kPad + 1][kLanes], py[2 * kPad + 1][kLanes],
            pz[2 * kPad + 1][kLanes];
        packPieces<kPiece, kLanes>(c, sy, sz, px, py, pz);
        differs |= rowStage<true, kStage, true, kLanes>(px[kPad], py[kPad], pz[kPad], 0, 0, fp,
                                                        p0p, op, invH, dt, w);
        for (int side = 0; side < kPer; ++side) {
            std::memcpy(out + lane[side], op + kPiece * side, sizeof(float) * kPiece);
            if constexpr (kPiece == kHalf) {
                const int other = lane[side] ^ kHalf;
                std::memcpy(out + other, p0 + other, sizeof(float) * kHalf);
            }
        }
    }
    return differs;
}
#define CORRODE_PACKED_STAGE(name, stage)                                                     \
    CORRODE_KERNEL_CLONES int name(const float* src, int64_t sy, int64_t sz, const int* lonely, \
                                   int count, const float* f, const float* p0, float* out,    \
                                   float invH, float dt, float w) {                           \
        return packedGroups<stage, kHalf, kB>(src, sy, sz, lonely, count, f, p0, out, invH, \
                                              dt, w);                                        \
    }
CORRODE_PACKED_STAGE(packedPairsWenoRk1, Stage::Rk1)
CORRODE_PACKED_STAGE(packedPairsWenoRk2, Stage::Rk2)
CORRODE_PACKED_STAGE(packedPairsWenoRk3, Stage::Rk3)
#undef CORRODE_PACKED_STAGE
#if defined(CORRODE_WIDE_KERNELS)
// 16-lane variants for AVX-512 (x86-64-v4 with 512-bit vectors): two whole rows or four lonely
// half rows per call. Each lane computes exactly what it would in the 8-lane kernels.
#define CORRODE_WIDE_STAGE(name, stage, piece)                                                \
    CORRODE_WIDE_KERNEL int name(const float* src, int64_t sy, int64_t sz, const int* ids,   \
                                 int count, const float* f, const float* p0, float* out,      \
                                 float invH, float dt, float w) {                             \
        return packedGroups<stage, piece, 2 * kB>(src, sy, sz, ids, count, f, p0, out, invH,  \
                                                   dt, w);                                    \
    }
CORRODE_WIDE_STAGE(wideRowsWenoRk1, Stage::Rk1, kB)
CORRODE_WIDE_STAGE(wideRowsWenoRk2, Stage::Rk2, kB)
CORRODE_WIDE_STAGE(wideRowsWenoRk3, Stage::Rk3, kB)
CORRODE_WIDE_STAGE(wideHalvesWenoRk1, Stage::Rk1, kHalf)
CORRODE_WIDE_STAGE(wideHalvesWenoRk2, Stage::Rk2, kHalf)
CORRODE_WIDE_STAGE(wideHalvesWenoRk3, Stage::Rk3, kHalf)
#undef CORRODE_WIDE_STAGE
#endif
#undef CORRODE_ROW_STAGE

// One stage on one brick: reads the stage input around the brick through `src` (a pointer to the
// brick's first cell with strides 1, sy, sz, valid kPad cells past every face and 8 cells along
// every row) and writes the brick's slot buffers. The schemes run Euler (Upwind1) or
// Rk1-Rk3 (Weno5Rk3).
template <Stage kStage>
void stageRows(const StageArgs& a, int64_t slot, const float* src, int64_t sy, int64_t sz) {
    const float* __restrict p0 = a.phi0 + slot * kCells;
    float* __restrict out = a.out + slot * kCells;
    const float* __restrict fSlot = a.speed + slot * kCells;
    const float invH = 1.0f / a.h, w = a.w, dt = a.dt;
    constexpr bool kLast = kStage == Stage::Euler || kStage == Stage::Rk3;
    // The band rows and their lonely halves (gatherBand): rows without a band cell never change,
    // and commitStage copies back only the rows that hold band cells.
    const uint64_t rows = a.rows[slot], low = a.halves[2 * slot], high = a.halves[2 * slot + 1];
    auto kernel = kStage == Stage::Euler ? rowsStageUpwindEuler
                  : kStage == Stage::Rk1 ? rowsStageWenoRk1
                  : kStage == Stage::Rk2 ? rowsStageWenoRk2
                                         : rowsStageWenoRk3;
    auto packed = kStage == Stage::Rk2 ? packedPairsWenoRk2
                  : kStage == Stage::Rk3 ? packedPairsWenoRk3
                                         : packedPairsWenoRk1;
    // Lonely halves, as half-row ids 2 r + half (a row is low or high, never both), paired in
    // order; an odd one out runs whole, with the rows that are not lonely.
    uint64_t whole = rows & ~(low | high);
    int lonely[kB * kB];
    int count = 0;
    for (uint64_t todo = low; todo; todo &= todo - 1) lonely[count++] = 2 * __builtin_ctzll(todo);
    for (uint64_t todo = high; todo; todo &= todo - 1) lonely[count++] = 2 * __builtin_ctzll(todo) + 1;
    if (count & 1) whole |= uint64_t(1) << (lonely[--count] >> 1);
    int differs = 0;
    const int* rest = lonely;  // the lonely halves left for the 8-lane pairs
#if defined(CORRODE_WIDE_KERNELS)
    if (kStage != Stage::Euler && a.wide) {
        // Whole rows two to a call and lonely halves four; an odd row and a last pair of halves
        // are left for the 8-lane kernels below.
        auto wideRows = kStage == Stage::Rk2 ? wideRowsWenoRk2
                        : kStage == Stage::Rk3 ? wideRowsWenoRk3
                                               : wideRowsWenoRk1;
        auto wideHalves = kStage == Stage::Rk2 ? wideHalvesWenoRk2
                          : kStage == Stage::Rk3 ? wideHalvesWenoRk3
                                                 : wideHalvesWenoRk1;
        int ids[kB * kB];
        int n = 0;
        for (uint64_t todo = whole; todo; todo &= todo - 1) ids[n++] = __builtin_ctzll(todo);
        const int pairs = n & ~1;
        if (pairs) differs |= wideRows(src, sy, sz, ids, pairs, fSlot, p0, out, invH, dt, w);
        whole = n & 1 ? uint64_t(1) << ids[n - 1] : 0;
        const int quads = count & ~3;
        if (quads) differs |= wideHalves(src, sy, sz, lonely, quads, fSlot, p0, out, invH, dt, w);
        rest += quads;
        count -= quads;
    }
#endif
    differs |= kernel(src, sy, sz, whole, fSlot, p0, out, invH, dt, w);
    if (count) differs |= packed(src, sy, sz, rest, count, fSlot, p0, out, invH, dt, w);
    // Lanes past a partial row copy real cells (clamped tile), so they never differ.
    if (kLast && differs) a.changed[slot] = 1;
}

template <Stage kStage>
void stageBrick(const StageArgs& a, int64_t slot) {
    Vec3i lo, hi;
    a.mask->cellRange(a.bricks[slot], &lo, &hi);
    float tile[kTile * kTile * kTile];
    int64_t sy, sz;
    const float* src = brickSource<kPad>(a.phi, a.n, lo, TileBorder::Clamp, 0.0f, tile, &sy, &sz);
    stageRows<kStage>(a, slot, src, sy, sz);
}

void stageBricks(const StageArgs& a, int64_t b, int64_t e) {
    for (int64_t slot = b; slot < e; ++slot) {
        switch (a.stage) {
            case Stage::Euler: stageBrick<Stage::Euler>(a, slot); break;
            case Stage::Rk1: stageBrick<Stage::Rk1>(a, slot); break;
            case Stage::Rk2: stageBrick<Stage::Rk2>(a, slot); break;
            case Stage::Rk3: stageBrick<Stage::Rk3>(a, slot); break;
        }
    }
}

void runStage(const StageArgs& a, int64_t slots) {
    parallelFor(0, slots, brickGrain(slots), [&a](int64_t b, int64_t e) { stageBricks(a, b, e); });
}

// Copies the stage results of the rows holding band cells back into the dense grid.
void commitStage(const StageArgs& a, int64_t slots, float* phi) {
    parallelFor(0, slots, 4 * brickGrain(slots), [&a, phi](int64_t b, int64_t e) {
        const int64_t sy = a.n.x, sz = int64_t(a.n.x) * a.n.y;
        for (int64_t s = b; s < e; ++s) {
            uint64_t rows = a.rows[s];
            if (rows == 0) continue;
            Vec3i lo, hi;
            a.mask->cellRange(a.bricks[s], &lo, &hi);
            const float* out = a.out + s * kCells;
            const size_t bytes = sizeof(float) * size_t(hi.x - lo.x);
            float* base = phi + (lo.x + sy * lo.y + sz * lo.z);
            while (rows) {
                const int r = __builtin_ctzll(rows);
                rows &= rows - 1;
                const int y = r % kB, z = r / kB;
                float* dst = base + sy * y + sz * z;
                if (bytes == sizeof(float) * kB) std::memcpy(dst, out + kB * r, sizeof(float) * kB);
                else std::memcpy(dst, out + kB * r, bytes);
            }
        }
    });
}

void collectActive(const BrickMask& mask, std::vector<int64_t>* bricks) {
    bricks->clear();
    for (int64_t b = 0; b < mask.brickCount(); ++b)
        if (mask.active(b)) bricks->push_back(b);
}

// The band rows of the Active bricks at the start of a sub-step, into the per-slot buffers: the
// rows holding a cell with |phi| < w (and their lonely halves when `pack`, see stageRows), their
// phi (the sub-step's phi0; lanes past the grid's end repeat the row's last cell, as the clamped
// tile reads them) and, when `speed` is given, their F (lanes past the grid's end 0), so that
// every stage reads them contiguously instead of from the dense grid. The stages then read phi
// from the dense grid only for the stencils. Returns max |F| over the band cells (for the CFL
// limit; 0 without `speed`).
float gatherBand(const LevelSet& ls, const ScalarGrid* speed, const std::vector<int64_t>& bricks,
                 bool pack, AdvectScratch* scratch) {
    const float w = ls.bandWidth();
    const Vec3i n = ls.shape().size;
    const int64_t sy = n.x, sz = int64_t(n.x) * n.y;
    const float* phi = ls.phi.data().data();
    const float* F = speed ? speed->data().data() : nullptr;
    AdvectScratch& s = *scratch;
    return parallelReduce<float>(
        0, int64_t(bricks.size()), 8, 0.0f,
        [&](int64_t b, int64_t e) {
            float m = 0.0f;
            for (int64_t bi = b; bi < e; ++bi) {
                Vec3i lo, hi;
                ls.bricks.cellRange(bricks[size_t(bi)], &lo, &hi);
                const int nx = hi.x - lo.x;
                float* dstF = s.speed.data() + bi * kCells;
                float* dstP = s.phi0.data() + bi * kCells;
                const bool whole = hi - lo == Vec3i(kB);  // not cut by the grid's end
                if (F && !whole) std::fill(dstF, dstF + kCells, 0.0f);
                const bool packRows = pack && whole;  // partial bricks are not packed
                uint64_t rows = 0, low = 0, high = 0;
                for (int k = lo.z; k < hi.z; ++k)
                    for (int j = lo.y; j < hi.y; ++j) {
                        const int64_t at = lo.x + sy * j + sz * k;
                        const float* p = phi + at;
                        const int r = (j - lo.y) + kB * (k - lo.z);
                        float* dp = dstP + kB * r;
                        float* df = dstF + kB * r;
                        const uint64_t bit = uint64_t(1) << r;
                        if (nx == kB) {
                            // Rows without a band cell never change, and no stage reads them.
                            const uint32_t band = inBandBits8(p, w);
                            if (!band) continue;
                            // F of the band rows into the slot (once per call: later sub-steps
                            // read it there, their band a part of this one).
                            const float* f = F ? F + at : df;
                            float v[kB];
                            uint32_t moving = 0;
                            for (int x = 0; x < kB; ++x) {
                                if (F) df[x] = f[x];
                                v[x] = std::abs(p[x]) < w ? std::abs(f[x]) : 0.0f;
                                // (NaN F counts as moving: the row then runs as before)
                                moving |= uint32_t(f[x] != 0.0f) << x;
                            }
                            if (F)
                                m = std::max(m, std::max(std::max(std::max(v[0], v[1]), std::max(v[2], v[3])),
                                                         std::max(std::max(v[4], v[5]), std::max(v[6], v[7]))));
                            // Band cells with F == 0 keep phi0 bitwise through every stage
                            // (rowStage's increments are 0 there), so a row whose band cells
                            // all hold F == 0 never changes, and is read as phi0 by the
                            // stencils of its neighbours either way: it is left out.
                            const uint32_t live = band & moving;
                            if (!live) continue;
                            rows |= bit;
                            if (packRows) {
                                if (!(live >> kHalf)) low |= bit;
                                else if (!(live & ((1u << kHalf) - 1))) high |= bit;
                            }
                            std::memcpy(dp, p, sizeof(float) * kB);
                        } else {
                            bool band = false, live = false;
                            for (int x = 0; x < nx; ++x) band |= std::abs(p[x]) < w;
                            if (F)
                                for (int x = 0; x < nx; ++x) {
                                    df[x] = F[at + x];
                                    m = std::max(m, std::abs(p[x]) < w ? std::abs(F[at + x]) : 0.0f);
                                }
                            for (int x = 0; x < nx; ++x) live |= std::abs(p[x]) < w && !(df[x] == 0.0f);
                            if (!band || !live) continue;
                            rows |= bit;
                            for (int x = 0; x < kB; ++x) dp[x] = p[std::min(x, nx - 1)];
                        }
                    }
                s.rows[size_t(bi)] = rows;
                s.halves[2 * size_t(bi)] = low;
                s.halves[2 * size_t(bi) + 1] = high;
            }
            return m;
        },
        [](float x, float y) { return std::max(x, y); });
}

}  // namespace

namespace {

// AdvectScheme::NormalShift: phi += F dt on the band cells of the Active bricks.
AdvectResult shiftAlongNormal(const ScalarGrid& speed, float dt, const AdvectSettings& settings,
                              LevelSet* ls, AdvectScratch* scratch, ScalarGrid* reextend) {
    AdvectScratch& s = *scratch;
    AdvectResult result;
    const float h = ls->spacing();
    const float* F = speed.data().data();
    float* phi = ls->phi.data().data();
    collectActive(ls->bricks, &s.bricks);
    auto maxSpeed = [&] {
        const float w = ls->bandWidth();
        return parallelReduce<float>(
            0, int64_t(s.bricks.size()), 8, 0.0f,
            [&](int64_t b, int64_t e) {
                float m = 0.0f;
                for (int64_t bi = b; bi < e; ++bi) {
                    Vec3i lo, hi;
                    ls->bricks.cellRange(s.bricks[size_t(bi)], &lo, &hi);
                    const int nx = hi.x - lo.x;
                    for (int k = lo.z; k < hi.z; ++k)
                        for (int j = lo.y; j < hi.y; ++j) {
                            const int64_t row = ls->phi.index(lo.x, j, k);
                            if (nx == kB) {  // the same maximum, without branches (vectorizes)
                                float v[kB];
                                for (int i = 0; i < kB; ++i)
                                    v[i] = std::abs(phi[row + i]) < w ? std::abs(F[row + i]) : 0.0f;
                                for (int i = 0; i < kB; ++i) m = std::max(m, v[i]);
                                continue;
                            }
                            for (int i = 0; i < nx; ++i)
                                if (std::abs(phi[row + i]) < w) m = std::max(m, std::abs(F[row + i]));
                        }
                }
                return m;
            },
            [](float a, float b) { return std::max(a, b); });
    };
    const float maxF = maxSpeed();
    if (!(maxF > 0.0f) || !std::isfinite(maxF)) return result;
    int chunks = 1;
    float dtChunk = dt;
    if (settings.retrackCells > 0.0f) {
        const float chunkCells = std::max(settings.retrackCells, ls->bandCells - 1.5f);
        const double dtMax = double(chunkCells) * h / maxF;
        const double wanted = std::max(std::ceil(double(dt) / dtMax * (1.0 - 1e-5)), 1.0);
        const int maxSub = std::max(settings.maxSubsteps, 1);
        if (wanted > maxSub) {
            chunks = maxSub;
            dtChunk = float(dtMax);
            result.capHit = true;
        } else {
            chunks = int(wanted);
            dtChunk = float(double(dt) / chunks);
        }
    }
    auto markDirty = [&] {
        for (size_t i = 0; i < s.bricks.size(); ++i)
            if (s.changed[i]) ls->bricks.set(s.bricks[i], BrickMask::Dirty);
    };
    // A re-track between shifts visits only the bricks within ceil(bandCells) + 1 cells of a cell
    // the shift changed: the moved surface lies within a cell of those, so its band within
    // that reach. Every other Active brick kept its values (its band cells have F == 0, or sit
    // clamped outside) and they stay a distance (no moved surface comes within the band of
    // them), so they are held (ReinitScratch::held: read as they are, never swept). On the
    // wall's strong shots at 256 cells about a third of the moving bricks change per shift.
    BrickMask& mask = ls->bricks;
    auto retrack = [&] {
        markDirty();
        const int64_t count = mask.brickCount();
        std::vector<uint8_t>& held = s.reinit.held;
        const bool callerHeld = int64_t(held.size()) == count;
        if (!callerHeld) held.assign(size_t(count), 0);
        s.reach.assign(size_t(count), 0);
        const Vec3i nb = mask.bricks();
        const int grow = int(std::ceil(ls->bandCells)) + 1;
        for (size_t i = 0; i < s.bricks.size(); ++i) {
            if (!s.changed[i]) continue;
            const CellBox& box = s.changedBox[i];
            const Vec3i lo = glm::max((box.lo - grow) / kB, Vec3i(0));
            const Vec3i hi = glm::min((box.hi - 1 + grow) / kB, nb - 1);
            for (int z = lo.z; z <= hi.z; ++z)
                for (int y = lo.y; y <= hi.y; ++y)
                    for (int x = lo.x; x <= hi.x; ++x) s.reach[size_t(mask.brickIndex(x, y, z))] = 1;
        }
        s.released.clear();
        for (int64_t b : s.bricks) {
            if (s.reach[size_t(b)] || !settings.lightRetracks) continue;
            mask.clear(b, BrickMask::Active);
            if (!held[size_t(b)]) held[size_t(b)] = 2;  // 2: held by this re-track only
            s.released.push_back(b);
        }
        s.reinit.sweepLimit = settings.lightRetracks ? int(std::ceil(ls->bandCells)) : 0;
        reinitialize(ls, &s.reinit);
        s.reinit.sweepLimit = 0;
        for (int64_t b : s.released) {
            mask.set(b, BrickMask::Active);
            if (held[size_t(b)] == 2) held[size_t(b)] = 0;
        }
        if (!callerHeld) held.clear();
    };
    for (int c = 0; c < chunks; ++c) {
        if (c > 0) {
            retrack();
            collectActive(ls->bricks, &s.bricks);
            ++result.retracks;
            // F along the normals of the surface as it now stands (its interface cells hold F
            // from the extension before: they lay within that band).
            if (reextend) extendSpeed(*ls, reextend, &s.reinit);
        }
        s.changed.assign(s.bricks.size(), 0);
        s.changedBox.resize(s.bricks.size());
        const float w = ls->bandWidth();
        parallelFor(0, int64_t(s.bricks.size()), 4, [&](int64_t b, int64_t e) {
            for (int64_t bi = b; bi < e; ++bi) {
                Vec3i lo, hi;
                ls->bricks.cellRange(s.bricks[size_t(bi)], &lo, &hi);
                CellBox box;  // the cells whose value changed
                for (int k = lo.z; k < hi.z; ++k)
                    for (int j = lo.y; j < hi.y; ++j) {
                        const int64_t row = ls->phi.index(lo.x, j, k);
                        int first = -1, last = -1;
                        if (hi.x - lo.x == kB) {
                            // Whole rows: the plain loop below in vector lanes (brick_kernels.h),
                            // the same values and the same changed cells.
                            const uint32_t moved = shiftRow(phi + row, F + row, dtChunk, w);
                            if (!moved) continue;
                            box.add(lo.x + __builtin_ctz(moved), j, k);
                            box.add(lo.x + 31 - __builtin_clz(moved), j, k);
                            continue;
                        }
                        for (int i = 0; i < hi.x - lo.x; ++i) {
                            const float p = phi[row + i];
                            if (!(std::abs(p) < w)) continue;
                            const float f = F[row + i];
                            if (f == 0.0f) continue;
                            const float v = std::clamp(p + f * dtChunk, -w, w);
                            if (v == p) continue;
                            if (first < 0) first = i;
                            last = i;
                            phi[row + i] = v;
                        }
                        if (first < 0) continue;
                        box.add(lo.x + first, j, k);
                        box.add(lo.x + last, j, k);
                    }
                s.changed[size_t(bi)] = !box.empty();
                s.changedBox[size_t(bi)] = box;
            }
        });
        ++result.substeps;
        result.timeAdvanced += dtChunk;
    }
    markDirty();
    if (!result.capHit) result.timeAdvanced = dt;
    return result;
}

}  // namespace

AdvectResult advectNormal(const ScalarGrid& speed, float dt, const AdvectSettings& settings,
                          LevelSet* ls, AdvectScratch* scratch, ScalarGrid* reextend) {
    thread_local AdvectScratch tScratch;
    AdvectScratch& s = scratch ? *scratch : tScratch;
    CORRODE_ASSERT(speed.size() == ls->shape().size, "speed grid must match the level set");
    AdvectResult result;
    if (!(dt > 0.0f) || ls->shape().cellCount() == 0) return result;
    if (settings.scheme == AdvectScheme::NormalShift) {
        CORRODE_ASSERT(!reextend || reextend == &speed, "reextend must be the speed grid itself");
        return shiftAlongNormal(speed, dt, settings, ls, &s, reextend);
    }
    const float h = ls->spacing();
    const float cfl = std::clamp(settings.cfl, 1e-3f, 1.0f);
    const int maxSub = std::max(settings.maxSubsteps, 1);
#ifdef CORRODE_MUTANT_WENO_UPWIND
    const bool weno = false;  // mutant (scripts/mutants.sh): WENO5 replaced by first-order upwind
#else
    const bool weno = settings.scheme == AdvectScheme::Weno5Rk3;
#endif

    auto resize = [&] {
        // Grow-only: the contents are rewritten before use, so a warm scratch never allocates.
        const size_t slots = s.bricks.size();
        if (s.phi0.size() < slots * kCells) {
            resizeLarge(&s.phi0, slots * kCells);
            resizeLarge(&s.out, slots * kCells);
            s.rows.resize(slots);
            s.halves.resize(2 * slots);
        }
        if (s.speed.size() < slots * kCells) resizeLarge(&s.speed, slots * kCells);
        s.changed.assign(slots, 0);
    };
    collectActive(ls->bricks, &s.bricks);
    resize();
    // Lonely half rows are packed for the WENO kernels only: the Upwind1 one is too cheap.
    const float maxF = gatherBand(*ls, &speed, s.bricks, weno, &s);
    if (!(maxF > 0.0f) || !std::isfinite(maxF)) return result;

    // CFL: dt_sub = cfl * h / max|F|; n = ceil(dt / dt_sub), capped. A dt computed in float as
    // exactly cfl * h / max|F| may exceed dt_sub by a few ulps: 1e-5 relative slack keeps it
    // one sub-step (the CFL number is then exceeded by at most 1e-5 of itself).
    const double dtCfl = double(cfl) * h / maxF;
    double nWanted = std::ceil(double(dt) / dtCfl * (1.0 - 1e-5));
    nWanted = std::max(nWanted, 1.0);
    int steps;
    float dtSub;
    if (nWanted > maxSub) {
        steps = maxSub;
        dtSub = float(dtCfl);
        result.capHit = true;
    } else {
        steps = int(nWanted);
        dtSub = float(double(dt) / steps);
    }

    float moved = 0.0f;  // cells the surface may have moved since the last (re)track
    auto markDirty = [&] {
        for (size_t i = 0; i < s.bricks.size(); ++i)
            if (s.changed[i]) ls->bricks.set(s.bricks[i], BrickMask::Dirty);
    };
    float* phi = ls->phi.data().data();
    for (int step = 0; step < steps; ++step) {
        if (step > 0 && settings.retrackCells > 0.0f &&
            moved + maxF * dtSub / h > settings.retrackCells * (1.0f + 1e-4f)) {
            markDirty();
            reinitialize(ls, &s.reinit);
            collectActive(ls->bricks, &s.bricks);
            resize();
            gatherBand(*ls, &speed, s.bricks, weno, &s);  // the new slots' F too (same max)
            moved = 0.0f;
            ++result.retracks;
        } else if (step > 0) {
            // The band of this sub-step's start: it only shrinks between re-tracks (no cell
            // enters it), so the F gathered before covers it.
            gatherBand(*ls, nullptr, s.bricks, weno, &s);
        }
        StageArgs a;
        a.phi = phi;
        a.speed = s.speed.data();
        a.n = ls->shape().size;
        a.mask = &ls->bricks;
        a.bricks = s.bricks.data();
        a.phi0 = s.phi0.data();
        a.out = s.out.data();
        a.changed = s.changed.data();
        a.rows = s.rows.data();
        a.halves = s.halves.data();
        a.dt = dtSub;
        a.h = h;
        a.w = ls->bandWidth();
        a.wide = wideKernelsEnabled();
        const int64_t slots = int64_t(s.bricks.size());
        if (!weno) {
            a.stage = Stage::Euler;
            runStage(a, slots);
            commitStage(a, slots, phi);
        } else {
            for (Stage st : {Stage::Rk1, Stage::Rk2, Stage::Rk3}) {
                a.stage = st;
                runStage(a, slots);
                commitStage(a, slots, phi);
            }
        }
        moved += maxF * dtSub / h;
        ++result.substeps;
        result.timeAdvanced += dtSub;
    }
    markDirty();
    if (!result.capHit) result.timeAdvanced = dt;
    return result;
}

}  // namespace corrode
