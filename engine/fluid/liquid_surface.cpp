#include "fluid/liquid_surface.h"

#include <algorithm>
#include <cmath>
#include <cstring>

#include "core/assert.h"
#include "core/memory.h"
#include "core/parallel.h"
#include "core/profile.h"

namespace corrode {
namespace {

constexpr int64_t kParticleGrain = 4096;  // particles per parallel chunk
constexpr int64_t kRowGrain = 16;         // grid rows (fixed j, k) per parallel chunk
constexpr int64_t kCellGrain = 2048;      // cells per parallel chunk (reseed)
constexpr int kAttractIterations = 5;     // Enright 2002 sec. 3.3: attraction steps per particle
constexpr float kEdgeMargin = 1e-3f;      // particles stay this many cells inside the box

// Trilinear samples of a cell-centred grid at index coordinates (cell centre (i,j,k) = (i,j,k)),
// constant past the border like Grid3::sample. At integer coordinates the value is the cell's
// own, exactly.
struct GridView {
    const float* d = nullptr;
    int nx = 0, ny = 0, nz = 0;
    int64_t sy = 0, sz = 0;

    explicit GridView(const ScalarGrid& g)
        : d(g.data().data()), nx(g.size().x), ny(g.size().y), nz(g.size().z), sy(g.size().x),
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
        const float dx = lerp(lerp(v100 - v000, v110 - v010, c.ty),
                              lerp(v101 - v001, v111 - v011, c.ty), c.tz);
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

// The MAC velocity (m/s) at cell index coordinates g: each face grid's index coordinates are the
// cell ones shifted by +1/2 along its axis.
struct MacView {
    GridView u, v, w;
    explicit MacView(const MacGrid& m) : u(m.u), v(m.v), w(m.w) {}
    Vec3 at(const Vec3& g) const {
        return Vec3(u.sample(g.x + 0.5f, g.y, g.z), v.sample(g.x, g.y + 0.5f, g.z),
                    w.sample(g.x, g.y, g.z + 0.5f));
    }
};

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
constexpr uint32_t kVersion = 1;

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
    s.particlesPerCell -= s.particlesPerCell % 2;
    s.seedBandCells = std::clamp(s.seedBandCells, 1.0f, 7.0f);
    s.bandCells = std::clamp(std::max(s.bandCells, s.seedBandCells + 1.0f), 1.0f, 8.0f);
    s.reseedEvery = std::max(s.reseedEvery, 1);
    s.particleRadiusMin = std::clamp(s.particleRadiusMin, 0.01f, 1.0f);
    s.particleRadiusMax = std::clamp(s.particleRadiusMax, s.particleRadiusMin, 2.0f);
    s.particleRk = s.particleRk == 3 ? 3 : 2;
    return s;
}

}  // namespace

void LiquidSurface::reset(const GridShape& cells,
                          const std::function<float(const Vec3&)>& initialPhi,
                          const LiquidSurfaceSettings& settings) {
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
// Step 1: semi-Lagrangian advection of phi in the band (RK2 back-trace), optionally MacCormack.

void LiquidSurface::advectPhi(const MacGrid& mac, float dt) {
    const GridShape& s = mLs.phi.shape();
    const int nx = s.size.x, ny = s.size.y;
    const float w = mLs.bandWidth();
    const float step = dt / s.spacing;  // velocity (m/s) -> index units
    const MacView vel(mac);
    mTmp.reset(s);  // same shape: no allocation once warm
    const int64_t rows = int64_t(ny) * s.size.z;

    // Back-trace of cell (i,j,k) over `h` (index units per m/s, signed).
    auto trace = [&](int i, int j, int k, float hstep) {
        const Vec3 g = Vec3(float(i), float(j), float(k));
        const Vec3 u0 = mac.cellVelocity(i, j, k);
        const Vec3 mid = g - (0.5f * hstep) * u0;
        return g - hstep * vel.at(mid);
    };

    {
        const GridView src(mLs.phi);
        parallelFor(0, rows, kRowGrain, [&](int64_t r0, int64_t r1) {
            for (int64_t r = r0; r < r1; ++r) {
                const int j = int(r % ny), k = int(r / ny);
                const int64_t base = r * nx;
                for (int i = 0; i < nx; ++i) {
                    const float p = mLs.phi[base + i];
                    mTmp[base + i] = std::abs(p) < w ? src.sample(trace(i, j, k, step)) : p;
                }
            }
        });
    }
    if (!mSettings.macCormack) {
        std::swap(mLs.phi, mTmp);
        return;
    }
    // MacCormack (Selle et al. 2008): back-advect the forward result, correct by half the round
    // trip's error, and fall back to the forward value where that leaves the range of the values
    // the forward sample interpolated.
    mTmp2.reset(s);
    const GridView orig(mLs.phi), fwd(mTmp);
    parallelFor(0, rows, kRowGrain, [&](int64_t r0, int64_t r1) {
        for (int64_t r = r0; r < r1; ++r) {
            const int j = int(r % ny), k = int(r / ny);
            const int64_t base = r * nx;
            for (int i = 0; i < nx; ++i) {
                const float p = mLs.phi[base + i];
                if (!(std::abs(p) < w)) {
                    mTmp2[base + i] = p;
                    continue;
                }
                const float f = mTmp[base + i];
                const float back = fwd.sample(trace(i, j, k, -step));
                float v = f + 0.5f * (p - back);
                float lo, hi;
                orig.range(trace(i, j, k, step), &lo, &hi);
                if (v < lo || v > hi) v = f;
                mTmp2[base + i] = v;
            }
        }
    });
    std::swap(mLs.phi, mTmp2);
}

// ---------------------------------------------------------------------------------------------
// Step 2: particle advection (with the escape test of step 3 on the advected phi).

void LiquidSurface::advectParticles(const MacGrid& mac, const ScalarGrid* solid, float dt) {
    const GridShape& s = mLs.phi.shape();
    const float invH = 1.0f / s.spacing, h = s.spacing;
    const float step = dt * invH;
    const Vec3 o = s.origin;
    const Vec3 lo(-0.5f + kEdgeMargin), hi = Vec3(s.size) - 0.5f - kEdgeMargin;
    const MacView vel(mac);
    const GridView phi(mLs.phi);
    const bool rk3 = mSettings.particleRk == 3;
    const int64_t n = int64_t(mParticles.size());
    const int64_t chunks = (n + kParticleGrain - 1) / kParticleGrain;
    mEscaped.resize(size_t(n));
    mEscapedCount.assign(size_t(chunks), 0);
    Vec3* pos = mParticles.position.data();
    const float* rad = mParticles.radius.data();
    const int8_t* sign = mParticles.sign.data();
    parallelFor(0, chunks, 1, [&](int64_t c0, int64_t c1) {
        const GridView* sv = nullptr;
        GridView solidView = solid ? GridView(*solid) : GridView(mLs.phi);
        if (solid) sv = &solidView;
        for (int64_t c = c0; c < c1; ++c) {
            const int64_t b = c * kParticleGrain, e = std::min(b + kParticleGrain, n);
            int32_t count = 0;
            for (int64_t p = b; p < e; ++p) {
                if (sign[p] == 0) continue;
                const Vec3 g = (pos[p] - o) * invH - 0.5f;
                Vec3 g1;
                if (!rk3) {
                    const Vec3 mid = g + (0.5f * step) * vel.at(g);
                    g1 = g + step * vel.at(mid);
                } else {
                    const Vec3 a = g + step * vel.at(g);
                    const Vec3 bb = 0.75f * g + 0.25f * (a + step * vel.at(a));
                    g1 = (1.0f / 3.0f) * g + (2.0f / 3.0f) * (bb + step * vel.at(bb));
                }
                g1 = glm::clamp(g1, lo, hi);
                if (sv) {
                    Vec3 grad;
                    const float sp = sv->sampleGrad(g1, &grad);
                    if (sp < 0.0f) {
                        // One Newton step onto solidPhi = 0 (sp in m, grad in m per index
                        // unit), then a hundredth of a cell further out.
                        const float g2 = glm::dot(grad, grad);
                        if (g2 > 1e-12f) {
                            g1 += (0.01f / std::sqrt(g2) - sp / g2) * grad;
                            g1 = glm::clamp(g1, lo, hi);
                        }
                    }
                }
                pos[p] = o + (g1 + 0.5f) * h;
                const float f = phi.sample(g1);
                if (float(sign[p]) * f < -rad[p]) mEscaped[size_t(b + count++)] = int32_t(p);
            }
            mEscapedCount[size_t(c)] = count;
        }
    });
}

// Escape test on the current phi (step 6) and the radii of the particles that did not escape.
void LiquidSurface::findEscaped(bool adjustRadii) {
    const GridShape& s = mLs.phi.shape();
    const float invH = 1.0f / s.spacing, h = s.spacing;
    const Vec3 o = s.origin;
    const GridView phi(mLs.phi);
    const float rMin = mSettings.particleRadiusMin * h, rMax = mSettings.particleRadiusMax * h;
    const int64_t n = int64_t(mParticles.size());
    const int64_t chunks = (n + kParticleGrain - 1) / kParticleGrain;
    mEscaped.resize(size_t(n));
    mEscapedCount.assign(size_t(chunks), 0);
    const Vec3* pos = mParticles.position.data();
    float* rad = mParticles.radius.data();
    const int8_t* sign = mParticles.sign.data();
    parallelFor(0, chunks, 1, [&](int64_t c0, int64_t c1) {
        for (int64_t c = c0; c < c1; ++c) {
            const int64_t b = c * kParticleGrain, e = std::min(b + kParticleGrain, n);
            int32_t count = 0;
            for (int64_t p = b; p < e; ++p) {
                if (sign[p] == 0) continue;
                const float sp = float(sign[p]) * phi.sample((pos[p] - o) * invH - 0.5f);
                if (sp < -rad[p]) {
                    mEscaped[size_t(b + count++)] = int32_t(p);
                } else if (adjustRadii) {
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
    for (int64_t c = 0; c < chunks; ++c) {
        const int32_t* list = mEscaped.data() + c * kParticleGrain;
        for (int32_t q = 0; q < mEscapedCount[size_t(c)]; ++q) {
            const int32_t p = list[q];
            const Vec3 g = (mParticles.position[size_t(p)] - o) * invH - 0.5f;
            const float r = mParticles.radius[size_t(p)];
            const int8_t sg = mParticles.sign[size_t(p)];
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
                        if (sg > 0) mPlus[cell] = std::max(mPlus[cell], sphere);
                        else mMinus[cell] = std::min(mMinus[cell], sphere);
                    }
        }
    }
    for (const int32_t cell : mTouchedList) {
        const float a = mPlus[cell], b = mMinus[cell];
        phi[cell] = std::abs(a) <= std::abs(b) ? a : b;
        mTouched[size_t(cell)] = 0;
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
    parallelFor(0, cells, 8192, [&](int64_t a, int64_t b) {
        for (int64_t c = a; c < b; ++c) state[c] = solid[c] < 0.0f ? 0 : 1;
    });
    const int64_t sy = nx, sz = int64_t(nx) * ny;
    for (int layer = 0; layer < 2; ++layer) {
        parallelFor(0, rows, kRowGrain, [&](int64_t r0, int64_t r1) {
            for (int64_t r = r0; r < r1; ++r) {
                const int j = int(r % ny), k = int(r / ny);
                const int64_t base = r * nx;
                for (int i = 0; i < nx; ++i) {
                    const int64_t c = base + i;
                    if (state[c] != 0) continue;
                    float sum = 0.0f;
                    int count = 0;
                    auto take = [&](bool inside, int64_t nb) {
                        if (inside && state[nb] == 1) {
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
                        state[c] = 2;
                    }
                }
            }
        });
        parallelFor(0, cells, 8192, [&](int64_t a, int64_t b) {
            for (int64_t c = a; c < b; ++c)
                if (state[c] == 2) state[c] = 1;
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
    const float seedBand = mSettings.seedBandCells * h, keepBand = seedBand + h;
    const float rMin = mSettings.particleRadiusMin * h, rMax = mSettings.particleRadiusMax * h;
    const int target = mSettings.particlesPerCell / 2;
    const int64_t n = int64_t(mParticles.size());
    const Vec3 lo(-0.5f + kEdgeMargin), hi = Vec3(s.size) - 0.5f - kEdgeMargin;

    // A. Each particle's cell, or -1 for the deleted: dead slots, escaped by more than 1.5 r.
    mCellOf.resize(size_t(n));
    parallelFor(0, n, kParticleGrain, [&](int64_t a, int64_t b) {
        for (int64_t p = a; p < b; ++p) {
            const int8_t sg = mParticles.sign[size_t(p)];
            if (sg == 0) {
                mCellOf[size_t(p)] = -1;
                continue;
            }
            const Vec3 g = (mParticles.position[size_t(p)] - o) * invH - 0.5f;
            const float sp = float(sg) * phi.sample(g);
            if (sp < -1.5f * mParticles.radius[size_t(p)]) {
                mCellOf[size_t(p)] = -1;
                continue;
            }
            const Vec3i c = glm::clamp(Vec3i(glm::floor(g + 0.5f)), Vec3i(0), s.size - 1);
            mCellOf[size_t(p)] = int32_t(c.x + int64_t(nx) * (c.y + int64_t(ny) * c.z));
        }
    });
    // B. Counting sort by cell (serial).
    mCellStart.assign(size_t(cells + 1), 0);
    for (int64_t p = 0; p < n; ++p)
        if (mCellOf[size_t(p)] >= 0) ++mCellStart[size_t(mCellOf[size_t(p)]) + 1];
    for (int64_t c = 0; c < cells; ++c) mCellStart[size_t(c + 1)] += mCellStart[size_t(c)];
    const int32_t sorted = mCellStart[size_t(cells)];
    mOrder.resize(size_t(sorted));
    {
        // mKeep's first `cells` entries serve as the scatter cursors here.
        mKeep.resize(size_t(cells) * 4);
        for (int64_t c = 0; c < cells; ++c) mKeep[size_t(c)] = mCellStart[size_t(c)];
        for (int64_t p = 0; p < n; ++p) {
            const int32_t c = mCellOf[size_t(p)];
            if (c >= 0) mOrder[size_t(mKeep[size_t(c)]++)] = int32_t(p);
        }
    }
    // C. Per cell: kept liquid, kept air, new liquid, new air.
    const GridView* sv = nullptr;
    GridView solidView = solid ? GridView(*solid) : GridView(mLs.phi);
    if (solid) sv = &solidView;
    mOutStart.resize(size_t(cells + 1));
    parallelFor(0, cells, kCellGrain, [&](int64_t a, int64_t b) {
        for (int64_t c = a; c < b; ++c) {
            const float pc = std::abs(mLs.phi[c]);
            const bool open = !sv || (*solid)[c] >= 0.0f;
            const bool seedCell = open && pc < seedBand;
            const bool keepCell = pc < keepBand;
            int neg = 0, pos = 0;
            for (int32_t q = mCellStart[size_t(c)]; q < mCellStart[size_t(c + 1)]; ++q)
                (mParticles.sign[size_t(mOrder[size_t(q)])] < 0 ? neg : pos) += 1;
            const int keepNeg = keepCell ? std::min(neg, target) : 0;
            const int keepPos = keepCell ? std::min(pos, target) : 0;
            int32_t* k = mKeep.data() + 4 * c;
            k[0] = keepNeg;
            k[1] = keepPos;
            k[2] = seedCell ? target - keepNeg : 0;
            k[3] = seedCell ? target - keepPos : 0;
        }
    });
    // mKeep's cursors (entries < cells) were overwritten by the loop above only after their use.
    mOutStart[0] = 0;
    for (int64_t c = 0; c < cells; ++c) {
        const int32_t* k = mKeep.data() + 4 * c;
        mOutStart[size_t(c + 1)] = mOutStart[size_t(c)] + k[0] + k[1] + k[2] + k[3];
    }
    const int64_t total = mOutStart[size_t(cells)];
    auto grow = [&](auto* v) {
        if (v->capacity() < size_t(total)) v->reserve(size_t(total) + size_t(total) / 4);
        v->resize(size_t(total));
    };
    grow(&mNext.position);
    grow(&mNext.radius);
    grow(&mNext.sign);

    // D. Write the kept particles and seed the new ones, cell by cell.
    const int64_t reseedIndex = mReseedCount;
    const uint64_t seed = mSettings.seed;
    const int64_t chunks = (cells + kCellGrain - 1) / kCellGrain;
    std::vector<int64_t>& failed = mFailedPerChunk;
    failed.assign(size_t(chunks), 0);
    parallelFor(0, chunks, 1, [&](int64_t c0, int64_t c1) {
        for (int64_t ch = c0; ch < c1; ++ch) {
            int64_t fails = 0;
            const int64_t cb = ch * kCellGrain, ce = std::min(cb + kCellGrain, cells);
            for (int64_t c = cb; c < ce; ++c) {
                const int32_t* k = mKeep.data() + 4 * c;
                int64_t out = mOutStart[size_t(c)];
                int negLeft = k[0], posLeft = k[1];
                for (int32_t q = mCellStart[size_t(c)]; q < mCellStart[size_t(c + 1)]; ++q) {
                    const int32_t p = mOrder[size_t(q)];
                    const int8_t sg = mParticles.sign[size_t(p)];
                    int& left = sg < 0 ? negLeft : posLeft;
                    if (left == 0) continue;
                    --left;
                    mNext.position[size_t(out)] = mParticles.position[size_t(p)];
                    mNext.radius[size_t(out)] = mParticles.radius[size_t(p)];
                    mNext.sign[size_t(out)] = sg;
                    ++out;
                }
                const int fresh = k[2] + k[3];
                if (fresh == 0) continue;
                const int ci = int(c % nx), cj = int((c / nx) % ny), ck = int(c / (int64_t(nx) * ny));
                const Vec3 corner(float(ci) - 0.5f, float(cj) - 0.5f, float(ck) - 0.5f);
                for (int m = 0; m < fresh; ++m, ++out) {
                    const int8_t sg = m < k[2] ? -1 : 1;
                    Rng rng(seed, reseedIndex, c, m);
                    Vec3 g = corner + Vec3(rng.uniform(), rng.uniform(), rng.uniform());
                    const float goal = float(sg) * (rMin + rng.uniform() * (seedBand - rMin));
                    float lambda = 1.0f;
                    bool ok = false;
                    float value = 0.0f;
                    for (int it = 0; it < kAttractIterations && !ok; ++it) {
                        Vec3 grad;
                        const float v = phi.sampleGrad(g, &grad) ;
                        const float len = glm::length(grad);
                        if (len < 1e-12f) break;
                        g = glm::clamp(g + (lambda * (goal - v) * invH / len) * grad, lo, hi);
                        value = float(sg) * phi.sample(g);
                        ok = value >= rMin && value <= seedBand;
                        lambda *= 0.5f;
                    }
                    if (ok && sv && sv->sample(g) < 0.0f) ok = false;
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
    int64_t fails = 0, kept = 0, fresh = 0;
    for (const int64_t f : failed) fails += f;
    for (int64_t c = 0; c < cells; ++c) {
        kept += mKeep[size_t(4 * c)] + mKeep[size_t(4 * c + 1)];
        fresh += mKeep[size_t(4 * c + 2)] + mKeep[size_t(4 * c + 3)];
    }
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
        {
            ScopedTimer t1(&st.advectPhi);
            advectPhi(mac, dt);
        }
        const bool pls = mSettings.particles;
        if (pls) {
            {
                ScopedTimer t1(&st.advectParticles);
                advectParticles(mac, solid, dt);
            }
            for (const int32_t c : mEscapedCount) st.escaped += c;
            ScopedTimer t1(&st.correct);
            correct();
        }
        if (solid) {
            ScopedTimer t1(&st.correct);
            extendIntoSolid(*solid);
        }
        {
            ScopedTimer t1(&st.reinit);
            redistance();
        }
        if (pls) {
            {
                ScopedTimer t1(&st.radii);
                findEscaped(true);
            }
            for (const int32_t c : mEscapedCount) st.escapedAfterReinit += c;
            {
                ScopedTimer t1(&st.correct);
                correct();
            }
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
    mStats = st;
}

// ---------------------------------------------------------------------------------------------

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
            for (int64_t r = r0; r < r1; ++r)
                for (int i = 0; i < nx; ++i) {
                    const int64_t c = r * nx + i;
                    float f = std::clamp(0.5f - phi[c] * invH, 0.0f, 1.0f);
                    if (solid) f *= std::clamp(0.5f + mSolid[c] * invH, 0.0f, 1.0f);
                    acc += double(f);
                }
            return acc;
        },
        [](double a, double b) { return a + b; });
    const double h = s.spacing;
    return sum * h * h * h;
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
void LiquidSurface::removeLiquid(const std::function<float(const Vec3&)>& shapePhi,
                                 const Vec3& lo, const Vec3& hi) {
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
    if (version != kVersion) {
        if (error) *error = "liquid surface: checkpoint version " + std::to_string(version) +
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
        phi.size() != size_t(shape.cellCount()) ||
        solid.size() != size_t(solidShape.cellCount()) ||
        (solid.size() && !(solidShape == shape)) || parts.radius.size() != parts.position.size() ||
        parts.sign.size() != parts.position.size()) {
        if (error) *error = "liquid surface: truncated or inconsistent checkpoint";
        return false;
    }
    if (!(sanitized(s).particlesPerCell == s.particlesPerCell)) {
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
