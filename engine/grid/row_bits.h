#pragma once
// Bit masks of the 8 cells of a brick row (kBrickSize consecutive floats): which are inside
// (phi < 0), inside the band, past it. Two SSE2 compares and movemasks where the target has SSE2
// (every x86-64), a plain loop elsewhere. Used by the level-set kernels and the mesher.

#include <cmath>
#include <cstdint>
#include <cstring>

#include "grid/bricks.h"

#if defined(__SSE2__) || defined(_M_X64)
#include <emmintrin.h>
#define CORRODE_ROW_BITS_SSE2 1
#endif

namespace corrode {

static_assert(kBrickSize == 8, "row bit masks cover 8 cells");

// Bit x set when the bit patterns of a[x] and b[x] differ, for the 8 cells from a and b.
inline uint32_t differBits8(const float* a, const float* b) {
#if CORRODE_ROW_BITS_SSE2
    const __m128i a0 = _mm_loadu_si128(reinterpret_cast<const __m128i*>(a));
    const __m128i a1 = _mm_loadu_si128(reinterpret_cast<const __m128i*>(a + 4));
    const __m128i b0 = _mm_loadu_si128(reinterpret_cast<const __m128i*>(b));
    const __m128i b1 = _mm_loadu_si128(reinterpret_cast<const __m128i*>(b + 4));
    const uint32_t same = uint32_t(_mm_movemask_ps(_mm_castsi128_ps(_mm_cmpeq_epi32(a0, b0)))) |
                          (uint32_t(_mm_movemask_ps(_mm_castsi128_ps(_mm_cmpeq_epi32(a1, b1)))) << 4);
    return ~same & 0xFFu;
#else
    uint32_t bits = 0;
    for (int x = 0; x < kBrickSize; ++x) {
        uint32_t u, v;
        std::memcpy(&u, a + x, sizeof(u));
        std::memcpy(&v, b + x, sizeof(v));
        bits |= uint32_t(u != v) << x;
    }
    return bits;
#endif
}

// Bit x set when c[x] < 0, for the 8 cells from c.
inline uint32_t insideBits8(const float* c) {
#if CORRODE_ROW_BITS_SSE2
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
inline void rangeBits8(const float* c, float w, uint32_t* in, uint32_t* past) {
#if CORRODE_ROW_BITS_SSE2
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
inline uint32_t inBandBits8(const float* c, float w) {
    uint32_t in, past;
    rangeBits8(c, w, &in, &past);
    return in;
}

}  // namespace corrode
