#include "fluid/liquid_surface.h"

#include <algorithm>
#include <cmath>
#include <cstring>

#include "core/assert.h"
#include "core/memory.h"
#include "core/parallel.h"
#include "core/profile.h"
#include "fluid/fluid_kernels.h"

namespace corrode {
namespace {

constexpr int64_t kParticleGrain = 4096;  // particles per parallel chunk
constexpr int64_t kRowGrain = 16;         // grid rows (fixed j, k) per parallel chunk
constexpr int64_t kCellGrain = 2048;      // cells per parallel chunk (reseed)
constexpr int kAttractIterations = 5;     // Enright 2002 sec. 3.3: attraction steps per particle
constexpr int kMaxRow = 4096;             // cells per grid row at most (reset() checks)
constexpr int kOpenRows = 3;              // cells by an open face advected outside the band too
constexpr float kEdgeMargin = 1e-3f;      // particles stay this many cells inside the box
constexpr float kMaxSolidPush = 3.0f;     // cells: the longest push out of a solid
// Particles within this many cells of escaping after advection are tested again after
// redistancing (which keeps the zero crossings and moves phi near them by far less).
constexpr float kRecheckCells = 0.5f;

// Trilinear samples of a cell-centred grid at index coordinates (cell centre (i,j,k) = (i,j,k)),
// constant past the border like Grid3::sample. At integer coordinates the value is the cell's
// own, exactly.
struct GridView {
    const float* d = nullptr;
    int nx = 0, ny = 0, nz = 0;
    int64_t sy = 0, sz = 0;

    explicit GridView(const ScalarGrid& g)
        : d(g.data().data()),
          nx(g.size().x),
          ny(g.size().y),
          nz(g.size().z),
          sy(g.size().x),
          sz(int64_t(g.size().x) * g.size().y) {}

    struct Corner {
        const float* p;
        int64_t ox, oy, oz;
        float tx, ty, tz;
    };
    Corner corner(float x, float y, float z) const {
        x = std::min(std::max(x, 0.0f), float(nx - 1));
        y = std::min(std::max(y, 0.0f), float(ny - 1));
        z = std::min(std::max(z, 0.0f), float(nz - 1));
        const int i = int(x), j = int(y), k = int(z);
        Corner c;
        c.p = d + i + sy * j + sz * k;
        c.ox = i + 1 < nx ? 1 : 0;
        c.oy = j + 1 < ny ? sy : 0;
        c.oz = k + 1 < nz ? sz : 0;
        c.tx = x - float(i);
        c.ty = y - float(j);
        c.tz = z - float(k);
        return c;
    }
    float sample(float x, float y, float z) const {
        const Corner c = corner(x, y, z);
        const float* p = c.p;
        auto lerp = [](float a, float b, float t) { return a + (b - a) * t; };
        const float c00 = lerp(p[0], p[c.ox], c.tx);
        const float c10 = lerp(p[c.oy], p[c.oy + c.ox], c.tx);
        const float c01 = lerp(p[c.oz], p[c.oz + c.ox], c.tx);
        const float c11 = lerp(p[c.oz + c.oy], p[c.oz + c.oy + c.ox], c.tx);
        return lerp(lerp(c00, c10, c.ty), lerp(c01, c11, c.ty), c.tz);
    }
    float sample(const Vec3& g) const { return sample(g.x, g.y, g.z); }
    // Value and gradient (per index unit) of the trilinear interpolant.
    float sampleGrad(const Vec3& g, Vec3* grad) const {
        const Corner c = corner(g.x, g.y, g.z);
        const float* p = c.p;
        auto lerp = [](float a, float b, float t) { return a + (b - a) * t; };
        const float v000 = p[0], v100 = p[c.ox], v010 = p[c.oy], v110 = p[c.oy + c.ox];
        const float v001 = p[c.oz], v101 = p[c.oz + c.ox], v011 = p[c.oz + c.oy],
                    v111 = p[c.oz + c.oy + c.ox];
        const float c00 = lerp(v000, v100, c.tx), c10 = lerp(v010, v110, c.tx);
        const float c01 = lerp(v001, v101, c.tx), c11 = lerp(v011, v111, c.tx);
        const float y0 = lerp(c00, c10, c.ty), y1 = lerp(c01, c11, c.ty);
        const float dx =
            lerp(lerp(v100 - v000, v110 - v010, c.ty), lerp(v101 - v001, v111 - v011, c.ty), c.tz);
        const float dy = lerp(c10 - c00, c11 - c01, c.tz);
        const float dz = y1 - y0;
        *grad = Vec3(c.ox ? dx : 0.0f, c.oy ? dy : 0.0f, c.oz ? dz : 0.0f);
        return lerp(y0, y1, c.tz);
    }
    // Min and max of the 8 values the sample at g interpolates (MacCormack's limiter).
    void range(const Vec3& g, float* lo, float* hi) const {
        const Corner c = corner(g.x, g.y, g.z);
        const float* p = c.p;
        const float v[8] = {p[0],    p[c.ox],        p[c.oy],        p[c.oy + c.ox],
                            p[c.oz], p[c.oz + c.ox], p[c.oz + c.oy], p[c.oz + c.oy + c.ox]};
        float a = v[0], b = v[0];
        for (int n = 1; n < 8; ++n) {
            a = std::min(a, v[n]);
            b = std::max(b, v[n]);
        }
        *lo = a;
        *hi = b;
    }
};

// The 8-lane type is only ever used inside always-inlined functions (no ABI crosses a call).
#pragma GCC diagnostic ignored "-Wpsabi"
typedef float V8 __attribute__((vector_size(32)));
typedef float V4 __attribute__((vector_size(16)));
typedef int32_t I8 __attribute__((vector_size(32)));
#define CORRODE_INLINE inline __attribute__((always_inline))
inline __attribute__((always_inline)) V8 load8(const float* p) {
    V8 v;
    __builtin_memcpy(&v, p, sizeof(v));
    return v;
}

// The particle loop is built for the baseline and for AVX2 (x86-64-v3), chosen at run time like
// the level-set kernels (levelset/brick_kernels.h); a machine always runs the same one, so the
// results do not depend on the thread count (the two may differ in the last bit: FMA).
#if defined(__GNUC__) && !defined(__clang__) && defined(__x86_64__) && defined(__linux__)
#define CORRODE_SURFACE_CLONES __attribute__((target_clones("arch=x86-64-v3", "default")))
#else
#define CORRODE_SURFACE_CLONES
#endif

// Trilinear samples of a cell-centred grid of 4 floats per cell (the cell-centred velocity in
// m/s and phi) at index coordinates: one weight computation and eight 16-byte loads give all
// four. The grid has a layer of ghost cells all round holding copies of the border cells, so a
// sample needs no clamp of its neighbours: coordinates are clamped into [-1, n - 1/1000], which
// gives the same values as Grid3::sample's constant extrapolation.
struct Vec4View {
    const float* d = nullptr;  // ghost cell (-1, -1, -1)
    float hx = 0, hy = 0, hz = 0;
    int64_t sy = 0, sz = 0;  // in floats

    Vec4View(const float* data, const Vec3i& n)
        : d(data),
          hx(float(n.x) - 1e-3f),
          hy(float(n.y) - 1e-3f),
          hz(float(n.z) - 1e-3f),
          sy(4 * int64_t(n.x + 2)),
          sz(4 * int64_t(n.x + 2) * (n.y + 2)) {}

