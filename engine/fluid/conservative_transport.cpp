#include "fluid/conservative_transport.h"

#include <algorithm>
#include <cmath>
#include <cstring>

#include "core/parallel.h"

namespace corrode {
namespace {

inline float minmod(float a, float b) {
    if (a * b <= 0.0f) return 0.0f;
    return std::abs(a) < std::abs(b) ? a : b;
}

// Whether any of the n bytes at m is non-zero (a branch-free OR, vectorized).
inline bool anyByte(const uint8_t* m, int64_t n) {
    uint8_t any = 0;
    for (int64_t i = 0; i < n; ++i) any |= m[i];
    return any != 0;
}

// The MUSCL flux of an interior face between the open cells l and r (velocity v = w u, m/s):
// hasUpupL / hasUpupR say whether the cell past l (at l - st) / past r (at r + st) is in the box.
inline float interiorFlux(float v, float dth, const float* c, const uint8_t* open, int64_t l,
                          int64_t r, int64_t st, bool hasUpupL, bool hasUpupR) {
    const float nu = std::min(std::abs(v) * dth, 1.0f);
    int64_t up, down, upup;
    bool hasUpup;
    if (v > 0.0f) {
        up = l, down = r, upup = l - st, hasUpup = hasUpupL;
    } else {
        up = r, down = l, upup = r + st, hasUpup = hasUpupR;
    }
    const float cu = std::max(c[up], 0.0f);
    float slope = 0.0f;
    if (hasUpup && open[upup])
        slope = minmod(std::max(c[down], 0.0f) - cu, cu - std::max(c[upup], 0.0f));
    const float face = std::max(cu + 0.5f * (1.0f - nu) * slope, 0.0f);
    return v * dth * face;
}


// The same flux for a run of interior faces (face q between cells cL[q] and cR[q], the cells
// past them cLL[q] and cRR[q], read only where hasLL / hasRR): the upwind choice, the minmod and
// the masks as selects, with the arithmetic of interiorFlux value for value (std::max(x, 0) is
// x < 0 ? 0 : x, std::min(x, 1) is 1 < x ? 1 : x), eight faces at a time, then four, in GCC
// vector types. A face with v = 0 or a cell not open gets 0. The row functions below are built
// for the baseline and for AVX2 (x86-64-v3: 8 lanes in one register), chosen at load time as the
// level-set kernels are (levelset/brick_kernels.h), with no FMA contraction (fp-contract=off), so
// both give the plain code's bits (tests/engine/fluid/fluid_kernels_test.cpp).
typedef float F4 __attribute__((vector_size(16)));
typedef int32_t I4 __attribute__((vector_size(16)));
typedef uint8_t U4 __attribute__((vector_size(4)));
typedef float F8 __attribute__((vector_size(32)));
typedef int32_t I8 __attribute__((vector_size(32)));
typedef uint8_t U8 __attribute__((vector_size(8)));

#if defined(__GNUC__) && !defined(__clang__) && defined(__x86_64__) && defined(__linux__)
#define CORRODE_TRANSPORT_CLONES \
    __attribute__((target_clones("arch=x86-64-v3", "default"), optimize("fp-contract=off")))
#define CORRODE_LANES inline __attribute__((always_inline, optimize("fp-contract=off")))
#else
#define CORRODE_TRANSPORT_CLONES
#define CORRODE_LANES inline __attribute__((always_inline))
#endif
// (the 8-lane helpers are always inlined into the row functions: no AVX value crosses a call)
#pragma GCC diagnostic ignored "-Wpsabi"

// Lane types: F (floats), I (their comparison masks), U (the bytes widened to I).
template <typename F> struct Lanes;
template <> struct Lanes<F4> { typedef I4 I; typedef U4 U; };
template <> struct Lanes<F8> { typedef I8 I; typedef U8 U; };

template <typename F> CORRODE_LANES F loadF(const float* p) {
    F v;
    std::memcpy(&v, p, sizeof(v));
    return v;
}
// Bytes widened to int lanes (one load and unpacks, not a byte load per lane).
template <typename F> CORRODE_LANES typename Lanes<F>::I loadB(const uint8_t* p) {
    typename Lanes<F>::U b;
    std::memcpy(&b, p, sizeof(b));
    return __builtin_convertvector(b, typename Lanes<F>::I);
}
template <typename F> CORRODE_LANES F absF(F x) {
    typedef typename Lanes<F>::I I;
    I b;
    std::memcpy(&b, &x, sizeof(b));
    b &= I{} + 0x7fffffff;
    std::memcpy(&x, &b, sizeof(x));
    return x;
}
template <typename F> CORRODE_LANES void storeF(float* p, F v) { std::memcpy(p, &v, sizeof(v)); }

// Faces q .. q + lanes - 1 of interiorFluxRow.
template <typename F>
CORRODE_LANES void interiorFluxLanes(int q, const float* u, const float* w, const float* cLL,
                                     const float* cL, const float* cR, const float* cRR,
                                     const uint8_t* oLL, const uint8_t* oL, const uint8_t* oR,
                                     const uint8_t* oRR, bool hasLL, bool hasRR, float dth, float* out) {
    typedef typename Lanes<F>::I I;
    const F zero = F{}, one = zero + 1.0f, half = zero + 0.5f, vdth = zero + dth;
    const I izero = I{};
    const I mLL = hasLL ? izero + 1 : izero, mRR = hasRR ? izero + 1 : izero;
    const F v = loadF<F>(u + q) * loadF<F>(w + q);
    F l = loadF<F>(cL + q), r = loadF<F>(cR + q), ll = loadF<F>(cLL + q), rr = loadF<F>(cRR + q);
    l = l < zero ? zero : l;
    r = r < zero ? zero : r;
    ll = ll < zero ? zero : ll;
    rr = rr < zero ? zero : rr;
    const I okLL = mLL & loadB<F>(oLL + q), okRR = mRR & loadB<F>(oRR + q);
    const I both = loadB<F>(oL + q) & loadB<F>(oR + q);
    const I pos = v > zero;
    const F cu = pos ? l : r;
    const F cd = pos ? r : l;
    const F cuu = pos ? ll : rr;
    const I hasUpup = pos ? okLL : okRR;
    const F a = cd - cu, b = cu - cuu;
    const F pick = absF(a) < absF(b) ? a : b;
    const F mm = a * b <= zero ? zero : pick;
    const F slope = hasUpup != izero ? mm : zero;
    F nu = absF(v) * vdth;
    nu = one < nu ? one : nu;
    F face = cu + half * (one - nu) * slope;
    face = face < zero ? zero : face;
    const F f = v * vdth * face;
    const F res = ((v != zero) & (both != izero)) ? f : zero;
    storeF(out + q, res);
}

CORRODE_TRANSPORT_CLONES
void interiorFluxRow(int count, const float* u, const float* w, const float* cLL, const float* cL,
                     const float* cR, const float* cRR, const uint8_t* oLL, const uint8_t* oL,
                     const uint8_t* oR, const uint8_t* oRR, bool hasLL, bool hasRR, float dth,
                     float* out) {
    int q = 0;
    for (; q + 8 <= count; q += 8)
        interiorFluxLanes<F8>(q, u, w, cLL, cL, cR, cRR, oLL, oL, oR, oRR, hasLL, hasRR, dth, out);
    for (; q + 4 <= count; q += 4)
        interiorFluxLanes<F4>(q, u, w, cLL, cL, cR, cRR, oLL, oL, oR, oRR, hasLL, hasRR, dth, out);
    for (; q < count; ++q) {
        const float v = u[q] * w[q];
        float res = 0.0f;
        if (v != 0.0f && oL[q] && oR[q]) {
            const float nu = std::min(std::abs(v) * dth, 1.0f);
            const bool pos = v > 0.0f;
            const float cu = std::max(pos ? cL[q] : cR[q], 0.0f);
            float slope = 0.0f;
            if (pos ? (hasLL && oLL[q]) : (hasRR && oRR[q]))
                slope = minmod(std::max(pos ? cR[q] : cL[q], 0.0f) - cu,
                               cu - std::max(pos ? cLL[q] : cRR[q], 0.0f));
            const float face = std::max(cu + 0.5f * (1.0f - nu) * slope, 0.0f);
            res = v * dth * face;
        }
        out[q] = res;
    }
}

// Cells i .. i + lanes - 1 of limiterRow.
template <typename F>
CORRODE_LANES void limiterLanes(int i, const float* xr, const float* yr, const float* zr, int nx,
                                int64_t sz, const float* c, float* ratio) {
    const F zero = F{}, one = zero + 1.0f;
    auto outOf = [&](const float* lo, const float* hi) {
        F a = -loadF<F>(lo), b = loadF<F>(hi);
        a = a < zero ? zero : a;
        b = b < zero ? zero : b;
        return a + b;
    };
    F outgoing = zero;
    outgoing += outOf(xr + i, xr + i + 1);
    outgoing += outOf(yr + i, yr + i + nx);
    outgoing += outOf(zr + i, zr + i + sz);
    F content = loadF<F>(c + i);
    content = content < zero ? zero : content;
    const F q = outgoing > zero ? content / outgoing : zero;
    const F res = outgoing > content ? q : one;
    storeF(ratio + i, res);
}

// The limiter's ratios of one cell row (c and ratio at the row's first cell; xr, yr, zr its x,
// y and z face rows, the + faces 1, nx and sz floats on): every cell (one that is not open gets
// a ratio too, never read), the same sums in the same order as one by one.
CORRODE_TRANSPORT_CLONES
void limiterRow(int nx, int64_t sz, const float* xr, const float* yr, const float* zr,
                const float* c, float* ratio) {
    int i = 0;
    for (; i + 8 <= nx; i += 8) limiterLanes<F8>(i, xr, yr, zr, nx, sz, c, ratio);
    for (; i + 4 <= nx; i += 4) limiterLanes<F4>(i, xr, yr, zr, nx, sz, c, ratio);
    for (; i < nx; ++i) {
        float outgoing = 0.0f;
        outgoing += std::max(-xr[i], 0.0f) + std::max(xr[i + 1], 0.0f);
        outgoing += std::max(-yr[i], 0.0f) + std::max(yr[i + nx], 0.0f);
        outgoing += std::max(-zr[i], 0.0f) + std::max(zr[i + sz], 0.0f);
        const float content = std::max(c[i], 0.0f);
        ratio[i] = outgoing > content ? (outgoing > 0.0f ? content / outgoing : 0.0f) : 1.0f;
    }
}

// Cells i .. i + lanes - 1 of updateRow.
template <typename F>
CORRODE_LANES void updateLanes(int i, const float* const fr[3], const int64_t hiOff[3],
                               const int64_t st[3], const float* ratio, float* c) {
    const F zero = F{};
    const F ra = loadF<F>(ratio + i);
    F d = zero;
    for (int a = 0; a < 3; ++a) {
        const F fl = loadF<F>(fr[a] + i), fh = loadF<F>(fr[a] + i + hiOff[a]);
        const F rl = loadF<F>(ratio + i - st[a]), rr = loadF<F>(ratio + i + st[a]);
        const F lowNeg = fl < zero ? fl * ra : zero;
        d += fl > zero ? fl * rl : lowNeg;
        const F highNeg = fh < zero ? fh * rr : zero;
        d -= fh > zero ? fh * ra : highNeg;
    }
    const F cv = loadF<F>(c + i);
    const F res = d != zero ? cv + d : cv;
    storeF(c + i, res);
}

// The update of cells [lo, hi) of an inner cell row (c and ratio at the row's first cell; fr its
// face rows per axis, hiOff the + face's offset, st the cells' strides), hi - lo a multiple of 4:
// a term with a zero flux adds +0, which changes no sum that is then tested against 0 or is not
// 0, and cells that are not open have zero fluxes all round.
CORRODE_TRANSPORT_CLONES
void updateRow(int lo, int hi, const float* const fr[3], const int64_t hiOff[3], const int64_t st[3],
               const float* ratio, float* c) {
    int i = lo;
    for (; i + 8 <= hi; i += 8) updateLanes<F8>(i, fr, hiOff, st, ratio, c);
    for (; i + 4 <= hi; i += 4) updateLanes<F4>(i, fr, hiOff, st, ratio, c);
}

// Open flags of a cell row (liquid and, with solids, solid phi > 0); whether any is open.
CORRODE_TRANSPORT_CLONES
uint8_t openRow(int nx, const uint8_t* liq, const float* sp, uint8_t* open) {
    uint8_t any = 0;
    if (sp) {
        for (int i = 0; i < nx; ++i) {
            const uint8_t o = uint8_t((liq[i] != 0) & (sp[i] > 0.0f));
            open[i] = o;
            any |= o;
        }
    } else {
        for (int i = 0; i < nx; ++i) {
            const uint8_t o = uint8_t(liq[i] != 0);
            open[i] = o;
            any |= o;
        }
    }
    return any;
}

}  // namespace

// Every flux is zero unless a cell next to its face is open, so the stages visit only the rows of
// cells that hold an open cell (rowOpen) and the face rows next to them; the arithmetic of each
// value is the same, in the same order (tests/engine/fluid/fluid_kernels_test.cpp compares it
// bit for bit with a plain per-face version).
double advectConservative(const MacGrid& mac, const std::vector<uint8_t>& liquidCell,
                          const ScalarGrid& solidPhi, const ScalarGrid* const faceWeight[3],
                          const TransportBorder& border, float dt, ScalarGrid* conc,
                          ConservativeTransportScratch* scratch) {
    ScalarGrid& cg = *conc;
    const GridShape& shape = cg.shape();
    const Vec3i n = shape.size;
    const int64_t cells = shape.cellCount();
    if (cells == 0 || !(dt > 0.0f)) return 0.0;
    ConservativeTransportScratch& s = *scratch;
    const float h = shape.spacing;
    const float dth = dt / h;
    const int nx = n.x, ny = n.y, nz = n.z;
    const int64_t sy = nx, sz = int64_t(nx) * ny;
    const int rows = ny * nz;
    const bool solids = solidPhi.cellCount() == cells;
    s.open.resize(size_t(cells));
    s.ratio.resize(size_t(cells));
    s.stranded.resize(size_t(cells));
    s.rowOpen.resize(size_t(rows));
    s.rowShare.resize(size_t(rows));
    s.slab.assign(size_t(nz), 0.0);
    s.slabStranded.assign(size_t(nz), 0);
    for (int a = 0; a < 3; ++a) s.flux[a].resize(size_t(mac.component(a).cellCount()));
    uint8_t* open = s.open.data();
    uint8_t* rowOpen = s.rowOpen.data();
    float* c = cg.data().data();
    const uint8_t* liq = liquidCell.data();
    const float* sp = solids ? solidPhi.data().data() : nullptr;
    parallelFor(0, nz, 1, [&](int64_t k0, int64_t k1) {
        for (int64_t k = k0; k < k1; ++k)
            for (int j = 0; j < ny; ++j) {
                const int64_t b = sy * (j + int64_t(ny) * k);
                rowOpen[j + int64_t(ny) * k] = openRow(nx, liq + b, sp ? sp + b : nullptr, open + b);
            }
    });
    // Calls fn(neighbour index) for each face neighbour of cell (i, j, k).
    auto neighbours = [&](int i, int j, int k, int64_t at, const auto& fn) {
        if (i > 0) fn(at - 1);
        if (i < nx - 1) fn(at + 1);
        if (j > 0) fn(at - sy);
        if (j < ny - 1) fn(at + sy);
        if (k > 0) fn(at - sz);
        if (k < nz - 1) fn(at + sz);
    };

    // 0. Stranded content goes to the open neighbours. Rows with no stranded cell (every cell
    // open or empty: an OR over the row) get share 0 at once; the second pass visits only the
    // rows that have, or touch, a share that is not zero (elsewhere it changes nothing).
    float* share = s.stranded.data();
    uint8_t* rowShare = s.rowShare.data();
    uint8_t* slabStranded = s.slabStranded.data();
    parallelFor(0, nz, 1, [&](int64_t k0, int64_t k1) {
        for (int k = int(k0); k < int(k1); ++k) {
            uint8_t anySlab = 0;
            for (int j = 0; j < ny; ++j) {
                const int64_t r = j + int64_t(ny) * k;
                const int64_t b = sy * r;
                int cand = 0;
                for (int i = 0; i < nx; ++i) cand |= (open[b + i] == 0) & (c[b + i] != 0.0f);
                if (!cand) {
                    std::memset(share + b, 0, sizeof(float) * size_t(nx));
                    rowShare[r] = 0;
                    continue;
                }
                uint8_t any = 0;
                for (int i = 0; i < nx; ++i) {
                    const int64_t at = b + i;
                    share[at] = 0.0f;
                    if (open[at] || c[at] == 0.0f) continue;
                    int m = 0;
                    neighbours(i, j, k, at, [&](int64_t nb) { m += open[nb]; });
                    if (m > 0) {
                        share[at] = c[at] / float(m);
                        any |= share[at] != 0.0f ? 1 : 0;
                    }
                }
                rowShare[r] = any;
                anySlab |= any;
            }
            slabStranded[k] = anySlab;
        }
    });
    if (anyByte(slabStranded, nz)) {
        parallelFor(0, nz, 1, [&](int64_t k0, int64_t k1) {
            for (int k = int(k0); k < int(k1); ++k)
                for (int j = 0; j < ny; ++j) {
                    const int64_t r = j + int64_t(ny) * k;
                    const bool touched = rowShare[r] || (j > 0 && rowShare[r - 1]) ||
                                         (j < ny - 1 && rowShare[r + 1]) ||
                                         (k > 0 && rowShare[r - ny]) ||
                                         (k < nz - 1 && rowShare[r + ny]);
                    if (!touched) continue;
                    const int64_t b = sy * r;
                    for (int i = 0; i < nx; ++i) {
                        const int64_t at = b + i;
                        if (!open[at]) {
                            if (share[at] != 0.0f) c[at] = 0.0f;
                            continue;
                        }
                        float add = 0.0f;
                        neighbours(i, j, k, at, [&](int64_t nb) { add += share[nb]; });
                        if (add != 0.0f) c[at] += add;
                    }
                }
        });
    }

    // Rows whose open cells all hold c <= 0 pass nothing through any face: a face's flux takes
    // its upwind cell's max(c, 0), and with that 0 the minmod slope is 0 too (an inflow face
    // with sediment is the exception: then every open row counts). So the stages below visit
    // only the rows holding sediment (rowLive, a subset of rowOpen) and the face rows next to
    // them; the others' fluxes are 0 and their cells keep their values (the same results).
    uint8_t* rowLive = s.rowShare.data();  // (step 0 is done with it)
    {
        bool inflowSediment = false;
        for (int f = 0; f < 6; ++f) inflowSediment |= border.passes[f] && border.inflow[f] != 0.0f;
        parallelFor(0, nz, 1, [&](int64_t k0, int64_t k1) {
            for (int64_t r = k0 * ny; r < k1 * ny; ++r) {
                if (!rowOpen[r] || inflowSediment) {
                    rowLive[r] = rowOpen[r];
                    continue;
                }
                const int64_t b = sy * r;
                int any = 0;
                for (int i = 0; i < nx; ++i) any |= open[b + i] & !(c[b + i] <= 0.0f);  // (NaN counts)
                rowLive[r] = any ? 1 : 0;
            }
        });
    }

    // 1. Face fluxes (concentration units: the change they make in a cell).
    // x faces: row (j, k) of u holds nx + 1 faces between the cells of cell row (j, k).
    {
        const float* u = mac.u.data().data();
        const float* wg = faceWeight[0]->data().data();
        float* flux = s.flux[0].data();
        const bool passLo = border.passes[0], passHi = border.passes[1];
        const float inLo = border.inflow[0], inHi = border.inflow[1];
        const int64_t fsy = nx + 1;
        parallelFor(0, nz, 1, [&](int64_t k0, int64_t k1) {
            for (int64_t k = k0; k < k1; ++k)
                for (int j = 0; j < ny; ++j) {
                    const int64_t r = j + int64_t(ny) * k;
                    const int64_t fb = fsy * r, cb = sy * r;
                    float* fl = flux + fb;
                    if (!rowLive[r]) {
                        std::memset(fl, 0, sizeof(float) * size_t(nx + 1));
                        continue;
                    }
                    const float* ur = u + fb;
                    const float* wr = wg + fb;
                    const uint8_t* o = open + cb;
                    // Faces 2 .. nx - 2 have both cells past them in the row: one branch-free
                    // run; the first and last two go one by one.
                    const int runLo = 2, runHi = nx - 2;  // inclusive
                    if (runHi >= runLo) {
                        const float* cr = c + cb;
                        interiorFluxRow(runHi - runLo + 1, ur + runLo, wr + runLo, cr + runLo - 2,
                                        cr + runLo - 1, cr + runLo, cr + runLo + 1, o + runLo - 2,
                                        o + runLo - 1, o + runLo, o + runLo + 1, true, true, dth,
                                        fl + runLo);
                    }
                    for (int i = 0; i <= nx; ++i) {
                        if (i == runLo && runHi >= runLo) i = runHi + 1;
                        const float v = ur[i] * wr[i];
                        float out = 0.0f;
                        if (v != 0.0f) {
                            if (i == 0) {
                                if (passLo && o[0])
                                    out = v < 0.0f ? v * dth * std::max(c[cb], 0.0f) : v * dth * inLo;
                            } else if (i == nx) {
                                if (passHi && o[nx - 1])
                                    out = v > 0.0f ? v * dth * std::max(c[cb + nx - 1], 0.0f)
                                                   : v * dth * inHi;
                            } else if (o[i - 1] && o[i]) {
                                out = interiorFlux(v, dth, c, open, cb + i - 1, cb + i, 1, i - 1 > 0,
                                                   i + 1 < nx);
                            }
                        }
                        fl[i] = out;
                    }
                }
        });
    }
    // y and z faces: face row (j, k) of axis a lies between cell rows L (j - 1 or k - 1) and R
    // (j or k), cst the cells' stride along a.
    auto crossFlux = [&](int a) {
        const ScalarGrid& ug = mac.component(a);
        const float* u = ug.data().data();
        const float* wg = faceWeight[a]->data().data();
        float* flux = s.flux[a].data();
        const bool passLo = border.passes[2 * a], passHi = border.passes[2 * a + 1];
        const float inLo = border.inflow[2 * a], inHi = border.inflow[2 * a + 1];
        const int fny = ug.size().y, fnz = ug.size().z;
        const int na = n[a];
        const int64_t cst = a == 1 ? sy : sz;
        parallelFor(0, fnz, 1, [&](int64_t k0, int64_t k1) {
            for (int64_t k = k0; k < k1; ++k)
                for (int j = 0; j < fny; ++j) {
                    const int along = a == 1 ? j : int(k);
                    const int64_t fb = int64_t(nx) * (j + int64_t(fny) * k);
                    float* fl = flux + fb;
                    // Cell rows: R = the face row's (j, k), L = R - e_a.
                    const int64_t rr = along < na ? j + int64_t(ny) * k : -1;
                    const int64_t rl =
                        along > 0 ? (a == 1 ? (j - 1) + int64_t(ny) * k : j + int64_t(ny) * (k - 1)) : -1;
                    const bool openR = rr >= 0 && rowLive[rr], openL = rl >= 0 && rowLive[rl];
                    if (!openR && !openL) {
                        std::memset(fl, 0, sizeof(float) * size_t(nx));
                        continue;
                    }
                    const float* ur = u + fb;
                    const float* wr = wg + fb;
                    const int64_t cr = rr * sy, cl = rl * sy;
                    if (along > 0 && along < na) {
                        const bool hasLL = along - 1 > 0, hasRR = along + 1 < na;
                        const int64_t cll = hasLL ? cl - cst : cl, crr = hasRR ? cr + cst : cr;
                        interiorFluxRow(nx, ur, wr, c + cll, c + cl, c + cr, c + crr, open + cll,
                                        open + cl, open + cr, open + crr, hasLL, hasRR, dth, fl);
                        continue;
                    }
                    for (int i = 0; i < nx; ++i) {
                        const float v = ur[i] * wr[i];
                        float out = 0.0f;
                        if (v != 0.0f) {
                            if (along == 0) {
                                if (passLo && open[cr + i])
                                    out = v < 0.0f ? v * dth * std::max(c[cr + i], 0.0f) : v * dth * inLo;
                            } else if (along == na) {
                                if (passHi && open[cl + i])
                                    out = v > 0.0f ? v * dth * std::max(c[cl + i], 0.0f) : v * dth * inHi;
                            } else if (open[cl + i] && open[cr + i]) {
                                out = interiorFlux(v, dth, c, open, cl + i, cr + i, cst, along - 1 > 0,
                                                   along + 1 < na);
                            }
                        }
                        fl[i] = out;
                    }
                }
        });
    };
    crossFlux(1);
    crossFlux(2);

    // 2. Limiter: outgoing fluxes of a cell at most its content (open cells only: a flux is not
    // zero only next to open cells, so no other cell's ratio is read).
    const float* fx = s.flux[0].data();
    const float* fy = s.flux[1].data();
    const float* fz = s.flux[2].data();
    const int64_t fysz = int64_t(nx) * (ny + 1);  // the y faces' z stride
    float* ratio = s.ratio.data();
    parallelFor(0, nz, 1, [&](int64_t k0, int64_t k1) {
        for (int64_t k = k0; k < k1; ++k)
            for (int j = 0; j < ny; ++j) {
                const int64_t r = j + int64_t(ny) * k;
                // (a row without sediment sends nothing out: its ratios are never read)
                if (!rowLive[r]) continue;
                const int64_t cb = sy * r;
                const float* xr = fx + (nx + 1) * r;
                const float* yr = fy + int64_t(nx) * j + fysz * k;
                const float* zr = fz + cb;
                limiterRow(nx, sz, xr, yr, zr, c + cb, ratio + cb);
            }
    });

    // 3. Update, and the border's net outflow (open cells only: the others' fluxes are zero).
    const double cellVolume = double(h) * h * h;
    parallelFor(0, nz, 1, [&](int64_t k0, int64_t k1) {
        for (int k = int(k0); k < int(k1); ++k) {
            double bsum = 0.0;
            for (int j = 0; j < ny; ++j) {
                const int64_t r = j + int64_t(ny) * k;
                if (!rowOpen[r]) continue;
                // Every face of the row carries 0 when neither it nor a row next to it holds
                // sediment: its cells keep their values.
                if (!rowLive[r] && !(j > 0 && rowLive[r - 1]) && !(j < ny - 1 && rowLive[r + 1]) &&
                    !(k > 0 && rowLive[r - ny]) && !(k < nz - 1 && rowLive[r + ny]))
                    continue;
                const int64_t cb = sy * r;
                const float* fr[3] = {fx + (nx + 1) * r, fy + int64_t(nx) * j + fysz * k, fz + cb};
                const int64_t hiOff[3] = {1, nx, sz};
                const int64_t st[3] = {1, sy, sz};
                const uint8_t* o = open + cb;
                // Away from the box's faces no border sum is touched: cells 1 .. nx - 2 of an
                // inner row four at a time (a term with a zero flux adds +0, which changes no
                // sum that is then tested against 0 or is not 0; cells that are not open have
                // zero fluxes all round), the others one by one.
                int vecLo = nx, vecHi = nx;  // [vecLo, vecHi) done four at a time
                if (j > 0 && j < ny - 1 && k > 0 && k < nz - 1 && nx >= 6) {
                    vecLo = 1;
                    vecHi = 1 + ((nx - 2) / 4) * 4;
                    updateRow(vecLo, vecHi, fr, hiOff, st, ratio + cb, c + cb);
                }
                for (int i = 0; i < nx; ++i) {
                    if (i == vecLo) i = vecHi;
                    if (i >= nx) break;
                    if (!o[i]) continue;
                    const int64_t at = cb + i;
                    const int cell[3] = {i, j, k};
                    float d = 0.0f;
                    for (int a = 0; a < 3; ++a) {
                        // The - face: flux > 0 comes in from L (scaled by L's ratio, 1 at the border).
                        const float fl = fr[a][i];
                        if (fl > 0.0f) {
                            const float rl = cell[a] > 0 ? ratio[at - st[a]] : 1.0f;
                            d += fl * rl;
                            if (cell[a] == 0) bsum -= double(fl);
                        } else if (fl < 0.0f) {
                            d += fl * ratio[at];
                            if (cell[a] == 0) bsum -= double(fl * ratio[at]);
                        }
                        // The + face: flux > 0 leaves to R, < 0 comes in from R.
                        const float fh = fr[a][i + hiOff[a]];
                        if (fh > 0.0f) {
                            d -= fh * ratio[at];
                            if (cell[a] == n[a] - 1) bsum += double(fh * ratio[at]);
                        } else if (fh < 0.0f) {
                            const float rr = cell[a] < n[a] - 1 ? ratio[at + st[a]] : 1.0f;
                            d -= fh * rr;
                            if (cell[a] == n[a] - 1) bsum += double(fh);
                        }
                    }
                    if (d != 0.0f) c[at] += d;
                }
            }
            s.slab[size_t(k)] = bsum;
        }
    });
    double out = 0.0;
    for (double b : s.slab) out += b;
    return out * cellVolume;
}

}  // namespace corrode
