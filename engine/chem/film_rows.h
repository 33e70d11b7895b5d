#pragma once
// Bit masks and row updates of the 8 cells of a brick row (kBrickSize consecutive floats) for the
// film passes of the acid (chemistry.cpp, corrosion.cpp): which cells are film cells
// (isAcidShell), interface cells (|phi| < w), hold acid, changed. SSE2 compares and movemasks
// where the target has SSE2 (every x86-64), a plain loop elsewhere; both give the same bits, and
// the row updates the same floats as their scalar loops (the same IEEE operations, lane by lane:
// no FMA). Tests: tests/engine/chem/film_rows_test.cpp against the plain loops.

#include <algorithm>
#include <cmath>
#include <cstdint>

#include "chem/chemistry.h"
#include "grid/bricks.h"

#if defined(__SSE2__) || defined(_M_X64)
#include <emmintrin.h>
#define CORRODE_FILM_ROWS_SSE2 1
#endif

namespace corrode {

static_assert(kBrickSize == 8, "film row masks cover 8 cells");

#if CORRODE_FILM_ROWS_SSE2
namespace film_rows_detail {
inline uint32_t bits8(__m128 lo, __m128 hi) {
    return uint32_t(_mm_movemask_ps(lo)) | (uint32_t(_mm_movemask_ps(hi)) << 4);
}
inline __m128 absPs(__m128 v) { return _mm_and_ps(v, _mm_castsi128_ps(_mm_set1_epi32(0x7fffffff))); }
}  // namespace film_rows_detail
#endif

// Bit x set when p[x] is a film cell: 0 < p[x] <= film (film = kAcidShellCells h, isAcidShell).
inline uint32_t filmBits8(const float* p, float film) {
#if CORRODE_FILM_ROWS_SSE2
    using namespace film_rows_detail;
    const __m128 zero = _mm_setzero_ps(), f = _mm_set1_ps(film);
    const __m128 a = _mm_loadu_ps(p), b = _mm_loadu_ps(p + 4);
    return bits8(_mm_and_ps(_mm_cmpgt_ps(a, zero), _mm_cmple_ps(a, f)),
                 _mm_and_ps(_mm_cmpgt_ps(b, zero), _mm_cmple_ps(b, f)));
#else
    uint32_t bits = 0;
    for (int x = 0; x < kBrickSize; ++x) bits |= uint32_t(p[x] > 0.0f && p[x] <= film) << x;
    return bits;
#endif
}

// Bit x set when |p[x]| < w (false for NaN).
inline uint32_t absLessBits8(const float* p, float w) {
#if CORRODE_FILM_ROWS_SSE2
    using namespace film_rows_detail;
    const __m128 wv = _mm_set1_ps(w);
    return bits8(_mm_cmplt_ps(absPs(_mm_loadu_ps(p)), wv), _mm_cmplt_ps(absPs(_mm_loadu_ps(p + 4)), wv));
#else
    uint32_t bits = 0;
    for (int x = 0; x < kBrickSize; ++x) bits |= uint32_t(std::abs(p[x]) < w) << x;
    return bits;
#endif
}

// Bit x set when p[x] > 0 (false for NaN).
inline uint32_t positiveBits8(const float* p) {
#if CORRODE_FILM_ROWS_SSE2
    using namespace film_rows_detail;
    const __m128 zero = _mm_setzero_ps();
    return bits8(_mm_cmpgt_ps(_mm_loadu_ps(p), zero), _mm_cmpgt_ps(_mm_loadu_ps(p + 4), zero));
#else
    uint32_t bits = 0;
    for (int x = 0; x < kBrickSize; ++x) bits |= uint32_t(p[x] > 0.0f) << x;
    return bits;
#endif
}

// Bit x set when !(p[x] <= 0) (true for NaN).
inline uint32_t notNonPositiveBits8(const float* p) {
#if CORRODE_FILM_ROWS_SSE2
    using namespace film_rows_detail;
    const __m128 zero = _mm_setzero_ps();
    return ~bits8(_mm_cmple_ps(_mm_loadu_ps(p), zero), _mm_cmple_ps(_mm_loadu_ps(p + 4), zero)) & 0xFFu;
#else
    uint32_t bits = 0;
    for (int x = 0; x < kBrickSize; ++x) bits |= uint32_t(!(p[x] <= 0.0f)) << x;
    return bits;
#endif
}

// Bit x set when a[x] != b[x] as floats (true when either is NaN; +0 == -0).
inline uint32_t notEqualBits8(const float* a, const float* b) {
#if CORRODE_FILM_ROWS_SSE2
    using namespace film_rows_detail;
    return bits8(_mm_cmpneq_ps(_mm_loadu_ps(a), _mm_loadu_ps(b)),
                 _mm_cmpneq_ps(_mm_loadu_ps(a + 4), _mm_loadu_ps(b + 4)));
#else
    uint32_t bits = 0;
    for (int x = 0; x < kBrickSize; ++x) bits |= uint32_t(a[x] != b[x]) << x;
    return bits;
#endif
}

// The heat commit of a brick without acid (chemistry.cpp, step 2) on 8 cells: t = the cooled
// tmp[x] (d = (tmp - ta) cooling; ta where |d| < snap, else ta + d) into temp[x]; returns whether
// one of them differs from ta.
inline bool coolRow8(const float* tmp, float* temp, float ta, float cooling, float snap) {
#if CORRODE_FILM_ROWS_SSE2
    using namespace film_rows_detail;
    const __m128 tav = _mm_set1_ps(ta), cv = _mm_set1_ps(cooling), sv = _mm_set1_ps(snap);
    uint32_t warm = 0;
    for (int h = 0; h < 2; ++h) {
        const __m128 d = _mm_mul_ps(_mm_sub_ps(_mm_loadu_ps(tmp + 4 * h), tav), cv);
        const __m128 snapTo = _mm_cmplt_ps(absPs(d), sv);
        const __m128 t = _mm_or_ps(_mm_and_ps(snapTo, tav), _mm_andnot_ps(snapTo, _mm_add_ps(tav, d)));
        _mm_storeu_ps(temp + 4 * h, t);
        warm |= uint32_t(_mm_movemask_ps(_mm_cmpneq_ps(t, tav)));
    }
    return warm != 0;
#else
    bool warm = false;
    for (int x = 0; x < kBrickSize; ++x) {
        const float d = (tmp[x] - ta) * cooling;
        const float t = std::abs(d) < snap ? ta : ta + d;
        temp[x] = t;
        warm |= t != ta;
    }
    return warm;
#endif
}

// The acid commit of step 1 (chemistry.cpp) on 8 cells: the film cells (p) take
// max(tmp, 0) (std::max(tmp, 0.0f): tmp when it is NaN or -0), the others keep theirs; returns
// whether one of the 8 then holds acid (> 0).
inline bool acidCommitRow8(const float* p, const float* tmp, float* acid, float film) {
#if CORRODE_FILM_ROWS_SSE2
    using namespace film_rows_detail;
    const __m128 zero = _mm_setzero_ps(), f = _mm_set1_ps(film);
    uint32_t any = 0;
    for (int h = 0; h < 2; ++h) {
        const __m128 pv = _mm_loadu_ps(p + 4 * h);
        const __m128 shell = _mm_and_ps(_mm_cmpgt_ps(pv, zero), _mm_cmple_ps(pv, f));
        // _mm_max_ps(0, tmp) is 0 > tmp ? 0 : tmp, as std::max(tmp, 0.0f).
        const __m128 nv = _mm_max_ps(zero, _mm_loadu_ps(tmp + 4 * h));
        const __m128 v = _mm_or_ps(_mm_and_ps(shell, nv), _mm_andnot_ps(shell, _mm_loadu_ps(acid + 4 * h)));
        _mm_storeu_ps(acid + 4 * h, v);
        any |= uint32_t(_mm_movemask_ps(_mm_cmpgt_ps(v, zero)));
    }
    return any != 0;
#else
    bool any = false;
    for (int x = 0; x < kBrickSize; ++x) {
        const bool shell = p[x] > 0.0f && p[x] <= film;
        const float v = shell ? std::max(tmp[x], 0.0f) : acid[x];
        acid[x] = v;
        any |= v > 0.0f;
    }
    return any;
#endif
}

// Film cell count helper: the cells of the row that hold acid (or gas, when g is not null) and
// are not film cells (carryAcidOnBricks' orphans).
inline int orphanCount8(const float* a, const float* g, const float* p, float film) {
    uint32_t has = positiveBits8(a);
    if (g) has |= positiveBits8(g);
    const uint32_t bits = has & ~filmBits8(p, film) & 0xFFu;
    int count = 0;
    for (uint32_t v = bits; v; v &= v - 1) ++count;
    return count;
}

}  // namespace corrode