    // Lerps along y and z on two cells at once (8 lanes: x0's four values, then x1's), then
    // along x. Written with GCC vector types: 256-bit operations in the AVX2 clones of the
    // callers, pairs of SSE operations elsewhere.
    CORRODE_INLINE V4 sample(const Vec3& g) const {
        const float x = std::min(std::max(g.x, -1.0f), hx) + 1.0f;
        const float y = std::min(std::max(g.y, -1.0f), hy) + 1.0f;
        const float z = std::min(std::max(g.z, -1.0f), hz) + 1.0f;
        const int i = int(x), j = int(y), k = int(z);
        const float* p = d + 4 * int64_t(i) + sy * j + sz * k;
        const float fx = x - float(i), fy = y - float(j), fz = z - float(k);
        return interp(p, fx, fy, fz);
    }
    // sample() at eight positions: the clamps, cells and weights eight lanes at a time (the same
    // selects as std::max / std::min, truncation and subtraction per lane), then interp per
    // position: the same values as eight calls of sample().
    CORRODE_INLINE void sample8(const Vec3* g, V4* out) const {
        // Built from the values (not lane by lane through memory: a store-forwarding stall).
        const V8 cx = {g[0].x, g[1].x, g[2].x, g[3].x, g[4].x, g[5].x, g[6].x, g[7].x};
        const V8 cy = {g[0].y, g[1].y, g[2].y, g[3].y, g[4].y, g[5].y, g[6].y, g[7].y};
        const V8 cz = {g[0].z, g[1].z, g[2].z, g[3].z, g[4].z, g[5].z, g[6].z, g[7].z};
        alignas(32) float t[3][8];
        alignas(32) int32_t cell[3][8];
        auto axis = [](V8 x, float top, float* tOut, int32_t* cellOut) {
            const V8 lo = {-1.0f, -1.0f, -1.0f, -1.0f, -1.0f, -1.0f, -1.0f, -1.0f};
            const V8 hi = {top, top, top, top, top, top, top, top};
            x = x < lo ? lo : x;  // std::max(g, -1.0f)
            x = hi < x ? hi : x;  // std::min(., top)
            x = x + 1.0f;
            const I8 ci = __builtin_convertvector(x, I8);
            const V8 tw = x - __builtin_convertvector(ci, V8);
            __builtin_memcpy(tOut, &tw, sizeof(tw));
            __builtin_memcpy(cellOut, &ci, sizeof(ci));
        };
        axis(cx, hx, t[0], cell[0]);
        axis(cy, hy, t[1], cell[1]);
        axis(cz, hz, t[2], cell[2]);
        for (int l = 0; l < 8; ++l)
            out[l] = interp(d + 4 * int64_t(cell[0][l]) + sy * cell[1][l] + sz * cell[2][l],
                            t[0][l], t[1][l], t[2][l]);
    }
    // The trilinear blend of the eight cells from p (cell (i, j, k) of the padded grid) with
    // weights fx, fy, fz.
    CORRODE_INLINE V4 interp(const float* p, float fx, float fy, float fz) const {
        const float* q = p + sz;
        const V8 ty = {fy, fy, fy, fy, fy, fy, fy, fy}, tz = {fz, fz, fz, fz, fz, fz, fz, fz};
        const V4 tx = {fx, fx, fx, fx};
        const V8 r00 = load8(p), r10 = load8(p + sy), r01 = load8(q), r11 = load8(q + sy);
        const V8 a = r00 + (r10 - r00) * ty;
        const V8 b = r01 + (r11 - r01) * ty;
        const V8 c = a + (b - a) * tz;
        const V4 c0 = __builtin_shufflevector(c, c, 0, 1, 2, 3);
        const V4 c1 = __builtin_shufflevector(c, c, 4, 5, 6, 7);
        return c0 + (c1 - c0) * tx;
    }
    CORRODE_INLINE Vec3 velocity(const Vec3& g) const {
        const V4 v = sample(g);
        return Vec3(v[0], v[1], v[2]);
    }
    // Cell (i, j, k) of the grid proper.
    const float* cell(int i, int j, int k) const {
        return d + 4 * int64_t(i + 1) + sy * (j + 1) + sz * (k + 1);
    }
};

// parallelFor through a lambda that holds one reference: it fits std::function's own storage,
// so a loop allocates nothing (the bodies below capture many locals).
template <class F>
void forChunks(int64_t begin, int64_t end, int64_t grain, const F& body) {
    parallelFor(begin, end, grain, [&body](int64_t a, int64_t b) { body(a, b); });
}

uint64_t splitmix(uint64_t x) {
    x += 0x9E3779B97F4A7C15ull;
    x = (x ^ (x >> 30)) * 0xBF58476D1CE4E5B9ull;
    x = (x ^ (x >> 27)) * 0x94D049BB133111EBull;
    return x ^ (x >> 31);
}

// Counter-based random numbers: a stream per (seed, reseed, cell, slot).
struct Rng {
    uint64_t state;
    Rng(uint64_t seed, int64_t reseed, int64_t cell, int64_t slot)
        : state(splitmix(splitmix(splitmix(seed) ^ uint64_t(reseed)) ^ uint64_t(cell)) ^
                (uint64_t(slot) << 1)) {}
    float uniform() {  // [0, 1)
        state += 0x9E3779B97F4A7C15ull;
        return float(splitmix(state) >> 40) * (1.0f / 16777216.0f);
    }
};

// Byte writer / reader for the checkpoint.
struct Writer {
    std::vector<uint8_t>* out;
    void bytes(const void* p, size_t n) {
        const size_t at = out->size();
        out->resize(at + n);
        if (n) std::memcpy(out->data() + at, p, n);
    }
    template <class T>
    void pod(const T& v) {
        bytes(&v, sizeof(T));
    }
    template <class T>
    void vec(const std::vector<T>& v) {
        pod(uint64_t(v.size()));
        bytes(v.data(), v.size() * sizeof(T));
    }
};
struct Reader {
    const uint8_t* p;
    size_t left;
    bool ok = true;
    void bytes(void* dst, size_t n) {
        if (!ok || n > left) {
            ok = false;
            return;
        }
        if (n) std::memcpy(dst, p, n);
        p += n;
        left -= n;
    }
    template <class T>
    void pod(T* v) {
        bytes(v, sizeof(T));
    }
    template <class T>
    void vec(std::vector<T>* v, uint64_t maxCount) {
        uint64_t n = 0;
        pod(&n);
        if (!ok || n > maxCount || n * sizeof(T) > left) {
            ok = false;
            return;
        }
        v->resize(size_t(n));
        bytes(v->data(), size_t(n) * sizeof(T));
    }
};

constexpr uint32_t kMagic = 0x464C5343u;  // "CSLF"
constexpr uint32_t kVersion = 4;  // 2 added deleteEscapedCells, airProjectionIterations,
                                  // airBandCells, particleFaceVelocity; 3 deleteEscapedAir
                                  // (1 and 2 still load, with Enright's symmetric correction);
                                  // 4 deleteEscapedAirCells (1-3 load with 0: as both signs)

void writeShape(Writer* w, const GridShape& s) {
    w->pod(s.size.x);
    w->pod(s.size.y);
    w->pod(s.size.z);
    w->pod(s.origin.x);
    w->pod(s.origin.y);
    w->pod(s.origin.z);
    w->pod(s.spacing);
}
void readShape(Reader* r, GridShape* s) {
    r->pod(&s->size.x);
    r->pod(&s->size.y);
    r->pod(&s->size.z);
    r->pod(&s->origin.x);
    r->pod(&s->origin.y);
    r->pod(&s->origin.z);
    r->pod(&s->spacing);
}

LiquidSurfaceSettings sanitized(LiquidSurfaceSettings s) {
    s.particlesPerCell = std::clamp(s.particlesPerCell, 2, 256);
    s.seedBandCells = std::clamp(s.seedBandCells, 1.0f, 7.0f);
    s.bandCells = std::clamp(std::max(s.bandCells, s.seedBandCells + 1.0f), 1.0f, 8.0f);
    s.reseedEvery = std::max(s.reseedEvery, 1);
    s.particleRadiusMin = std::clamp(s.particleRadiusMin, 0.01f, 1.0f);
    s.particleRadiusMax = std::clamp(s.particleRadiusMax, s.particleRadiusMin, 2.0f);
    s.particleRk = s.particleRk == 3 ? 3 : 2;
    s.deleteEscapedCells = std::clamp(s.deleteEscapedCells, 0.0f, 8.0f);
    if (s.deleteEscapedCells > 0.0f) s.deleteEscapedCells = std::max(s.deleteEscapedCells, 0.1f);
    s.deleteEscapedAirCells = std::clamp(s.deleteEscapedAirCells, 0.0f, 8.0f);
    if (s.deleteEscapedAirCells > 0.0f)
        s.deleteEscapedAirCells = std::max(s.deleteEscapedAirCells, 0.1f);
    s.airProjectionIterations = std::clamp(s.airProjectionIterations, 0, 1000);
    s.airBandCells = std::clamp(s.airBandCells, 1.0f, 8.0f);
    return s;
}

// Inputs of one particle step (LiquidSurface::advectParticles).
// The face velocities of the MAC grid, each component trilinear on its own staggered grid, at
// cell index coordinates (cell centre (i, j, k) = (i, j, k); u's face i lies at x = i - 1/2):
// the grid's own interpolant (Bridson 2015), whose divergence inside a cell is close to the
// cell's discrete one, unlike the cell-centred average's (a two-cell-wide difference).
struct MacView {
    GridView u, v, w;
    explicit MacView(const MacGrid& m) : u(m.u), v(m.v), w(m.w) {}
    CORRODE_INLINE Vec3 velocity(const Vec3& g) const {
        return Vec3(u.sample(g.x + 0.5f, g.y, g.z), v.sample(g.x, g.y + 0.5f, g.z),
                    w.sample(g.x, g.y, g.z + 0.5f));
    }
};

struct ParticleStep {
    Vec4View vel;
    const MacView* mac;  // null: the cell-centred velocity of vel
    const GridView* solid;  // null: none
    Vec3 o, lo, hi;         // grid origin (m); the box in index coordinates
    float invH, h, step, rMin, rMax, recheck;
    bool rk3;
    Vec3* pos;
    float* rad;
    int8_t* sign;
    int64_t n;
    int32_t* escaped;  // per chunk's range
    int32_t* near;
    const bool* open;  // the box's faces (-x, +x, -y, +y, -z, +z) that are open: a particle
                       // that crosses one has left the liquid's box and is removed
    Vec3 faceLo, faceHi;  // the box's faces in index coordinates (-0.5, n - 0.5)
};

// Particles go through in batches of kBatch, each stage for the whole batch before the next: one
// particle's stages depend on each other, and the batch gives the core independent work to
// overlap their latencies (a dead slot in a batch is computed and not stored).
CORRODE_SURFACE_CLONES
void advectParticleChunk(const ParticleStep& a, int64_t c, int32_t* escapedCount,
                         int32_t* nearCount, int32_t* deadCount) {
    constexpr int kBatch = 8;
    const int64_t b = c * kParticleGrain, e = std::min(b + kParticleGrain, a.n);
    const float step = a.step;
    int32_t escaped = 0, near = 0, dead = 0;
    for (int64_t p0 = b; p0 < e; p0 += kBatch) {
        const int m = int(std::min<int64_t>(kBatch, e - p0));
        Vec3 g[kBatch], g1[kBatch];
        for (int q = 0; q < kBatch; ++q)
            g[q] = (a.pos[p0 + std::min(q, m - 1)] - a.o) * a.invH - 0.5f;
        if (a.mac) {
            const MacView& mv = *a.mac;
            if (!a.rk3) {
                Vec3 mid[kBatch];
                for (int q = 0; q < kBatch; ++q) mid[q] = g[q] + (0.5f * step) * mv.velocity(g[q]);
                for (int q = 0; q < kBatch; ++q) g1[q] = g[q] + step * mv.velocity(mid[q]);
            } else {
                Vec3 s1[kBatch], s2[kBatch];
                for (int q = 0; q < kBatch; ++q) s1[q] = g[q] + step * mv.velocity(g[q]);
                for (int q = 0; q < kBatch; ++q)
                    s2[q] = 0.75f * g[q] + 0.25f * (s1[q] + step * mv.velocity(s1[q]));
                for (int q = 0; q < kBatch; ++q)
                    g1[q] = (1.0f / 3.0f) * g[q] +
                            (2.0f / 3.0f) * (s2[q] + step * mv.velocity(s2[q]));
            }
        } else if (!a.rk3) {
            // a.vel.velocity at the batch's eight positions (Vec4View::sample8).
            Vec3 mid[kBatch];
            V4 v[kBatch];
            a.vel.sample8(g, v);
            for (int q = 0; q < kBatch; ++q)
                mid[q] = g[q] + (0.5f * step) * Vec3(v[q][0], v[q][1], v[q][2]);
            a.vel.sample8(mid, v);
            for (int q = 0; q < kBatch; ++q) g1[q] = g[q] + step * Vec3(v[q][0], v[q][1], v[q][2]);
        } else {
            Vec3 s1[kBatch], s2[kBatch];
            for (int q = 0; q < kBatch; ++q) s1[q] = g[q] + step * a.vel.velocity(g[q]);
            for (int q = 0; q < kBatch; ++q)
                s2[q] = 0.75f * g[q] + 0.25f * (s1[q] + step * a.vel.velocity(s1[q]));
            for (int q = 0; q < kBatch; ++q)
                g1[q] =
                    (1.0f / 3.0f) * g[q] + (2.0f / 3.0f) * (s2[q] + step * a.vel.velocity(s2[q]));
        }
        bool out[kBatch];
        for (int q = 0; q < kBatch; ++q) {
            out[q] = false;
            for (int d = 0; d < 3; ++d)
                out[q] = out[q] || (a.open[2 * d] && g1[q][d] < a.faceLo[d]) ||
                         (a.open[2 * d + 1] && g1[q][d] > a.faceHi[d]);
            g1[q] = glm::clamp(g1[q], a.lo, a.hi);
            if (!a.solid) continue;
            Vec3 grad;
            const float sp = a.solid->sampleGrad(g1[q], &grad);
            if (sp < 0.0f) {
                // One Newton step onto solidPhi = 0 (sp in m, grad in m per index unit), then a
                // hundredth of a cell further out. A particle deeper than that can push in one
                // step (more than kMaxSolidPush cells, or a flat phi: a body's narrow band
                // clamps its phi inside) is removed: the step on a nearly flat phi threw it
                // across the box, where it escaped and made spray (the sand castle at frame 0).
                const float g2 = glm::dot(grad, grad);
                const Vec3 push = g2 > 1e-12f ? (0.01f / std::sqrt(g2) - sp / g2) * grad : Vec3(0.0f);
                if (!(g2 > 1e-12f) || glm::dot(push, push) > kMaxSolidPush * kMaxSolidPush) {
                    out[q] = true;
                } else {
                    g1[q] += push;
                    g1[q] = glm::clamp(g1[q], a.lo, a.hi);
                }
            }
        }
        float f[kBatch];
        {
            V4 v[kBatch];
            a.vel.sample8(g1, v);  // a.vel.sample(g1[q])
            for (int q = 0; q < kBatch; ++q) f[q] = v[q][3];
        }
        for (int q = 0; q < m; ++q) {
            const int64_t p = p0 + q;
            if (a.sign[p] == 0) continue;
            a.pos[p] = a.o + (g1[q] + 0.5f) * a.h;
            if (out[q]) {
                a.sign[p] = 0;
                ++dead;
                continue;
            }
            const float sp = float(a.sign[p]) * f[q];
            if (sp < -a.rad[p]) {
                a.escaped[size_t(b + escaped++)] = int32_t(p);
                a.near[size_t(b + near++)] = int32_t(p);
                continue;
            }
            a.rad[p] = std::clamp(sp, a.rMin, a.rMax);
            if (sp < a.recheck) a.near[size_t(b + near++)] = int32_t(p);
        }
    }
    *escapedCount = escaped;
    *nearCount = near;
    *deadCount = dead;
}

}  // namespace

void LiquidSurface::reset(const GridShape& cells,
                          const std::function<float(const Vec3&)>& initialPhi,
                          const LiquidSurfaceSettings& settings) {
    CORRODE_ASSERT(cells.size.x >= 1 && cells.size.x <= kMaxRow && cells.size.y >= 1 &&
                       cells.size.z >= 1 && cells.cellCount() < (int64_t(1) << 31),
                   "liquid surface: grid size");
    mSettings = sanitized(settings);
    mLs.reset(cells, mSettings.bandCells);
    const float w = mLs.bandWidth();
    for (int k = 0; k < cells.size.z; ++k)
        for (int j = 0; j < cells.size.y; ++j)
            for (int i = 0; i < cells.size.x; ++i)
                mLs.phi.at(i, j, k) =
                    std::clamp(initialPhi(cells.cellCenter(i, j, k)), -w, w) + 0.0f;
    mSolid = ScalarGrid();
    mParticles = LiquidParticles();
    mStep = 0;
    mReseedCount = 0;
    mLive = 0;
    mStats = LiquidSurfaceStats();
    redistance();
    if (mSettings.particles) reseed(nullptr);
    mStats.particles = mLive;
}

// ---------------------------------------------------------------------------------------------
// The cell-centred velocity (the mean of each cell's two faces per axis, m/s) with phi in the
// fourth lane: the particles and the back-traces sample all four with one set of weights.

void LiquidSurface::buildVelocity(const MacGrid& mac) {
    const GridShape& s = mLs.phi.shape();
    const int nx = s.size.x, ny = s.size.y, nz = s.size.z;
    const int px = nx + 2, py = ny + 2, pz = nz + 2;
    mVel4.resize(size_t(px) * py * pz * 4);
    float* out = mVel4.data();
    const int64_t rows = int64_t(py) * pz;  // rows of the padded grid
    // Raw face and phi rows for the cells away from the ghost layer (MacGrid::cellVelocity's sums).
    const float* gu = mac.u.data().data();
    const float* gv = mac.v.data().data();
    const float* gw = mac.w.data().data();
    const float* gp = mLs.phi.data().data();
    const int64_t usy = nx + 1, usz = int64_t(nx + 1) * ny;
    const int64_t vsy = nx, vsz = int64_t(nx) * (ny + 1);
    const int64_t wsy = nx, wsz = int64_t(nx) * ny;
    forChunks(0, rows, kRowGrain, [&](int64_t r0, int64_t r1) {
        for (int64_t r = r0; r < r1; ++r) {
            const int pj = int(r % py), pk = int(r / py);
            const int j = std::clamp(pj - 1, 0, ny - 1);
            const int k = std::clamp(pk - 1, 0, nz - 1);
            float* o = out + 4 * r * px;
            const bool inner = pj > 0 && pk > 0 && pj < py - 1 && pk < pz - 1;
            if (inner)  // the row's cells proper, four at a time (the same values)
                fluidkernels::cellVelocityRun(gu + usy * j + usz * k, gv + vsy * j + vsz * k,
                                              gw + wsy * j + wsz * k,
                                              gp + int64_t(nx) * (j + int64_t(ny) * k), vsy, wsz,
                                              nx, o + 4);
            for (int pi = 0; pi < px; ++pi, o += 4) {
                const int i = std::clamp(pi - 1, 0, nx - 1);
                if (inner && pi > 0 && pi < px - 1) {
                    pi = px - 2;  // written above
                    o += 4 * int64_t(nx - 1);
                    continue;
                }
                Vec3 v = mac.cellVelocity(i, j, k);
                // Behind a closed face (wall, inflow) the ghost's normal component mirrors the
                // cell's through the face's own value, so the interpolated normal velocity is
                // the face's at the face: a back-trace from a border cell then cannot read
                // "beyond" a wall (clamped, the border cell's own phi), which made a film on a
                // wall or ceiling feed itself and fall for ever. Open faces keep the clamp.
                if (pi == 0 && !mOpen[0]) v.x = 2.0f * mac.u.at(0, j, k) - v.x;
                if (pi == px - 1 && !mOpen[1]) v.x = 2.0f * mac.u.at(nx, j, k) - v.x;
                if (pj == 0 && !mOpen[2]) v.y = 2.0f * mac.v.at(i, 0, k) - v.y;
                if (pj == py - 1 && !mOpen[3]) v.y = 2.0f * mac.v.at(i, ny, k) - v.y;
                if (pk == 0 && !mOpen[4]) v.z = 2.0f * mac.w.at(i, j, 0) - v.z;
                if (pk == pz - 1 && !mOpen[5]) v.z = 2.0f * mac.w.at(i, j, nz) - v.z;
                o[0] = v.x;
                o[1] = v.y;
                o[2] = v.z;
                o[3] = mLs.phi.at(i, j, k);
            }
        }
    });
}

// The ghost cells' phi lanes again, after advectPhi wrote the new phi into the cells proper.
void LiquidSurface::refreshGhostPhi() {
    const GridShape& s = mLs.phi.shape();
    const int nx = s.size.x, ny = s.size.y, nz = s.size.z;
    const int px = nx + 2, py = ny + 2, pz = nz + 2;
    float* out = mVel4.data();
    const int64_t rows = int64_t(py) * pz;
    forChunks(0, rows, kRowGrain, [&](int64_t r0, int64_t r1) {
        for (int64_t r = r0; r < r1; ++r) {
            const int pj = int(r % py), pk = int(r / py);
            const int j = std::clamp(pj - 1, 0, ny - 1), k = std::clamp(pk - 1, 0, nz - 1);
            float* o = out + 4 * r * px;
            const bool ghostRow = pj == 0 || pk == 0 || pj == py - 1 || pk == pz - 1;
            if (!ghostRow) {  // only the row's two ghost cells (its ends)
                o[3] = mLs.phi.at(0, j, k);
                o[4 * (px - 1) + 3] = mLs.phi.at(nx - 1, j, k);
                continue;
            }
            for (int pi = 0; pi < px; ++pi)
                o[4 * pi + 3] = mLs.phi.at(std::clamp(pi - 1, 0, nx - 1), j, k);
        }
    });
}

// ---------------------------------------------------------------------------------------------
// Before step 1 (airProjectionIterations > 0): the transporting velocity made divergence-free in
// the air cells within airBandCells of the liquid. Unknowns: a potential q per band air cell,
// q = 0 in the air past the band; faces between a band cell and an air cell move by the
// difference of q (u -= q_b - q_a); faces of liquid and solid cells and the box's faces are
// kept. The band is a few cells thick with q = 0 past it, so a few tens of red-black
// Gauss-Seidel sweeps (in parallel by rows, the same values for any thread count: a colour reads
// only the other colour) bring its divergence down by orders of magnitude.

const MacGrid& LiquidSurface::projectAirBand(const MacGrid& mac, const ScalarGrid* solid) {
    const GridShape& s = mLs.phi.shape();
    const int nx = s.size.x, ny = s.size.y, nz = s.size.z;
    const int64_t cells = s.cellCount(), rows = int64_t(ny) * nz;
    const float band = mSettings.airBandCells * s.spacing;
    const float* phi = mLs.phi.data().data();
    mAirKind.resize(size_t(cells));
    mAirP.assign(size_t(cells), 0.0f);
    mAirDiv.resize(size_t(cells));
    uint8_t* kind = mAirKind.data();
    float* q = mAirP.data();
    float* div = mAirDiv.data();
    const ScalarGrid& gu = mac.u;
    const ScalarGrid& gv = mac.v;
    const ScalarGrid& gw = mac.w;
    // Per row the range [lo, hi] of its band cells (hi < lo: none).
    mAirRowLo.resize(size_t(rows));
    mAirRowHi.resize(size_t(rows));
    forChunks(0, rows, kRowGrain, [&](int64_t r0, int64_t r1) {
        for (int64_t r = r0; r < r1; ++r) {
            const int j = int(r % ny), k = int(r / ny);
            int lo = nx, hi = -1;
            for (int i = 0; i < nx; ++i) {
                const int64_t c = r * nx + i;
                const float p = phi[c];
                uint8_t kd = p < 0.0f ? 0 : (p < band ? 1 : 2);
                if (solid && (*solid)[c] < 0.0f) kd = 0;
                kind[c] = kd;
                if (kd == 1) {
                    lo = std::min(lo, i);
                    hi = i;
                }
                div[c] = kd == 1 ? gu.at(i + 1, j, k) - gu.at(i, j, k) + gv.at(i, j + 1, k) -
                                       gv.at(i, j, k) + gw.at(i, j, k + 1) - gw.at(i, j, k)
                                 : 0.0f;
            }
            mAirRowLo[size_t(r)] = lo;
            mAirRowHi[size_t(r)] = hi;
        }
    });
    mAirRows.clear();
    for (int64_t r = 0; r < rows; ++r)
        if (mAirRowHi[size_t(r)] >= 0) mAirRows.push_back(int32_t(r));
    const int64_t active = int64_t(mAirRows.size());
    const int64_t sy = nx, sz = int64_t(nx) * ny;
    for (int it = 0; it < mSettings.airProjectionIterations; ++it)
        for (int colour = 0; colour < 2; ++colour)
            forChunks(0, active, kRowGrain, [&](int64_t a0, int64_t a1) {
                for (int64_t a = a0; a < a1; ++a) {
                    const int64_t r = mAirRows[size_t(a)];
                    const int j = int(r % ny), k = int(r / ny);
                    const int lo = mAirRowLo[size_t(r)], hi = mAirRowHi[size_t(r)];
                    for (int i = lo + ((lo + j + k + colour) & 1); i <= hi; i += 2) {
                        const int64_t c = r * nx + i;
                        if (kind[c] != 1) continue;
                        float sum = 0.0f;
                        int count = 0;
                        auto take = [&](bool inside, int64_t nb) {
                            if (!inside || kind[nb] == 0) return;
                            ++count;
                            if (kind[nb] == 1) sum += q[nb];
                        };
                        take(i > 0, c - 1);
                        take(i + 1 < nx, c + 1);
                        take(j > 0, c - sy);
                        take(j + 1 < ny, c + sy);
                        take(k > 0, c - sz);
                        take(k + 1 < nz, c + sz);
                        if (count) q[c] = (sum - div[c]) / float(count);
                    }
                }
            });
    mAirMac.cells = mac.cells;
    mAirMac.u = mac.u;
    mAirMac.v = mac.v;
    mAirMac.w = mac.w;
    auto qOf = [&](int64_t c) { return kind[c] == 1 ? q[c] : 0.0f; };
    auto moves = [&](int64_t a, int64_t b) {
        return kind[a] != 0 && kind[b] != 0 && (kind[a] == 1 || kind[b] == 1);
    };
    // A face moves only next to a band cell: rows with one, and the rows above and behind them.
    forChunks(0, rows, kRowGrain, [&](int64_t r0, int64_t r1) {
        for (int64_t r = r0; r < r1; ++r) {
            const int j = int(r % ny), k = int(r / ny);
            const bool near = mAirRowHi[size_t(r)] >= 0 ||
                              (j > 0 && mAirRowHi[size_t(r - 1)] >= 0) ||
                              (k > 0 && mAirRowHi[size_t(r - ny)] >= 0);
            if (!near) continue;
            for (int i = 0; i < nx; ++i) {
                const int64_t c = r * nx + i;
                if (i > 0 && moves(c - 1, c)) mAirMac.u.at(i, j, k) -= qOf(c) - qOf(c - 1);
                if (j > 0 && moves(c - sy, c)) mAirMac.v.at(i, j, k) -= qOf(c) - qOf(c - sy);
                if (k > 0 && moves(c - sz, c)) mAirMac.w.at(i, j, k) -= qOf(c) - qOf(c - sz);
            }
        }
    });
    return mAirMac;
}

// ---------------------------------------------------------------------------------------------
// Step 1: semi-Lagrangian advection of phi in the band (RK2 back-trace through the cell-centred
// velocity), optionally MacCormack. Writes the new phi into the fourth lane of mVel4 too.

void LiquidSurface::advectPhi(float dt) {
    const GridShape& s = mLs.phi.shape();
    const int nx = s.size.x, ny = s.size.y;
    const float w = mLs.bandWidth();
    const float step = dt / s.spacing;  // velocity (m/s) -> index units
    const Vec4View vel(mVel4.data(), s.size);
    if (!(mTmp.shape() == s)) mTmp.reset(s);  // every value is written below
    const int64_t rows = int64_t(ny) * s.size.z;

    // Each row's band cells are listed first and then traced in batches of kBatch, stage by
    // stage, so that the core overlaps the latencies of independent cells.
    constexpr int kBatch = 8;
    const bool mc = mSettings.macCormack;
    if (mc) mSrc.resize(size_t(s.cellCount()));
    // Outside an open face there is air. A foot t cells past the last cell centre towards an
    // open face reads the border value v blended to |v| (the ghost cell behind the face is air,
    // and a liquid border cell has its surface on the face), plus a cell per cell further: so
    // inflow through an open face brings air, not the border cells' liquid (the clamped sample
    // made an open ceiling an endless source of liquid).
    const bool anyOpen =
        mOpen[0] || mOpen[1] || mOpen[2] || mOpen[3] || mOpen[4] || mOpen[5];
    const Vec3 lastCentre = Vec3(s.size) - 1.0f;
    const float hh = s.spacing;
    auto pastOpen = [&](const Vec3& g) {
        float t = 0.0f;
        for (int a = 0; a < 3; ++a) {
            if (mOpen[2 * a]) t = std::max(t, -g[a]);
            if (mOpen[2 * a + 1]) t = std::max(t, g[a] - lastCentre[a]);
        }
        return t;
    };
    auto ghostSample = [&](float v, const Vec3& g) {
        const float t = pastOpen(g);
        if (t <= 0.0f) return v;
        const float b = std::min(t, 1.0f);
        const float ghost = std::max(std::abs(v), v + hh);  // air behind the face
        return v + b * (ghost - v) + std::max(t - 1.0f, 0.0f) * hh;
    };
    // Cells within kOpenRows of an open face are advected even outside the band (a liquid that
    // fills the box up to an open face has its surface there, which phi does not hold).
    const int nz = s.size.z;
    auto nearOpenX = [&](int i) {
        return (mOpen[0] && i < kOpenRows) || (mOpen[1] && i >= nx - kOpenRows);
    };
    auto openRow = [&](int j, int k) {
        if (mOpen[2] && j < kOpenRows) return true;
        if (mOpen[3] && j >= ny - kOpenRows) return true;
        if (mOpen[4] && k < kOpenRows) return true;
        return mOpen[5] && k >= nz - kOpenRows;
    };
    // A cell whose own (cell-centred) velocity is exactly 0 keeps its value in both passes: its
    // midpoint, foot and forward trace are its centre, where the trilinear samples return its
    // own value exactly (and the centre is never past an open face), so it is copied, not
    // traced. In the rows by an open face that are advected outside the band, that is nearly
    // every cell away from the liquid (the extrapolated velocity is 0 there).
    auto moves = [](const float* c) { return c[0] != 0.0f || c[1] != 0.0f || c[2] != 0.0f; };
    // The row's cells to trace, in order: (|phi| < w, or the row or the cell by an open face)
    // and moving. A row with no band cell (a vectorized test first) lists only the cells by an
    // open x face: the same list without the per-cell test over the air.
    const int openLoEnd = mOpen[0] ? std::min(kOpenRows, nx) : 0;
    const int openHiBegin = std::max(mOpen[1] ? std::max(nx - kOpenRows, 0) : nx, openLoEnd);
    auto listBand = [&](const float* phiRow, const float* laneRow, bool rowOpen, int* band,
                        int* count) {
        bool anyBand = rowOpen;
        if (!anyBand) {
            int inBand = 0;
            for (int i = 0; i < nx; ++i) inBand |= std::abs(phiRow[i]) < w ? 1 : 0;
            anyBand = inBand != 0;
        }
        int c = 0;
        if (anyBand) {
            for (int i = 0; i < nx; ++i)
                if ((std::abs(phiRow[i]) < w || rowOpen || nearOpenX(i)) && moves(laneRow + 4 * i))
                    band[c++] = i;
        } else {
            for (int i = 0; i < openLoEnd; ++i)
                if (moves(laneRow + 4 * i)) band[c++] = i;
            for (int i = openHiBegin; i < nx; ++i)
                if (moves(laneRow + 4 * i)) band[c++] = i;
        }
        *count = c;
    };
    {
        const GridView src(mLs.phi);
        const fluidkernels::ClampedGrid srcGrid{src.d, {src.nx, src.ny, src.nz}, src.sy, src.sz};
        forChunks(0, rows, kRowGrain, [&](int64_t r0, int64_t r1) {
            int band[kMaxRow];
            for (int64_t r = r0; r < r1; ++r) {
                const int j = int(r % ny), k = int(r / ny);
                const bool rowOpen = openRow(j, k);
                const int64_t base = r * nx;
                float* laneRow = const_cast<float*>(vel.cell(0, j, k));
                int count = 0;
                const float* phiRow = mLs.phi.data().data() + base;
                std::memcpy(mTmp.data().data() + base, phiRow, sizeof(float) * size_t(nx));
                if (!mc)
                    for (int i = 0; i < nx; ++i) laneRow[4 * i + 3] = phiRow[i];
                listBand(phiRow, laneRow, rowOpen, band, &count);
                for (int q0 = 0; q0 < count; q0 += kBatch) {
                    const int m = std::min(kBatch, count - q0);
                    Vec3 mid[kBatch], from[kBatch];
                    float v[kBatch];
                    for (int q = 0; q < kBatch; ++q) {
                        const int i = band[q0 + std::min(q, m - 1)];
                        const float* c = vel.cell(i, j, k);
                        mid[q] = Vec3(float(i), float(j), float(k)) -
                                 (0.5f * step) * Vec3(c[0], c[1], c[2]);
                    }
                    for (int q = 0; q < kBatch; ++q) {
                        const int i = band[q0 + std::min(q, m - 1)];
                        const fluidkernels::F4 u = fluidkernels::sampleLanes4(
                            vel.d, vel.sy, vel.sz, vel.hx, vel.hy, vel.hz, mid[q].x, mid[q].y,
                            mid[q].z);  // vel.velocity(mid[q])
                        from[q] =
                            Vec3(float(i), float(j), float(k)) - step * Vec3(u[0], u[1], u[2]);
                    }
                    // src.sample(from[q]), four at a time (the same arithmetic per cell).
                    for (int h = 0; h < kBatch; h += 4) {
                        fluidkernels::F4 p[3];
                        for (int a = 0; a < 3; ++a)
                            p[a] = fluidkernels::F4{from[h][a], from[h + 1][a], from[h + 2][a],
                                                    from[h + 3][a]};
                        fluidkernels::sampleClamped4(srcGrid, p, v + h);
                    }
                    if (anyOpen)
                        for (int q = 0; q < m; ++q) v[q] = ghostSample(v[q], from[q]);
                    for (int q = 0; q < m; ++q) {
                        const int i = band[q0 + q];
                        mTmp[base + i] = v[q];
                        if (mc)
                            mSrc[size_t(base + i)] = from[q];
                        else
                            laneRow[4 * i + 3] = v[q];
                    }
                }
            }
        });
    }
    if (!mc) {
        std::swap(mLs.phi, mTmp);
        refreshGhostPhi();
        keepOpenRows(kOpenRows);
        return;
    }
    // MacCormack (Selle et al. 2008): back-advect the forward result, correct by half the round
    // trip's error, and fall back to the forward value where that leaves the range of the values
    // the forward sample interpolated.
    if (!(mTmp2.shape() == s)) mTmp2.reset(s);
    const GridView orig(mLs.phi), fwd(mTmp);
    const fluidkernels::ClampedGrid origGrid{orig.d, {orig.nx, orig.ny, orig.nz}, orig.sy, orig.sz};
    const fluidkernels::ClampedGrid fwdGrid{fwd.d, {fwd.nx, fwd.ny, fwd.nz}, fwd.sy, fwd.sz};
    forChunks(0, rows, kRowGrain, [&](int64_t r0, int64_t r1) {
        int band[kMaxRow];
        for (int64_t r = r0; r < r1; ++r) {
            const int j = int(r % ny), k = int(r / ny);
            const bool rowOpen = openRow(j, k);
            const int64_t base = r * nx;
            float* laneRow = const_cast<float*>(vel.cell(0, j, k));
            int count = 0;
            const float* phiRow = mLs.phi.data().data() + base;
            std::memcpy(mTmp2.data().data() + base, phiRow, sizeof(float) * size_t(nx));
            // The fourth lanes hold this phi already (buildVelocity; the first pass left them
            // with MacCormack on): only the band cells' new values are written below.
            listBand(phiRow, laneRow, rowOpen, band, &count);
            for (int q0 = 0; q0 < count; q0 += kBatch) {
                const int m = std::min(kBatch, count - q0);
                Vec3 mid[kBatch], to[kBatch];
                float back[kBatch];
                for (int q = 0; q < kBatch; ++q) {
                    const int i = band[q0 + std::min(q, m - 1)];
                    const float* c = vel.cell(i, j, k);
                    mid[q] =
                        Vec3(float(i), float(j), float(k)) + (0.5f * step) * Vec3(c[0], c[1], c[2]);
                }
                for (int q = 0; q < kBatch; ++q) {
                    const int i = band[q0 + std::min(q, m - 1)];
                    const fluidkernels::F4 u = fluidkernels::sampleLanes4(
                        vel.d, vel.sy, vel.sz, vel.hx, vel.hy, vel.hz, mid[q].x, mid[q].y,
                        mid[q].z);  // vel.velocity(mid[q])
                    to[q] = Vec3(float(i), float(j), float(k)) + step * Vec3(u[0], u[1], u[2]);
                }
                // fwd.sample(to[q]) and orig.range(mSrc[cell]), four at a time (the same
                // arithmetic per cell).
                float los[kBatch], his[kBatch];
                for (int h = 0; h < kBatch; h += 4) {
                    const Vec3* from[4];
                    for (int l = 0; l < 4; ++l)
                        from[l] = &mSrc[size_t(base + band[q0 + std::min(h + l, m - 1)])];
                    fluidkernels::F4 p[3], ps[3];
                    for (int a = 0; a < 3; ++a) {
                        p[a] = fluidkernels::F4{to[h][a], to[h + 1][a], to[h + 2][a], to[h + 3][a]};
                        ps[a] = fluidkernels::F4{(*from[0])[a], (*from[1])[a], (*from[2])[a],
                                                 (*from[3])[a]};
                    }
                    fluidkernels::sampleClamped4(fwdGrid, p, back + h);
                    fluidkernels::rangeClamped4(origGrid, ps, los + h, his + h);
                }
                for (int q = 0; q < m; ++q) {
                    const int i = band[q0 + q];
                    const float p = mLs.phi[base + i], f = mTmp[base + i];
                    float v = f + 0.5f * (p - back[q]);
                    const float lo = los[q], hi = his[q];
                    if (v < lo || v > hi) v = f;
                    if (anyOpen && (pastOpen(mSrc[size_t(base + i)]) > 0.0f || pastOpen(to[q]) > 0.0f))
                        v = f;  // the first pass's ghost value (no correction at open faces)
                    mTmp2[base + i] = v;
                    laneRow[4 * i + 3] = v;
                }
            }
        }
    });
    std::swap(mLs.phi, mTmp2);
    refreshGhostPhi();
    keepOpenRows(kOpenRows);
}

// The advected phi of the cells within `rows` of an open face, kept for restoreOpenRows: a
// surface that has just left an open face lies between the border cells and the air behind the
// face, with no zero crossing inside the grid yet, which the redistancing would erase.
void LiquidSurface::keepOpenRows(int rows) {
    mOpenKeep.clear();
    if (!(mOpen[0] || mOpen[1] || mOpen[2] || mOpen[3] || mOpen[4] || mOpen[5])) return;
    const Vec3i n = mLs.phi.shape().size;
    // In cell order: a whole row by an open y or z face, else the cells by an open x face.
    const int loEnd = mOpen[0] ? std::min(rows, n.x) : 0;
    const int hiBegin = std::max(mOpen[1] ? std::max(n.x - rows, 0) : n.x, loEnd);
    auto nearRow = [&](int j, int k) {
        return (mOpen[2] && j < rows) || (mOpen[3] && j >= n.y - rows) ||
               (mOpen[4] && k < rows) || (mOpen[5] && k >= n.z - rows);
    };
    // Each row's count is known, so the rows fill their own ranges (in parallel; the same list).
    const int64_t nRows = int64_t(n.y) * n.z;
    const int64_t sideCount = int64_t(loEnd) + (n.x - hiBegin);
    mOpenRowStart.resize(size_t(nRows + 1));
    mOpenRowStart[0] = 0;
    for (int64_t r = 0; r < nRows; ++r)
        mOpenRowStart[size_t(r + 1)] =
            mOpenRowStart[size_t(r)] + (nearRow(int(r % n.y), int(r / n.y)) ? n.x : sideCount);
    mOpenKeep.resize(size_t(mOpenRowStart[size_t(nRows)]));
    const float* phi = mLs.phi.data().data();
    std::pair<int32_t, float>* out = mOpenKeep.data();
    forChunks(0, nRows, kRowGrain, [&](int64_t r0, int64_t r1) {
        for (int64_t r = r0; r < r1; ++r) {
            std::pair<int32_t, float>* o = out + mOpenRowStart[size_t(r)];
            const int64_t b = r * n.x;
            auto keep = [&](int i) { *o++ = {int32_t(b + i), phi[b + i]}; };
            if (nearRow(int(r % n.y), int(r / n.y))) {
                for (int i = 0; i < n.x; ++i) keep(i);
                continue;
            }
            for (int i = 0; i < loEnd; ++i) keep(i);
            for (int i = hiBegin; i < n.x; ++i) keep(i);
        }
    });
}

// After the redistancing: a kept cell takes its advected value where that is nearer the surface
// (each cell listed once: in parallel, the same values).
void LiquidSurface::restoreOpenRows() {
    const int64_t count = int64_t(mOpenKeep.size());
    float* phi = mLs.phi.data().data();
    const std::pair<int32_t, float>* keep = mOpenKeep.data();
    forChunks(0, count, 4096, [&](int64_t a, int64_t b) {
        for (int64_t e = a; e < b; ++e) {
            float& p = phi[keep[e].first];
            if (std::abs(keep[e].second) < std::abs(p)) p = keep[e].second;
        }
    });
}

// ---------------------------------------------------------------------------------------------
// Step 2: particle advection, with the escape test of step 3 on the advected phi (mVel4's fourth
// lane) and the radii of the particles that did not escape. Particles within kRecheckCells of
// escaping are listed for the test after redistancing (step 6).

void LiquidSurface::advectParticles(const MacGrid& mac, const ScalarGrid* solid, float dt) {
    const GridShape& s = mLs.phi.shape();
    const float invH = 1.0f / s.spacing, h = s.spacing;
    const float step = dt * invH;
    const Vec3 o = s.origin;
    const Vec3 lo(-0.5f + kEdgeMargin), hi = Vec3(s.size) - 0.5f - kEdgeMargin;
    const Vec4View vel(mVel4.data(), s.size);
    const bool rk3 = mSettings.particleRk == 3;
    const float rMin = mSettings.particleRadiusMin * h, rMax = mSettings.particleRadiusMax * h;
    const float recheck = kRecheckCells * h;
    const int64_t n = int64_t(mParticles.size());
    const int64_t chunks = (n + kParticleGrain - 1) / kParticleGrain;
    mEscaped.resize(size_t(n));
    mNear.resize(size_t(n));
    mEscapedCount.assign(size_t(chunks), 0);
    mNearCount.assign(size_t(chunks), 0);
    Vec3* pos = mParticles.position.data();
    float* rad = mParticles.radius.data();
    int8_t* sign = mParticles.sign.data();
    mDeadCount.assign(size_t(chunks), 0);
    const GridView solidView = solid ? GridView(*solid) : GridView(mLs.phi);
    const MacView macView(mac);
    ParticleStep a{vel,
                   mSettings.particleFaceVelocity ? &macView : nullptr,
                   solid ? &solidView : nullptr,
                   o,
                   lo,
                   hi,
                   invH,
                   h,
                   step,
                   rMin,
                   rMax,
                   recheck,
                   rk3,
                   pos,
                   rad,
                   sign,
                   n,
                   mEscaped.data(),
                   mNear.data(),
                   mOpen,
                   Vec3(-0.5f),
                   Vec3(s.size) - 0.5f};
    forChunks(0, chunks, 1, [&](int64_t c0, int64_t c1) {
        for (int64_t c = c0; c < c1; ++c)
            advectParticleChunk(a, c, &mEscapedCount[size_t(c)], &mNearCount[size_t(c)],
                                &mDeadCount[size_t(c)]);
    });
    for (const int32_t d : mDeadCount) mLive -= d;
}

// Step 6: the escape test on the redistanced phi, for the particles listed near escaping in
// step 2 (the others are more than kRecheckCells inside their side, further than redistancing
// moves phi), and the radii of those that did not escape.
void LiquidSurface::recheckEscaped() {
    const GridShape& s = mLs.phi.shape();
    const float invH = 1.0f / s.spacing, h = s.spacing;
    const Vec3 o = s.origin;
    const GridView phi(mLs.phi);
    const fluidkernels::ClampedGrid grid{phi.d, {phi.nx, phi.ny, phi.nz}, phi.sy, phi.sz};
    const float rMin = mSettings.particleRadiusMin * h, rMax = mSettings.particleRadiusMax * h;
    const int64_t chunks = int64_t(mNearCount.size());
    const Vec3* pos = mParticles.position.data();
    float* rad = mParticles.radius.data();
    const int8_t* sign = mParticles.sign.data();
    forChunks(0, chunks, 1, [&](int64_t c0, int64_t c1) {
        for (int64_t c = c0; c < c1; ++c) {
            const int64_t b = c * kParticleGrain;
            int32_t count = 0;
            const int32_t near = mNearCount[size_t(c)];
            // phi.sample four particles at a time (fluidkernels::sampleClamped4, the same
            // arithmetic as GridView::sample), then each in turn in list order.
            for (int32_t q0 = 0; q0 < near; q0 += 4) {
                const int m = int(std::min<int32_t>(4, near - q0));
                int32_t ps[4];
                fluidkernels::F4 g4[3];
                for (int l = 0; l < 4; ++l) {
                    ps[l] = mNear[size_t(b + q0 + std::min(l, m - 1))];
                    const Vec3 g = (pos[ps[l]] - o) * invH - 0.5f;
                    for (int a = 0; a < 3; ++a) g4[a][l] = g[a];
                }
                float f[4];
                fluidkernels::sampleClamped4(grid, g4, f);
                for (int l = 0; l < m; ++l) {
                    const int32_t p = ps[l];
                    const float sp = float(sign[p]) * f[l];
                    if (sp < -rad[p])
                        mEscaped[size_t(b + count++)] = p;
                    else
                        rad[p] = std::clamp(sp, rMin, rMax);
                }
            }
            mEscapedCount[size_t(c)] = count;
        }
    });
}

// ---------------------------------------------------------------------------------------------
// Steps 3 and 6: the escaped particles' spheres correct phi (Enright 2002 eq 13-15). Serial in
// particle order; max and min do not depend on the order anyway.

void LiquidSurface::correct() {
    ScalarGrid& phi = mLs.phi;
    const GridShape& s = phi.shape();
    const float invH = 1.0f / s.spacing, h = s.spacing;
    const Vec3 o = s.origin;
    const int nx = s.size.x, ny = s.size.y, nz = s.size.z;
    if (mTouched.size() != size_t(s.cellCount())) mTouched.assign(size_t(s.cellCount()), 0);
    if (!(mPlus.shape() == s)) {
        mPlus.reset(s);
        mMinus.reset(s);
    }
    mTouchedList.clear();
    const int64_t chunks = int64_t(mEscapedCount.size());
    // Escaped particles further than this on the wrong side are deleted before they correct
    // (the test reads phi before this pass's corrections: they do not depend on the order).
    const float far = mSettings.deleteEscapedCells * h;
    // The air particles' own distance (deleteEscapedAirCells, 0: the same).
    const float farAir = mSettings.deleteEscapedAirCells > 0.0f ? mSettings.deleteEscapedAirCells * h : far;
    // Escaped air particles are deleted (deleteEscapedAir: the one-phase fluid's air pockets).
    const bool deleteAir = mSettings.deleteEscapedAir;
    const GridView before(phi);
    for (int64_t c = 0; c < chunks; ++c) {
        const int32_t* list = mEscaped.data() + c * kParticleGrain;
        for (int32_t q = 0; q < mEscapedCount[size_t(c)]; ++q) {
            const int32_t p = list[q];
            const Vec3 g = (mParticles.position[size_t(p)] - o) * invH - 0.5f;
            const float r = mParticles.radius[size_t(p)];
            const int8_t sg = mParticles.sign[size_t(p)];
            if (sg == 0) continue;
            const float farHere = sg > 0 ? farAir : far;
            if ((sg > 0 && deleteAir) || (farHere > 0.0f && float(sg) * before.sample(g) < -farHere)) {
                mParticles.sign[size_t(p)] = 0;
                --mLive;
                ++mEscapedDeleted;
                continue;
            }
            const int i0 = int(std::floor(g.x)), j0 = int(std::floor(g.y)),
                      k0 = int(std::floor(g.z));
            for (int dk = 0; dk < 2; ++dk)
                for (int dj = 0; dj < 2; ++dj)
                    for (int di = 0; di < 2; ++di) {
                        const int i = i0 + di, j = j0 + dj, k = k0 + dk;
                        if (i < 0 || j < 0 || k < 0 || i >= nx || j >= ny || k >= nz) continue;
                        const int64_t cell = phi.index(i, j, k);
                        if (!mTouched[size_t(cell)]) {
                            mTouched[size_t(cell)] = 1;
                            mTouchedList.push_back(int32_t(cell));
                            mPlus[cell] = phi[cell];
                            mMinus[cell] = phi[cell];
                        }
                        const float d = glm::length(g - Vec3(float(i), float(j), float(k))) * h;
                        const float sphere = float(sg) * (r - d) + 0.0f;
                        if (sg > 0)
                            mPlus[cell] = std::max(mPlus[cell], sphere);
                        else
                            mMinus[cell] = std::min(mMinus[cell], sphere);
                    }
        }
    }
    for (const int32_t cell : mTouchedList) {
        const float a = mPlus[cell], b = mMinus[cell];
        const float was = phi[cell];
        phi[cell] = std::abs(a) <= std::abs(b) ? a : b;
        mTouched[size_t(cell)] = 0;
        if (mMeasureStageVolumes) {  // diagnostics: the volume change, by the side that won
            const double dv = double(std::clamp(0.5f - phi[cell] * invH, 0.0f, 1.0f) -
                                     std::clamp(0.5f - was * invH, 0.0f, 1.0f)) *
                              double(h) * h * h;
            (std::abs(a) <= std::abs(b) ? mDvAir : mDvLiquid) += dv;
        }
    }
}

// ---------------------------------------------------------------------------------------------
// Step 4: phi in the solid cells next to the fluid is the mean of its non-solid neighbours (two
// layers, Jacobi), so the zero crossing runs into the wall, not along it.

void LiquidSurface::extendIntoSolid(const ScalarGrid& solid) {
    ScalarGrid& phi = mLs.phi;
    const GridShape& s = phi.shape();
    const int nx = s.size.x, ny = s.size.y, nz = s.size.z;
    const int64_t cells = s.cellCount(), rows = int64_t(ny) * nz;
    mSolidState.resize(size_t(cells));
    uint8_t* state = mSolidState.data();
    forChunks(0, cells, 8192, [&](int64_t a, int64_t b) {
        for (int64_t c = a; c < b; ++c) state[c] = solid[c] < 0.0f ? 0 : 1;
    });
    const int64_t sy = nx, sz = int64_t(nx) * ny;
    for (int layer = 0; layer < 2; ++layer) {
        forChunks(0, rows, kRowGrain, [&](int64_t r0, int64_t r1) {
            for (int64_t r = r0; r < r1; ++r) {
                const int j = int(r % ny), k = int(r / ny);
                const int64_t base = r * nx;
                int anySolid = 0;  // a row without a solid cell to fill is skipped
                for (int i = 0; i < nx; ++i) anySolid |= state[base + i] == 0 ? 1 : 0;
                if (!anySolid) continue;
                for (int i = 0; i < nx; ++i) {
                    const int64_t c = base + i;
                    if (state[c] != 0) continue;
                    float sum = 0.0f;
                    int count = 0;
                    // Layer 1 counts layer 0's fills (2) as fluid; a layer's own fills
                    // (2 + layer) count only in the next one.
                    auto take = [&](bool inside, int64_t nb) {
                        if (inside && (state[nb] == 1 || (layer == 1 && state[nb] == 2))) {
                            sum += phi[nb];
                            ++count;
                        }
                    };
                    take(i > 0, c - 1);
                    take(i + 1 < nx, c + 1);
                    take(j > 0, c - sy);
                    take(j + 1 < ny, c + sy);
                    take(k > 0, c - sz);
                    take(k + 1 < nz, c + sz);
                    if (count) {
                        phi[c] = sum / float(count);
                        state[c] = uint8_t(2 + layer);
                    }
                }
            }
        });
    }
}

// Step 5.
void LiquidSurface::redistance() {
    mLs.updateActiveBricks();
    reinitialize(&mLs, &mReinit);
}

// ---------------------------------------------------------------------------------------------
// Step 7: reseeding (Enright 2002 sec. 3.3), rebuilding the particle arrays in cell order.

void LiquidSurface::reseed(const ScalarGrid* solid) {
    const GridShape& s = mLs.phi.shape();
    const float invH = 1.0f / s.spacing, h = s.spacing;
    const Vec3 o = s.origin;
    const int nx = s.size.x, ny = s.size.y;
    const int64_t cells = s.cellCount();
    const GridView phi(mLs.phi);
    const float seedBand = mSettings.seedBandCells * h;
    const float rMin = mSettings.particleRadiusMin * h, rMax = mSettings.particleRadiusMax * h;
    const int target = mSettings.particlesPerCell;
    const int64_t n = int64_t(mParticles.size());
    const Vec3 lo(-0.5f + kEdgeMargin), hi = Vec3(s.size) - 0.5f - kEdgeMargin;

    // A. Each particle's cell (-1 for a dead slot), and whether it escaped: escaped particles are
    // kept first where a cell holds too many (they carry what the grid lost, Enright 2002).
    mCellOf.resize(size_t(n));
    mEscapedFlag.resize(size_t(n));
    forChunks(0, n, kParticleGrain, [&](int64_t a, int64_t b) {
        for (int64_t p = a; p < b; ++p) {
            const int8_t sg = mParticles.sign[size_t(p)];
            if (sg == 0) {
                mCellOf[size_t(p)] = -1;
                continue;
            }
            const Vec3 g = (mParticles.position[size_t(p)] - o) * invH - 0.5f;
            const float sp = float(sg) * phi.sample(g);
            mEscapedFlag[size_t(p)] = sp < -mParticles.radius[size_t(p)];
            const Vec3i c = glm::clamp(Vec3i(glm::floor(g + 0.5f)), Vec3i(0), s.size - 1);
            mCellOf[size_t(p)] = int32_t(c.x + int64_t(nx) * (c.y + int64_t(ny) * c.z));
        }
    });
    // B. Counting sort by cell (serial), the escaped particles of a cell first.
    mCellStart.assign(size_t(cells + 1), 0);
    for (int64_t p = 0; p < n; ++p)
        if (mCellOf[size_t(p)] >= 0) ++mCellStart[size_t(mCellOf[size_t(p)]) + 1];
    for (int64_t c = 0; c < cells; ++c) mCellStart[size_t(c + 1)] += mCellStart[size_t(c)];
    const int32_t sorted = mCellStart[size_t(cells)];
    mOrder.resize(size_t(sorted));
    {
        // mKeep's first `cells` entries serve as the scatter cursors here.
        mKeep.resize(size_t(cells) * 2);
        for (int64_t c = 0; c < cells; ++c) mKeep[size_t(c)] = mCellStart[size_t(c)];
        for (int pass = 0; pass < 2; ++pass)
            for (int64_t p = 0; p < n; ++p) {
                const int32_t c = mCellOf[size_t(p)];
                if (c >= 0 && mEscapedFlag[size_t(p)] == (pass == 0))
                    mOrder[size_t(mKeep[size_t(c)]++)] = int32_t(p);
            }
    }
    // C. Per cell: particles kept (at most particlesPerCell, the first in slot order) and new.
    const GridView solidView = solid ? GridView(*solid) : GridView(mLs.phi);
    mOutStart.resize(size_t(cells + 1));
    forChunks(0, cells, kCellGrain, [&](int64_t a, int64_t b) {
        for (int64_t c = a; c < b; ++c) {
            const float pc = std::abs(mLs.phi[c]);
            const bool open = !solid || (*solid)[c] >= 0.0f;
            const bool seedCell = open && pc < seedBand;
            const bool keepCell = seedCell;
            const int count = mCellStart[size_t(c + 1)] - mCellStart[size_t(c)];
            const int keep = keepCell ? std::min(count, target) : 0;
            mKeep[size_t(2 * c)] = keep;
            // No new particles where an escaped one sits: there the grid's sign is the one the
            // particles dispute, and a new particle of the grid's side would fight them.
            const bool escaped =
                count > 0 && mEscapedFlag[size_t(mOrder[size_t(mCellStart[size_t(c)])])];
            mKeep[size_t(2 * c + 1)] = seedCell && !escaped ? target - keep : 0;
        }
    });
    // The scatter cursors above (mKeep's first `cells` entries) were used up before C.
    mOutStart[0] = 0;
    int64_t kept = 0, fresh = 0;
    for (int64_t c = 0; c < cells; ++c) {
        kept += mKeep[size_t(2 * c)];
        fresh += mKeep[size_t(2 * c + 1)];
        mOutStart[size_t(c + 1)] =
            mOutStart[size_t(c)] + mKeep[size_t(2 * c)] + mKeep[size_t(2 * c + 1)];
    }
    const int64_t total = mOutStart[size_t(cells)];
    auto grow = [&](auto* v) {
        if (v->capacity() < size_t(total)) v->reserve(size_t(total) + size_t(total) / 4);
        v->resize(size_t(total));
    };
    grow(&mNext.position);
    grow(&mNext.radius);
    grow(&mNext.sign);

    // D. Write the kept particles and seed the new ones, cell by cell. A new particle starts at
    // a random point of its cell and takes the side it lands on (so the band fills evenly, half
    // on each side); where it lies closer to the surface than rMin or past the seeding band it
    // is attracted along the normal (Enright 2002 sec. 3.3) to a random phi inside the range.
    const int64_t reseedIndex = mReseedCount;
    const uint64_t seed = mSettings.seed;
    const int64_t chunks = (cells + kCellGrain - 1) / kCellGrain;
    std::vector<int64_t>& failed = mFailedPerChunk;
    failed.assign(size_t(chunks), 0);
    forChunks(0, chunks, 1, [&](int64_t c0, int64_t c1) {
        for (int64_t ch = c0; ch < c1; ++ch) {
            int64_t fails = 0;
            const int64_t cb = ch * kCellGrain, ce = std::min(cb + kCellGrain, cells);
            for (int64_t c = cb; c < ce; ++c) {
                const int keep = mKeep[size_t(2 * c)], add = mKeep[size_t(2 * c + 1)];
                int64_t out = mOutStart[size_t(c)];
                const int32_t first = mCellStart[size_t(c)];
                for (int32_t q = first; q < first + keep; ++q, ++out) {
                    const int32_t p = mOrder[size_t(q)];
                    mNext.position[size_t(out)] = mParticles.position[size_t(p)];
                    mNext.radius[size_t(out)] = mParticles.radius[size_t(p)];
                    mNext.sign[size_t(out)] = mParticles.sign[size_t(p)];
                }
                if (add == 0) continue;
                const int ci = int(c % nx), cj = int((c / nx) % ny),
                          ck = int(c / (int64_t(nx) * ny));
                const Vec3 corner(float(ci) - 0.5f, float(cj) - 0.5f, float(ck) - 0.5f);
                for (int m = 0; m < add; ++m, ++out) {
                    Rng rng(seed, reseedIndex, c, m);
                    Vec3 g = corner + Vec3(rng.uniform(), rng.uniform(), rng.uniform());
                    const float u = rng.uniform();
                    float v = phi.sample(g);
                    const int8_t sg = v < 0.0f ? -1 : 1;
                    float value = float(sg) * v;
                    bool ok = value >= rMin && value <= seedBand;
                    if (!ok) {
                        const float goal = float(sg) * (value < rMin ? rMin + u * 0.5f * h
                                                                     : seedBand - u * 0.5f * h);
                        float lambda = 1.0f;
                        for (int it = 0; it < kAttractIterations && !ok; ++it) {
                            Vec3 grad;
                            v = phi.sampleGrad(g, &grad);
                            const float len = glm::length(grad);
                            if (len < 1e-12f) break;
                            g = glm::clamp(g + (lambda * (goal - v) * invH / len) * grad, lo, hi);
                            value = float(sg) * phi.sample(g);
                            ok = value >= rMin && value <= seedBand;
                            lambda *= 0.5f;
                        }
                    }
                    if (ok && solid && solidView.sample(g) < 0.0f) ok = false;
                    if (!ok) {
                        mNext.position[size_t(out)] = o + (corner + 1.0f) * h;
                        mNext.radius[size_t(out)] = 0.0f;
                        mNext.sign[size_t(out)] = 0;
                        ++fails;
                        continue;
                    }
                    mNext.position[size_t(out)] = o + (g + 0.5f) * h;
                    mNext.radius[size_t(out)] = std::clamp(value, rMin, rMax);
                    mNext.sign[size_t(out)] = sg;
                }
            }
            failed[size_t(ch)] = fails;
        }
    });
    int64_t fails = 0;
    for (const int64_t f : failed) fails += f;
    const int64_t liveBefore = mLive;
    std::swap(mParticles.position, mNext.position);
    std::swap(mParticles.radius, mNext.radius);
    std::swap(mParticles.sign, mNext.sign);
    mLive = kept + fresh - fails;
    mStats.reseeded = true;
    mStats.seeded = fresh - fails;
    mStats.deleted = liveBefore - kept;
    ++mReseedCount;
}

// ---------------------------------------------------------------------------------------------

void LiquidSurface::advance(const MacGrid& mac, const ScalarGrid& solidPhi, float dt) {
    CORRODE_ASSERT(mac.cells == mLs.phi.shape(), "liquid surface: MAC grid of another shape");
    const bool hasSolid = solidPhi.cellCount() > 0;
    if (hasSolid) {
        CORRODE_ASSERT(solidPhi.shape() == mLs.phi.shape(), "liquid surface: solid phi shape");
        mSolid = solidPhi;
    } else if (mSolid.cellCount() > 0) {
        mSolid = ScalarGrid();
    }
    const ScalarGrid* solid = hasSolid ? &solidPhi : nullptr;
    LiquidSurfaceStats st;
    mStats = st;
    {
        ScopedTimer t(&st.total);
        mEscapedDeleted = 0;
        // Diagnostics: the volume's change over each stage (setMeasureStageVolumes).
        double vMark = mMeasureStageVolumes ? computeVolume() : 0.0;
        auto dv = [&](double* out) {
            if (!mMeasureStageVolumes) return;
            const double v = computeVolume();
            *out += v - vMark;
            vMark = v;
        };
        const MacGrid* vel = &mac;
        if (mSettings.airProjectionIterations > 0) {
            ScopedTimer t1(&st.airProjection);
            vel = &projectAirBand(mac, solid);
        }
        if (mMeasureStageVolumes) measureTransportDivergence(*vel, dt, &st);
        {
            ScopedTimer t1(&st.advectPhi);
            buildVelocity(*vel);
            advectPhi(dt);
        }
        dv(&st.dvAdvectPhi);
        const bool pls = mSettings.particles;
        if (pls) {
            {
                ScopedTimer t1(&st.advectParticles);
                advectParticles(*vel, solid, dt);
            }
            for (const int32_t c : mEscapedCount) st.escaped += c;
            ScopedTimer t1(&st.correct);
            correct();
        }
        dv(&st.dvCorrect);
        if (solid) {
            ScopedTimer t1(&st.correct);
            extendIntoSolid(*solid);
        }
        dv(&st.dvExtend);
        {
            ScopedTimer t1(&st.reinit);
            redistance();
            restoreOpenRows();
        }
        dv(&st.dvRedistance);
        if (pls) {
            {
                ScopedTimer t1(&st.radii);
                recheckEscaped();
            }
            for (const int32_t c : mEscapedCount) st.escapedAfterReinit += c;
            {
                ScopedTimer t1(&st.correct);
                correct();
            }
            dv(&st.dvRecorrect);
            ++mStep;
            if (mStep % mSettings.reseedEvery == 0) {
                ScopedTimer t1(&st.reseed);
                reseed(solid);
                st.reseeded = mStats.reseeded;
                st.seeded = mStats.seeded;
                st.deleted = mStats.deleted;
            }
        } else {
            ++mStep;
        }
    }
    st.particles = mLive;
    st.escapedDeleted = mEscapedDeleted;
    st.dvCorrectAir = mDvAir;
    st.dvCorrectLiquid = mDvLiquid;
    mDvAir = mDvLiquid = 0.0;
    mStats = st;
}

// ---------------------------------------------------------------------------------------------
// Diagnostics (setMeasureStageVolumes): the volume change that the transport velocity itself
// makes, sum over cells of f div(u) h^3 dt (f the liquid fraction of computeVolume, div the MAC
// divergence of `vel`): a phi moved exactly by a velocity that is not divergence-free in a
// cell compresses (div < 0) or dilates the liquid part of it. Serial, in cell order.
void LiquidSurface::measureTransportDivergence(const MacGrid& vel, float dt,
                                               LiquidSurfaceStats* st) const {
    const GridShape& s = mLs.phi.shape();
    const Vec3i n = s.size;
    const float h = s.spacing, invH = 1.0f / h;
    for (int k = 0; k < n.z; ++k)
        for (int j = 0; j < n.y; ++j)
            for (int i = 0; i < n.x; ++i) {
                const float p = mLs.phi.at(i, j, k);
                const float f = std::clamp(0.5f - p * invH, 0.0f, 1.0f);
                if (!(f > 0.0f)) continue;
                const double div = double(vel.u.at(i + 1, j, k) - vel.u.at(i, j, k) +
                                          vel.v.at(i, j + 1, k) - vel.v.at(i, j, k) +
                                          vel.w.at(i, j, k + 1) - vel.w.at(i, j, k));
                (p < 0.0f ? st->dvDivLiquid : st->dvDivAir) += double(f) * div * h * h * dt;
            }
}

double LiquidSurface::computeVolume() const {
    const ScalarGrid& phi = mLs.phi;
    const GridShape& s = phi.shape();
    const float invH = 1.0f / s.spacing;
    const bool solid = mSolid.cellCount() == s.cellCount() && s.cellCount() > 0;
    const int64_t rows = int64_t(s.size.y) * s.size.z;
    const int nx = s.size.x;
    const double sum = parallelReduce(
        int64_t(0), rows, kRowGrain, 0.0,
        [&](int64_t r0, int64_t r1) {
            double acc = 0.0;
            for (int64_t r = r0; r < r1; ++r) {
                // A row of air only adds nothing: a vectorized test first.
                int any = 0;
                for (int i = 0; i < nx; ++i) any |= !(0.5f - phi[r * nx + i] * invH <= 0.0f);
                if (!any) continue;
                for (int i = 0; i < nx; ++i) {
                    const int64_t c = r * nx + i;
                    const float t = 0.5f - phi[c] * invH;
                    if (t <= 0.0f) continue;  // air: adds +0 (skipped, the same sum)
                    float f = std::clamp(t, 0.0f, 1.0f);
                    if (solid) f *= std::clamp(0.5f + mSolid[c] * invH, 0.0f, 1.0f);
                    acc += double(f);
                }
            }
            return acc;
        },
        [](double a, double b) { return a + b; });
    const double h = s.spacing;
    return sum * h * h * h;
}

// ---------------------------------------------------------------------------------------------

double LiquidSurface::correctVolume(double targetVolume, float maxShiftCells, double* volumeBefore) {
    ScalarGrid& phi = mLs.phi;
    const GridShape& s = phi.shape();
    if (volumeBefore) *volumeBefore = 0.0;
    if (s.cellCount() == 0) return 0.0;
    const float h = s.spacing, invH = 1.0f / h, w = mLs.bandWidth();
    const bool solid = mSolid.cellCount() == s.cellCount();
    const int64_t rows = int64_t(s.size.y) * s.size.z;
    const int nx = s.size.x;
    const bool volumeSolid = solid && s.cellCount() > 0;  // computeVolume()'s test
    double total = 0.0;
    // One pass for both sums, each accumulated as computeVolume() and the ramp's own pass
    // accumulate them (the same chunks, order and operations: the same values bitwise).
    // v: the volume (computeVolume() / h^3); ramp: dV/d(offset), the cells on the estimator's
    // ramp weighted by their open fraction. The offset of one Newton step and the sums for the
    // next go in one pass (each row offset, then summed: a row's sums read only that row).
    struct Sums {
        double v = 0.0, ramp = 0.0;
    };
    auto applyRow = [&](int64_t r, float d) {
        // A select, not a branch (the same values; vectorized).
        for (int64_t c = r * nx; c < (r + 1) * nx; ++c) {
            const float p = phi[c];
            phi[c] = std::abs(p) < w ? std::clamp(p - d, -w, w) + 0.0f : p;
        }
    };
    // A row whose every phi is >= w (air past the band) is left as it is by applyRow and adds
    // nothing to either sum (t <= 1/2 - bandCells < 0, |phi| >= w > h/2): the first pass marks
    // such rows and the later ones skip them (an offset changes only cells with |phi| < w, so
    // a marked row stays so). The same values as visiting them.
    mRowAir.resize(size_t(rows));
    uint8_t* rowAir = mRowAir.data();
    auto sumsPass = [&](bool apply, float d) {
        return parallelReduce(
            int64_t(0), rows, kRowGrain, Sums{},
            [&](int64_t r0, int64_t r1) {
                Sums acc;
                for (int64_t r = r0; r < r1; ++r) {
                    if (apply) {
                        if (rowAir[r]) continue;
                        applyRow(r, d);
                    }
                    // A row of air off the ramp only adds nothing: a vectorized test first.
                    int any = 0, band = 0;
                    for (int i = 0; i < nx; ++i) {
                        const float p = phi[r * nx + i];
                        any |= !(0.5f - p * invH <= 0.0f) | (std::abs(p) < 0.5f * h);
                        band |= !(p >= w);
                    }
                    if (!apply) rowAir[r] = band ? 0 : 1;
                    if (!any) continue;
                    for (int i = 0; i < nx; ++i) {
                        const int64_t c = r * nx + i;
                        const float t = 0.5f - phi[c] * invH;
                        const bool onRamp = std::abs(phi[c]) < 0.5f * h;
                        // Air off the ramp adds +0 to both sums (skipped: the same values,
                        // without the adds' latency chain over the air).
                        if (t <= 0.0f && !onRamp) continue;
                        float f = std::clamp(t, 0.0f, 1.0f);
                        if (volumeSolid) f *= std::clamp(0.5f + mSolid[c] * invH, 0.0f, 1.0f);
                        acc.v += double(f);
                        if (!onRamp) continue;
                        acc.ramp +=
                            solid ? double(std::clamp(0.5f + mSolid[c] * invH, 0.0f, 1.0f)) : 1.0;
                    }
                }
                return acc;
            },
            [](Sums a, Sums b) { return Sums{a.v + b.v, a.ramp + b.ramp}; });
    };
    constexpr int kIterations = 3;
    Sums sums = sumsPass(false, 0.0f);
    if (volumeBefore) *volumeBefore = sums.v * double(s.spacing) * s.spacing * s.spacing;
    for (int it = 0; it < kIterations; ++it) {
        const double hv = s.spacing;
        const double v = sums.v * hv * hv * hv;
        const double ramp = sums.ramp;
        if (ramp <= 0.0) break;
        const double hd = h;
        double shift = (targetVolume - v) / (ramp * hd * hd);
        const double limit = double(maxShiftCells) * hd - std::abs(total);
        if (limit <= 0.0) break;
        shift = std::clamp(shift, -limit, limit);
        if (std::abs(shift) < 1e-7 * hd) break;
        const float d = float(shift);
        if (it + 1 < kIterations)
            sums = sumsPass(true, d);  // offset, and the next step's sums
        else
            forChunks(0, rows, kRowGrain, [&](int64_t r0, int64_t r1) {
                for (int64_t r = r0; r < r1; ++r)
                    if (!rowAir[r]) applyRow(r, d);
            });
        total += shift;
    }
    mLs.bricks.setAll(BrickMask::Dirty);
    return total;
}

// ---------------------------------------------------------------------------------------------

void LiquidSurface::editLiquid(const std::function<float(const Vec3&)>& shapePhi, const Vec3& lo,
                               const Vec3& hi, bool add) {
    ScalarGrid& phi = mLs.phi;
    const GridShape& s = phi.shape();
    if (s.cellCount() == 0) return;
    const float w = mLs.bandWidth();
    const Vec3 gl = glm::ceil(s.toIndex(lo)), gh = glm::floor(s.toIndex(hi));
    const Vec3i a = glm::clamp(Vec3i(gl), Vec3i(0), s.size - 1);
    const Vec3i b = glm::clamp(Vec3i(gh), Vec3i(0), s.size - 1);
    if (gh.x < 0 || gh.y < 0 || gh.z < 0 || gl.x > s.size.x - 1 || gl.y > s.size.y - 1 ||
        gl.z > s.size.z - 1)
        return;
    for (int k = a.z; k <= b.z; ++k)
        for (int j = a.y; j <= b.y; ++j)
            for (int i = a.x; i <= b.x; ++i) {
                const float v = shapePhi(s.cellCenter(i, j, k));
                float& p = phi.at(i, j, k);
                p = std::clamp(add ? std::min(p, v) : std::max(p, -v), -w, w) + 0.0f;
            }
    mLs.bricks.setAll(BrickMask::Dirty);
    // Particles of the side that the edit took over would carve it back: delete them.
    const int8_t victim = add ? 1 : -1;
    for (size_t p = 0; p < mParticles.size(); ++p) {
        if (mParticles.sign[p] != victim) continue;
        const Vec3& x = mParticles.position[p];
        if (x.x < lo.x || x.y < lo.y || x.z < lo.z || x.x > hi.x || x.y > hi.y || x.z > hi.z)
            continue;
        if (shapePhi(x) < mParticles.radius[p]) {
            mParticles.sign[p] = 0;
            mParticles.radius[p] = 0.0f;
            --mLive;
        }
    }
}

void LiquidSurface::addLiquid(const std::function<float(const Vec3&)>& shapePhi) {
    const GridShape& s = mLs.phi.shape();
    editLiquid(shapePhi, s.origin - s.spacing, s.origin + s.extent() + s.spacing, true);
}
void LiquidSurface::addLiquid(const std::function<float(const Vec3&)>& shapePhi, const Vec3& lo,
                              const Vec3& hi) {
    editLiquid(shapePhi, lo, hi, true);
}
void LiquidSurface::removeLiquid(const std::function<float(const Vec3&)>& shapePhi) {
    const GridShape& s = mLs.phi.shape();
    editLiquid(shapePhi, s.origin - s.spacing, s.origin + s.extent() + s.spacing, false);
}
void LiquidSurface::removeLiquid(const std::function<float(const Vec3&)>& shapePhi, const Vec3& lo,
                                 const Vec3& hi) {
    editLiquid(shapePhi, lo, hi, false);
}

// ---------------------------------------------------------------------------------------------

void LiquidSurface::save(std::vector<uint8_t>* out) const {
    out->clear();
    Writer w{out};
    w.pod(kMagic);
    w.pod(kVersion);
    const LiquidSurfaceSettings& s = mSettings;
    w.pod(uint8_t(s.particles));
    w.pod(s.particlesPerCell);
    w.pod(s.seedBandCells);
    w.pod(s.reseedEvery);
    w.pod(s.particleRadiusMin);
    w.pod(s.particleRadiusMax);
    w.pod(s.bandCells);
    w.pod(uint8_t(s.macCormack));
    w.pod(s.particleRk);
    w.pod(s.seed);
    w.pod(s.deleteEscapedCells);
    w.pod(s.airProjectionIterations);
    w.pod(s.airBandCells);
    w.pod(uint8_t(s.particleFaceVelocity));
    w.pod(uint8_t(s.deleteEscapedAir));
    w.pod(s.deleteEscapedAirCells);
    writeShape(&w, mLs.phi.shape());
    w.vec(mLs.phi.data());
    writeShape(&w, mSolid.shape());
    w.vec(mSolid.data());
    w.vec(mParticles.position);
    w.vec(mParticles.radius);
    w.vec(mParticles.sign);
    w.pod(mStep);
    w.pod(mReseedCount);
    w.pod(mLive);
}

bool LiquidSurface::load(const uint8_t* data, size_t size, std::string* error) {
    Reader r{data, size};
    uint32_t magic = 0, version = 0;
    r.pod(&magic);
    r.pod(&version);
    if (!r.ok || magic != kMagic) {
        if (error) *error = "liquid surface: not a liquid-surface checkpoint";
        return false;
    }
    if (version != kVersion && version != 1 && version != 2 && version != 3) {
        if (error)
            *error = "liquid surface: checkpoint version " + std::to_string(version) +
                     ", expected " + std::to_string(kVersion);
        return false;
    }
    LiquidSurfaceSettings s;
    uint8_t particles = 0, mac = 0;
    r.pod(&particles);
    r.pod(&s.particlesPerCell);
    r.pod(&s.seedBandCells);
    r.pod(&s.reseedEvery);
    r.pod(&s.particleRadiusMin);
    r.pod(&s.particleRadiusMax);
    r.pod(&s.bandCells);
    r.pod(&mac);
    r.pod(&s.particleRk);
    r.pod(&s.seed);
    uint8_t faceVelocity = 0;
    if (version >= 2) {
        r.pod(&s.deleteEscapedCells);
        r.pod(&s.airProjectionIterations);
        r.pod(&s.airBandCells);
        r.pod(&faceVelocity);
    }
    s.particleFaceVelocity = faceVelocity != 0;
    uint8_t deleteAir = 0;  // before version 3: both signs corrected
    if (version >= 3) r.pod(&deleteAir);
    s.deleteEscapedAir = deleteAir != 0;
    if (version >= 4) r.pod(&s.deleteEscapedAirCells);  // before: 0, deleteEscapedCells for both
    s.particles = particles != 0;
    s.macCormack = mac != 0;
    GridShape shape, solidShape;
    std::vector<float> phi, solid;
    LiquidParticles parts;
    int64_t step = 0, reseeds = 0, live = 0;
    readShape(&r, &shape);
    r.vec(&phi, size);
    readShape(&r, &solidShape);
    r.vec(&solid, size);
    r.vec(&parts.position, size);
    r.vec(&parts.radius, size);
    r.vec(&parts.sign, size);
    r.pod(&step);
    r.pod(&reseeds);
    r.pod(&live);
    auto shapeOk = [](const GridShape& g) {
        return g.size.x >= 0 && g.size.y >= 0 && g.size.z >= 0 && g.spacing > 0.0f &&
               g.cellCount() < (int64_t(1) << 31);
    };
    if (!r.ok || !shapeOk(shape) || !shapeOk(solidShape) ||
        phi.size() != size_t(shape.cellCount()) || solid.size() != size_t(solidShape.cellCount()) ||
        (solid.size() && !(solidShape == shape)) || parts.radius.size() != parts.position.size() ||
        parts.sign.size() != parts.position.size()) {
        if (error) *error = "liquid surface: truncated or inconsistent checkpoint";
        return false;
    }
    const LiquidSurfaceSettings clean = sanitized(s);
    if (clean.particlesPerCell != s.particlesPerCell || clean.seedBandCells != s.seedBandCells ||
        clean.bandCells != s.bandCells || clean.reseedEvery != s.reseedEvery ||
        clean.particleRadiusMin != s.particleRadiusMin ||
        clean.particleRadiusMax != s.particleRadiusMax || clean.particleRk != s.particleRk ||
        clean.deleteEscapedCells != s.deleteEscapedCells ||
        clean.airProjectionIterations != s.airProjectionIterations ||
        clean.airBandCells != s.airBandCells ||
        shape.size.x > kMaxRow) {
        if (error) *error = "liquid surface: bad settings in checkpoint";
        return false;
    }
    mSettings = s;
    mLs.reset(shape, s.bandCells);
    mLs.phi.data() = std::move(phi);
    if (solid.empty()) {
        mSolid = ScalarGrid();
    } else {
        mSolid.reset(solidShape);
        mSolid.data() = std::move(solid);
    }
    mParticles = std::move(parts);
    mStep = step;
    mReseedCount = reseeds;
    mLive = live;
    mStats = LiquidSurfaceStats();
    mStats.particles = live;
    return true;
}

}  // namespace corrode
