#pragma once
// Internal to engine/levelset: helpers for the per-brick kernels of advect.cpp and reinit.cpp.
// Kernels work on the 8-cell rows of a brick, vectorized across the row (row masks from SSE2
// compares where the target has them); each reads the field around its brick through a pointer
// to the brick's first cell with strides (1, sy, sz), valid `halo` cells past every face: the
// dense grid itself for bricks away from the grid border, or a padded tile gathered on the stack
// for the others.

#include <algorithm>
#include <cmath>
#include <cstdint>

#include "grid/bricks.h"

#if defined(__SSE2__) || defined(_M_X64)
#include <emmintrin.h>
#define CORRODE_BRICK_SSE2 1
#endif

#if defined(__GNUC__)
#define CORRODE_INLINE inline __attribute__((always_inline))
#else
#define CORRODE_INLINE inline
#endif

// Row kernels are compiled twice where the compiler supports it, for AVX2 + FMA (x86-64-v3) and
// for the baseline, and the variant is chosen once at load time. The two can differ in the last
// bit (FMA contraction); a machine always runs the same one, so results never depend on the
// thread count.
#if defined(__GNUC__) && !defined(__clang__) && defined(__x86_64__) && defined(__linux__)
#define CORRODE_KERNEL_CLONES __attribute__((target_clones("arch=x86-64-v3", "default")))
#else
#define CORRODE_KERNEL_CLONES
#endif

namespace corrode {

constexpr int kBrickCells = kBrickSize * kBrickSize * kBrickSize;

// Bit x set when c[x] < 0, for the 8 cells from c.
CORRODE_INLINE uint32_t insideBits8(const float* c) {
#if CORRODE_BRICK_SSE2
    const __m128 zero = _mm_setzero_ps();
    return uint32_t(_mm_movemask_ps(_mm_cmplt_ps(_mm_loadu_ps(c), zero))) |
           (uint32_t(_mm_movemask_ps(_mm_cmplt_ps(_mm_loadu_ps(c + 4), zero))) << 4);
#else
    uint32_t bits = 0;
    for (int x = 0; x < kBrickSize; ++x) bits |= uint32_t(c[x] < 0.0f) << x;
    return bits;
#endif
}

// Bits x set when |c[x]| < w (in) and when |c[x]| > w (past), for the 8 cells from c.
CORRODE_INLINE void rangeBits8(const float* c, float w, uint32_t* in, uint32_t* past) {
#if CORRODE_BRICK_SSE2
    const __m128 absMask = _mm_castsi128_ps(_mm_set1_epi32(0x7fffffff));
    const __m128 wv = _mm_set1_ps(w);
    const __m128 a0 = _mm_and_ps(_mm_loadu_ps(c), absMask);
    const __m128 a1 = _mm_and_ps(_mm_loadu_ps(c + 4), absMask);
    *in = uint32_t(_mm_movemask_ps(_mm_cmplt_ps(a0, wv))) |
          (uint32_t(_mm_movemask_ps(_mm_cmplt_ps(a1, wv))) << 4);
    *past = uint32_t(_mm_movemask_ps(_mm_cmpgt_ps(a0, wv))) |
            (uint32_t(_mm_movemask_ps(_mm_cmpgt_ps(a1, wv))) << 4);
#else
    uint32_t i = 0, p = 0;
    for (int x = 0; x < kBrickSize; ++x) {
        i |= uint32_t(std::abs(c[x]) < w) << x;
        p |= uint32_t(std::abs(c[x]) > w) << x;
    }
    *in = i;
    *past = p;
#endif
}

// Bit x set when |c[x]| < w, for the 8 cells from c.
CORRODE_INLINE uint32_t inBandBits8(const float* c, float w) {
    uint32_t in, past;
    rangeBits8(c, w, &in, &past);
    return in;
}

// How cells past the grid border read in a gathered tile.
enum class TileBorder {
    Clamp,  // the nearest border cell (constant extrapolation, Grid3::clamped)
    Far,    // the nearest border cell's sign times `far`: never an upwind neighbour
};

// Source rows of brick `lo` with `Halo` cells around it. Returns the pointer to cell lo and sets
// the strides; `tile` must hold (kBrickSize + 2 Halo)^3 floats.
template <int Halo>
const float* brickSource(const float* phi, const Vec3i& n, const Vec3i& lo, TileBorder border,
                         float far, float* tile, int64_t* sy, int64_t* sz) {
    const int64_t gy = n.x, gz = int64_t(n.x) * n.y;
    if (lo.x >= Halo && lo.y >= Halo && lo.z >= Halo && lo.x + kBrickSize + Halo <= n.x &&
        lo.y + kBrickSize + Halo <= n.y && lo.z + kBrickSize + Halo <= n.z) {
        *sy = gy;
        *sz = gz;
        return phi + (lo.x + gy * lo.y + gz * lo.z);
    }
    constexpr int kT = kBrickSize + 2 * Halo;
    for (int z = -Halo; z < kBrickSize + Halo; ++z)
        for (int y = -Halo; y < kBrickSize + Halo; ++y)
            for (int x = -Halo; x < kBrickSize + Halo; ++x) {
                const int i = lo.x + x, j = lo.y + y, k = lo.z + z;
                const int ci = std::clamp(i, 0, n.x - 1), cj = std::clamp(j, 0, n.y - 1),
                          ck = std::clamp(k, 0, n.z - 1);
                float v = phi[ci + gy * cj + gz * ck];
                if (border == TileBorder::Far && (ci != i || cj != j || ck != k))
                    v = std::copysign(far, v);
                tile[(x + Halo) + kT * ((y + Halo) + kT * (z + Halo))] = v;
            }
    *sy = kT;
    *sz = int64_t(kT) * kT;
    return tile + Halo + kT * (Halo + kT * Halo);
}

}  // namespace corrode
