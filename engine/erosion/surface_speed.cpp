#include "erosion/surface_speed.h"

#include <algorithm>
#include <cmath>
#include <cstring>
#include <limits>

#include "core/assert.h"
#include "core/parallel.h"
#include "erosion/trilinear4.h"
#include "grid/bricks.h"
#include "grid/row_bits.h"

namespace corrode {
namespace {

constexpr int64_t kGrain = 2;

// The closest surface point and unit normal of interface cell (i, j, k), local frame. False when
// the gradient vanishes (no normal).
bool surfacePoint(const ScalarGrid& phi, int i, int j, int k, Vec3* point, Vec3* normal) {
    const Vec3i n = phi.size();
    Vec3 g;
    if (i > 0 && j > 0 && k > 0 && i < n.x - 1 && j < n.y - 1 && k < n.z - 1) {
        // gradientAt away from the border: its central differences without the clamps
        const int64_t c = phi.index(i, j, k), sy = n.x, sz = int64_t(n.x) * n.y;
        const float d = 2.0f * phi.spacing();
        g = Vec3((phi[c + 1] - phi[c - 1]) / d, (phi[c + sy] - phi[c - sy]) / d,
                 (phi[c + sz] - phi[c - sz]) / d);
    } else {
        g = gradientAt(phi, i, j, k);
    }
    const float len = glm::length(g);
    if (!(len > 1e-12f)) return false;
    *normal = g / len;
    *point = phi.shape().cellCenter(i, j, k) - phi.at(i, j, k) * *normal;
    return true;
}

inline float trilinear(const ScalarGrid& g, const Vec3& local) { return trilinearScalar(g, local); }

// True when every liquid phi value that a trilinear sample of the liquid grid can read at a
// world point within `reach` of the world box of the brick's cell centres is >= 0 (the corners of
// that box through both frames, a cell of margin): then no cell of the brick is wet at its surface
// point nor one fluid cell out (Liquid::wetVelocity), since trilinear weights in [0, 1] keep
// such values >= 0 in float arithmetic too, and its erosion speed is exactly 0.
bool brickIsDry(const LiquidGrids& g, const Transform& pose, const GridShape& shape, const Vec3i& lo,
                const Vec3i& hi, float reach) {
    const ScalarGrid& phi = *g.liquidPhi;
    const GridShape& fs = phi.shape();
    const Quat toLocal = glm::inverse(g.frame.rotation);
    const Vec3 a = shape.cellCenter(lo.x, lo.y, lo.z), b = shape.cellCenter(hi.x - 1, hi.y - 1, hi.z - 1);
    Vec3 wmin(std::numeric_limits<float>::max()), wmax(-std::numeric_limits<float>::max());
    for (int c = 0; c < 8; ++c) {
        const Vec3 corner((c & 1) ? b.x : a.x, (c & 2) ? b.y : a.y, (c & 4) ? b.z : a.z);
        const Vec3 w = pose.toWorld(corner);
        wmin = glm::min(wmin, w);
        wmax = glm::max(wmax, w);
    }
    wmin -= Vec3(reach);
    wmax += Vec3(reach);
    Vec3 imin(std::numeric_limits<float>::max()), imax(-std::numeric_limits<float>::max());
    for (int c = 0; c < 8; ++c) {
        const Vec3 w((c & 1) ? wmax.x : wmin.x, (c & 2) ? wmax.y : wmin.y, (c & 4) ? wmax.z : wmin.z);
        const Vec3 x = fs.toIndex((toLocal * (w - g.frame.translation)) / g.frame.scale);
        imin = glm::min(imin, x);
        imax = glm::max(imax, x);
    }
    if (!(imin.x == imin.x && imin.y == imin.y && imin.z == imin.z && imax.x == imax.x && imax.y == imax.y &&
          imax.z == imax.z))
        return false;
    const Vec3i n = fs.size;
    auto lower = [](float v, int size) { return int(std::clamp(std::floor(v) - 1.0f, 0.0f, float(size - 1))); };
    auto upper = [](float v, int size) { return int(std::clamp(std::floor(v) + 2.0f, 0.0f, float(size - 1))); };
    const int i0 = lower(imin.x, n.x), i1 = upper(imax.x, n.x);
    const int j0 = lower(imin.y, n.y), j1 = upper(imax.y, n.y);
    const int k0 = lower(imin.z, n.z), k1 = upper(imax.z, n.z);
    for (int k = k0; k <= k1; ++k)
        for (int j = j0; j <= j1; ++j) {
            const float* row = &phi[phi.index(0, j, k)];
            for (int i = i0; i <= i1; ++i)
                if (!(row[i] >= 0.0f)) return false;
        }
    return true;
}

// The liquid, through the callbacks or directly on its grids (LiquidGrids).
struct Liquid {
    const std::function<Vec3(const Vec3&)>* velocityFn = nullptr;
    const std::function<float(const Vec3&)>* phiFn = nullptr;
    const std::function<float(const Vec3&)>* concentrationFn = nullptr;
    const LiquidGrids* grids = nullptr;
    Quat toLocalRotation{1.0f, 0.0f, 0.0f, 0.0f};
    // Lanes: liquid phi (velocity[0] again when there is none, unread), velocity x, y, z.
    Trilinear4 phiVelocity;
    Liquid(const std::function<Vec3(const Vec3&)>* v, const std::function<float(const Vec3&)>* phi,
           const std::function<float(const Vec3&)>* conc, const LiquidGrids* g)
        : velocityFn(v), phiFn(phi), concentrationFn(conc), grids(g) {
        if (grids) toLocalRotation = glm::inverse(grids->frame.rotation);
        if (grids && grids->velocity[0] && grids->velocity[1] && grids->velocity[2]) {
            const ScalarGrid* lanes[4] = {grids->liquidPhi ? grids->liquidPhi : grids->velocity[0],
                                          grids->velocity[0], grids->velocity[1], grids->velocity[2]};
            phiVelocity = Trilinear4(lanes);
        }
    }
    Vec3 local(const Vec3& w) const {
        return (toLocalRotation * (w - grids->frame.translation)) / grids->frame.scale;
    }
    bool hasPhi() const { return grids ? grids->liquidPhi != nullptr : (phiFn && *phiFn); }
    float phi(const Vec3& w) const {
        return grids ? trilinear(*grids->liquidPhi, local(w)) * grids->frame.scale : (*phiFn)(w);
    }
    Vec3 velocity(const Vec3& w) const {
        if (!grids) return (*velocityFn)(w);
        const Vec3 x = local(w);
        const Vec3 v(trilinear(*grids->velocity[0], x), trilinear(*grids->velocity[1], x),
                     trilinear(*grids->velocity[2], x));
        return grids->frame.dirToWorld(v) * grids->frame.scale;
    }
    // Wet at q or p (as wetAt); then *v = velocity(q). One frame change for q with the grids.
    bool wetVelocity(const Vec3& q, const Vec3& p, Vec3* v) const {
        if (!grids) {
            if (hasPhi() && !((*phiFn)(q) < 0.0f) && !((*phiFn)(p) < 0.0f)) return false;
            *v = (*velocityFn)(q);
            return true;
        }
        // (the four samples at q at once: the velocity read even where it is not used)
        const tri4::F4 r = phiVelocity.sample(local(q));
        if (grids->liquidPhi && !(r[0] * grids->frame.scale < 0.0f) && !(phi(p) < 0.0f)) return false;
        const Vec3 u(r[1], r[2], r[3]);
        *v = grids->frame.dirToWorld(u) * grids->frame.scale;
        return true;
    }
    float concentration(const Vec3& w) const {
        return grids ? std::max(0.0f, trilinear(*grids->concentration, local(w))) : (*concentrationFn)(w);
    }
};

bool wetAt(const Liquid& liquid, const Vec3& q, const Vec3& p) {
    return !liquid.hasPhi() || liquid.phi(q) < 0.0f || liquid.phi(p) < 0.0f;
}

void prepare(const LevelSet& ls, SpeedWrite mode, ScalarGrid* speed, SurfaceSpeedScratch* s) {
    if (!(speed->shape() == ls.shape())) speed->reset(ls.shape(), 0.0f);
    if (mode == SpeedWrite::Overwrite || s->sources.size() != size_t(ls.bricks.brickCount()))
        // (an Add call on a scratch that did not make the grid's values: any brick may hold F)
        s->sources.assign(size_t(ls.bricks.brickCount()), mode == SpeedWrite::Overwrite ? 0 : 1);
    s->bricks.clear();
    for (int64_t b = 0; b < ls.bricks.brickCount(); ++b)
        if (ls.bricks.active(b)) s->bricks.push_back(b);
}

// Writes value v of interface cell c (or 0 to a non-interface cell) under `mode`.
inline void store(SpeedWrite mode, int64_t c, float v, ScalarGrid* speed) {
    if (mode == SpeedWrite::Overwrite) (*speed)[c] = v;
    else if (v != 0.0f) (*speed)[c] += v;
}

// The body's rigid motion with its world centre of mass computed once (RigidBody::velocityAt
// recomputes it per call).
struct SolidMotion {
    Vec3 v, w, com;
    explicit SolidMotion(const RigidBody& b)
        : v(b.linearVelocity), w(b.angularVelocity), com(b.worldCom()) {}
    Vec3 at(const Vec3& p) const { return v + glm::cross(w, p - com); }  // eq 6
};

// The shear from the liquid's velocity vq one fluid cell out (wet).
inline SurfaceShear shearWith(const ErosionMaterial& material, const Vec3& p, const Vec3& nw,
                              const SolidMotion& solid, const Vec3& vq, float l) {
    SurfaceShear out;
    out.wet = true;
    const Vec3 rel = vq - solid.at(p);  // eq 6: the surface's own motion
    out.tangential = rel - glm::dot(rel, nw) * nw;
    out.shearRate = glm::length(out.tangential) / l;         // eq 9
    out.shearStress = shearStress(material, out.shearRate);  // eq 7
    return out;
}

SurfaceShear shear(const ErosionMaterial& material, const Vec3& p, const Vec3& nw,
                   const SolidMotion& solid, const Liquid& liquid, float l) {
    const Vec3 q = p + l * nw;  // one fluid cell out along the normal
    Vec3 vq;
    if (!liquid.wetVelocity(q, p, &vq)) return SurfaceShear{};
    return shearWith(material, p, nw, solid, vq, l);
}

// With the liquid's grids, the largest shear stress (eqs 7, 9) the flow can exert anywhere on the
// body: trilinear samples stay within each velocity component's range, so |v_rel| <= |v|max + the
// solid's fastest point (its rigid motion over the level set's box), with a 0.1% margin.
float shearStressBound(const ErosionMaterial& material, const LevelSet& ls, const RigidBody& body,
                       const SolidMotion& solid, const LiquidSampler& liquid) {
    float v2 = 0.0f;
    for (int a = 0; a < 3; ++a) {
        const float m = tri4::maxAbs(liquid.grids->velocity[a]->data());
        v2 += m * m;
    }
    const float scale = body.pose.scale;
    const Vec3 half = 0.5f * ls.shape().extent() * scale;
    const float reach =
        glm::length(body.pose.toWorld(ls.shape().origin + 0.5f * ls.shape().extent()) - solid.com) +
        glm::length(half);
    const float vmax = std::sqrt(v2) * liquid.grids->frame.scale + glm::length(solid.v) +
                       glm::length(solid.w) * reach;
    return 1.001f * shearStress(material, vmax / liquid.cellSize) + 1e-6f;
}

}  // namespace

SurfaceShear shearAtSurface(const ErosionMaterial& material, const Vec3& p, const Vec3& nw,
                            const RigidBody& body, const LiquidSampler& liquid) {
    const Liquid fluid(&liquid.velocity, &liquid.liquidPhi, nullptr, liquid.grids);
    return shear(material, p, nw, SolidMotion(body), fluid, liquid.cellSize);
}

ErosionSpeedStats computeErosionSpeed(const ErosionMaterial& material, const LevelSet& ls,
                                      const RigidBody& body, const LiquidSampler& liquid,
                                      const ScalarGrid* criticalShear, SpeedWrite mode,
                                      ScalarGrid* speed, SurfaceSpeedScratch* scratch) {
    CORRODE_ASSERT(liquid.velocity != nullptr || (liquid.grids && liquid.grids->velocity[0] &&
                                                   liquid.grids->velocity[1] && liquid.grids->velocity[2]),
                   "erosion needs a liquid velocity sampler");
    CORRODE_ASSERT(liquid.cellSize > 0.0f, "LiquidSampler::cellSize must be positive");
    CORRODE_ASSERT(!criticalShear || criticalShear->shape() == ls.shape(),
                   "the critical shear map must be co-located with the level set");
    SurfaceSpeedScratch local;
    SurfaceSpeedScratch& s = scratch ? *scratch : local;
    prepare(ls, mode, speed, &s);
    s.erosion.assign(s.bricks.size(), ErosionSpeedStats{});
    const float h = ls.spacing();
    const float scale = body.pose.scale;
    const SolidMotion solid(body);
    const Liquid fluid(&liquid.velocity, &liquid.liquidPhi, nullptr, liquid.grids);
    // A cell whose tau_c is at or above the largest stress the flow can exert cannot erode (eq 8
    // gives exactly 0): not sampled.
    const float tauBound = liquid.grids && criticalShear ? shearStressBound(material, ls, body, solid, liquid)
                                                         : std::numeric_limits<float>::infinity();
    const ScalarGrid& phi = ls.phi;
    // World distance from a cell centre to its surface point (|phi| < h) and one fluid cell on.
    const float dryReach = 1.001f * (h * scale + liquid.cellSize) + 1e-6f;
    parallelFor(0, int64_t(s.bricks.size()), kGrain, [&](int64_t s0, int64_t s1) {
        for (int64_t slot = s0; slot < s1; ++slot) {
            ErosionSpeedStats& st = s.erosion[size_t(slot)];
            Vec3i lo, hi;
            ls.bricks.cellRange(s.bricks[size_t(slot)], &lo, &hi);
            // A brick the liquid cannot reach: its surface cells are counted, none is wet.
            const bool dry = liquid.grids && liquid.grids->liquidPhi &&
                             brickIsDry(*liquid.grids, body.pose, ls.shape(), lo, hi, dryReach);
            bool source = false;  // a nonzero F stored
            for (int k = lo.z; k < hi.z; ++k)
                for (int j = lo.y; j < hi.y; ++j) {
                    // A row without interface cells only gets its zeros (the same values the
                    // cell loop writes there).
                    const int64_t c0 = phi.index(lo.x, j, k);
                    // The next row's phi and tau_c on their way while this one is done (the
                    // rows are a grid row apart: each its own cache line, missed otherwise).
                    {
                        const int64_t next = j + 1 < hi.y ? phi.index(lo.x, j + 1, k)
                                                          : (k + 1 < hi.z ? phi.index(lo.x, lo.y, k + 1) : c0);
                        __builtin_prefetch(&phi[next]);
                        if (criticalShear) __builtin_prefetch(&(*criticalShear)[next]);
                    }
                    // Bit x: |phi| < h (the interface cells), eight at a time on a whole row.
                    uint32_t iface = 0;
                    if (hi.x - lo.x == kBrickSize) {
                        iface = inBandBits8(&phi[c0], h);
                    } else {
                        for (int x = 0; x < hi.x - lo.x; ++x) iface |= uint32_t(std::abs(phi[c0 + x]) < h) << x;
                    }
                    if (!iface) {
                        if (mode == SpeedWrite::Overwrite)
                            std::fill_n(&(*speed)[c0], size_t(hi.x - lo.x), 0.0f);
                        continue;
                    }
                    for (int i = lo.x; i < hi.x; ++i) {
                        const int64_t c = phi.index(i, j, k);
                        float f = 0.0f;
                        Vec3 xs, n;
                        // (tau_c read only for the interface cells: the others store 0 either way)
                        if (!((iface >> (i - lo.x)) & 1u)) {  // (not |phi| < h)
                        } else if (criticalShear && (*criticalShear)[c] >= tauBound) {
                            ++st.surfaceCells;  // protected: cannot erode
                        } else if (surfacePoint(phi, i, j, k, &xs, &n)) {
                            ++st.surfaceCells;
                            if (dry) {
                                store(mode, c, 0.0f, speed);
                                continue;
                            }
                            const SurfaceShear sh = shear(material, body.pose.toWorld(xs),
                                                          body.pose.dirToWorld(n), solid, fluid,
                                                          liquid.cellSize);
                            if (sh.wet) {
                                ++st.wetCells;
                                st.maxShearRate = std::max(st.maxShearRate, sh.shearRate);
                                st.maxShearStress = std::max(st.maxShearStress, sh.shearStress);
                                const float tauC = criticalShear ? (*criticalShear)[c]
                                                                 : material.criticalShearStress;
                                const float eps = erosionRate(material, sh.shearStress, tauC);
                                if (eps > 0.0f) {  // eq 8; world m/s -> local units
                                    f = eps / scale;
                                    ++st.erodingCells;
                                    st.maxSpeed = std::max(st.maxSpeed, f);
                                    source = true;
                                }
                            }
                        }
                        store(mode, c, f, speed);
                    }
                }
            if (source) s.sources[size_t(s.bricks[size_t(slot)])] = 1;
        }
    });
    ErosionSpeedStats total;
    for (const ErosionSpeedStats& p : s.erosion) {
        total.surfaceCells += p.surfaceCells;
        total.wetCells += p.wetCells;
        total.erodingCells += p.erodingCells;
        total.maxShearRate = std::max(total.maxShearRate, p.maxShearRate);
        total.maxShearStress = std::max(total.maxShearStress, p.maxShearStress);
        total.maxSpeed = std::max(total.maxSpeed, p.maxSpeed);
    }
    return total;
}

DepositionStats computeDepositionSpeed(const SedimentSettings& sediment, const SettlingFluid& fluid,
                                       const Vec3& gravity, float depositDensity,
                                       const LevelSet& ls, const Transform& pose,
                                       const SedimentSampler& sampler, SpeedWrite mode,
                                       ScalarGrid* speed, SurfaceSpeedScratch* scratch) {
    CORRODE_ASSERT(sampler.concentration != nullptr || (sampler.grids && sampler.grids->concentration),
                   "deposition needs a sediment sampler");
    CORRODE_ASSERT(sampler.cellSize > 0.0f, "SedimentSampler::cellSize must be positive");
    CORRODE_ASSERT(depositDensity > 0.0f, "the deposit density must be positive");
    SurfaceSpeedScratch local;
    SurfaceSpeedScratch& s = scratch ? *scratch : local;
    prepare(ls, mode, speed, &s);
    s.deposition.assign(s.bricks.size(), DepositionStats{});
    const float g = glm::length(gravity);
    const float us = g > 0.0f ? stokesSettlingSpeed(sediment, fluid, g) : 0.0f;  // eq 10, f = 1
    const Vec3 up = g > 0.0f ? -gravity / g : Vec3(0.0f, 1.0f, 0.0f);
    const bool settles = us > 0.0f;
    const float h = ls.spacing();
    const float l = sampler.cellSize;
    // F = -flux / (rho_ground s): eq 11 in local units.
    const float toSpeed = 1.0f / (depositDensity * pose.scale);
    const Liquid liq(nullptr, &sampler.liquidPhi, &sampler.concentration, sampler.grids);
    const ScalarGrid& phi = ls.phi;
    parallelFor(0, int64_t(s.bricks.size()), kGrain, [&](int64_t s0, int64_t s1) {
        for (int64_t slot = s0; slot < s1; ++slot) {
            DepositionStats& st = s.deposition[size_t(slot)];
            Vec3i lo, hi;
            ls.bricks.cellRange(s.bricks[size_t(slot)], &lo, &hi);
            bool source = false;  // a nonzero F stored
            for (int k = lo.z; k < hi.z; ++k)
                for (int j = lo.y; j < hi.y; ++j)
                    for (int i = lo.x; i < hi.x; ++i) {
                        const int64_t c = phi.index(i, j, k);
                        float f = 0.0f;
                        Vec3 xs, n;
                        if (std::abs(phi[c]) < h && surfacePoint(phi, i, j, k, &xs, &n)) {
                            ++st.surfaceCells;
                            const Vec3 nw = pose.dirToWorld(n);
                            const float facing = glm::dot(nw, up);
                            const Vec3 p = pose.toWorld(xs);
                            const Vec3 q = p + l * nw;
                            if (settles && facing > 0.0f && wetAt(liq, q, p)) {
                                ++st.wetCells;
                                const float cs = liq.concentration(q);
                                if (cs > 0.0f) {
                                    const float hinder =
                                        hinderedSettling(sediment, sedimentFraction(sediment, cs));
                                    const float flux = cs * us * hinder * facing;  // kg/m^2/s
                                    f = -flux * toSpeed;  // eq 11: grows against gravity
                                    if (f < 0.0f) {
                                        ++st.depositingCells;
                                        st.maxFlux = std::max(st.maxFlux, flux);
                                        st.maxSpeed = std::max(st.maxSpeed, -f);
                                        source = true;
                                    } else {
                                        f = 0.0f;  // never -0
                                    }
                                }
                            }
                        }
                        store(mode, c, f, speed);
                    }
            if (source) s.sources[size_t(s.bricks[size_t(slot)])] = 1;
        }
    });
    DepositionStats total;
    total.settlingSpeed = us;
    for (const DepositionStats& p : s.deposition) {
        total.surfaceCells += p.surfaceCells;
        total.wetCells += p.wetCells;
        total.depositingCells += p.depositingCells;
        total.maxFlux = std::max(total.maxFlux, p.maxFlux);
        total.maxSpeed = std::max(total.maxSpeed, p.maxSpeed);
    }
    return total;
}

}  // namespace corrode

namespace corrode {

namespace {
// The sites of Active brick b (buildSpeedSites' scan of one brick, cells x-fastest), appended;
// the smallest tau_c of them into *minTau (infinity when none or without a map). With `old` (the
// brick's previous sites, [o, oEnd) of *old) and `redo` (per cell of the brick, 1 where the site
// must be found again), a site whose cell is not marked is copied from there instead (its phi
// and its neighbours' are as they were), with its tap when `taps`.
void scanBrickSites(const LevelSet& ls, const ScalarGrid* criticalShear, int64_t b, const SpeedSites* old,
                    size_t o, size_t oEnd, const uint8_t* redo, bool taps, SpeedSites::Next* out, float* minTau,
                    std::vector<int64_t>* tapFrom = nullptr) {
    const ScalarGrid& phi = ls.phi;
    const float h = ls.spacing();
    Vec3i lo, hi;
    ls.bricks.cellRange(b, &lo, &hi);
    float m = std::numeric_limits<float>::infinity();
    for (int k = lo.z; k < hi.z; ++k)
        for (int j = lo.y; j < hi.y; ++j) {
            const int64_t c0 = phi.index(lo.x, j, k);
            uint32_t iface = 0;
            if (hi.x - lo.x == kBrickSize) {
                iface = inBandBits8(&phi[c0], h);
            } else {
                for (int x = 0; x < hi.x - lo.x; ++x) iface |= uint32_t(std::abs(phi[c0 + x]) < h) << x;
            }
            for (; iface; iface &= iface - 1) {
                const int i = lo.x + __builtin_ctz(iface);
                const int64_t c = phi.index(i, j, k);
                // The old site of this cell, if it had one (old sites are in the same cell order).
                while (old && o < oEnd && old->cells[o] < c) ++o;
                const bool hadSite = old && o < oEnd && old->cells[o] == c;
                const int local = (i - lo.x) + kBrickSize * ((j - lo.y) + kBrickSize * (k - lo.z));
                if (old && !redo[local]) {
                    if (!hadSite) continue;  // (no normal before, none now)
                    out->cells.push_back(c);
                    out->points.push_back(old->points[o]);
                    out->normals.push_back(old->normals[o]);
                    if (criticalShear) {
                        out->tauC.push_back(old->tauC[o]);
                        m = std::min(m, old->tauC[o]);
                    }
                    if (taps) {
                        if (tapFrom) tapFrom->push_back(int64_t(o));
                        else out->taps.push_back(old->taps[o]);
                    }
                    ++o;
                    continue;
                }
                Vec3 xs, n;
                if (!surfacePoint(phi, i, j, k, &xs, &n)) continue;
                out->cells.push_back(c);
                out->points.push_back(xs);
                out->normals.push_back(n);
                if (criticalShear) {
                    out->tauC.push_back((*criticalShear)[c]);
                    m = std::min(m, (*criticalShear)[c]);
                }
                if (taps) {
                    if (tapFrom) tapFrom->push_back(-1);
                    else out->taps.emplace_back();
                }
            }
        }
    *minTau = m;
}

// scanBrickSites for a brick that did not change but touches one that did (`old` and `redo` as
// there), the same sites bit for bit in the same order: only the marked cells in the band are
// found again (in cell order); the old sites between them are copied as runs, not a cell at a
// time. (An unmarked cell's phi and its six neighbours' are as they were: its old site, if it had
// one, is its site now, and a cell without one still has none.) updateSpeedSitesSerial keeps the
// per-cell scan: the plain reference.
// With old and redo null: a changed brick's scan (every band cell found again, as scanBrickSites
// without old sites), the sites written in place rather than pushed one array at a time.
void scanTouchedBrickSites(const LevelSet& ls, const ScalarGrid* criticalShear, int64_t b, const SpeedSites* oldSites,
                           size_t o, size_t oEnd, const uint8_t* redo, bool taps, SpeedSites::Next* out,
                           float* minTau, std::vector<int64_t>* tapFrom) {
    constexpr int kCells = kBrickSize * kBrickSize * kBrickSize;
    const ScalarGrid& phi = ls.phi;
    const float h = ls.spacing();
    Vec3i lo, hi;
    ls.bricks.cellRange(b, &lo, &hi);
    const int w = hi.x - lo.x;
    // The marked cells in the band, in cell order.
    int64_t cells[kCells];
    int32_t at3[kCells][3];
    int n = 0;
    for (int k = lo.z; k < hi.z; ++k)
        for (int j = lo.y; j < hi.y; ++j) {
            const int l0 = kBrickSize * ((j - lo.y) + kBrickSize * (k - lo.z));
            uint32_t marked = 0xffu;
            if (redo) {
                uint64_t any;
                std::memcpy(&any, redo + l0, sizeof(any));
                if (!any) continue;
                marked = 0;
                for (int x = 0; x < w; ++x) marked |= uint32_t(redo[l0 + x] != 0) << x;
            }
            const int64_t c0 = phi.index(lo.x, j, k);
            uint32_t iface = 0;
            if (w == kBrickSize) {
                iface = inBandBits8(&phi[c0], h);
            } else {
                for (int x = 0; x < w; ++x) iface |= uint32_t(std::abs(phi[c0 + x]) < h) << x;
            }
            for (uint32_t bits = iface & marked; bits; bits &= bits - 1) {
                const int x = __builtin_ctz(bits);
                cells[n] = c0 + x;
                at3[n][0] = int32_t(lo.x + x);
                at3[n][1] = int32_t(j);
                at3[n][2] = int32_t(k);
                ++n;
            }
        }
    const size_t base = out->cells.size(), room = (oEnd - o) + size_t(n);
    out->cells.resize(base + room);
    out->points.resize(base + room);
    out->normals.resize(base + room);
    if (criticalShear) out->tauC.resize(base + room);
    int64_t* oc = out->cells.data() + base;
    Vec3* op = out->points.data() + base;
    Vec3* on = out->normals.data() + base;
    float* ot = criticalShear ? out->tauC.data() + base : nullptr;
    size_t put = 0;
    float m = std::numeric_limits<float>::infinity();
    auto copyRun = [&](size_t a, size_t e) {
        if (e <= a) return;
        const SpeedSites& old = *oldSites;
        std::copy(old.cells.begin() + a, old.cells.begin() + e, oc + put);
        std::copy(old.points.begin() + a, old.points.begin() + e, op + put);
        std::copy(old.normals.begin() + a, old.normals.begin() + e, on + put);
        if (criticalShear) {
            std::copy(old.tauC.begin() + a, old.tauC.begin() + e, ot + put);
            for (size_t q = a; q < e; ++q) m = std::min(m, old.tauC[q]);
        }
        if (taps)
            for (size_t q = a; q < e; ++q) {
                if (tapFrom) tapFrom->push_back(int64_t(q));
                else out->taps.push_back(old.taps[q]);
            }
        put += e - a;
    };
    const Vec3i size = phi.size();
    const int64_t sy = size.x, sz = int64_t(size.x) * size.y;
    const float d = 2.0f * phi.spacing();
    const GridShape& shape = phi.shape();
    size_t run = o;  // the old sites [run, o) are copied before the next site found again
    for (int r = 0; r < n; ++r) {
        const int64_t c = cells[r];
        if (oldSites) {
            while (o < oEnd && oldSites->cells[o] < c) ++o;
            copyRun(run, o);
            if (o < oEnd && oldSites->cells[o] == c) ++o;  // (found again below, or gone)
            run = o;
        }
        const int i = at3[r][0], j = at3[r][1], k = at3[r][2];
        Vec3 xs, nn;
        if (i > 0 && j > 0 && k > 0 && i < size.x - 1 && j < size.y - 1 && k < size.z - 1) {
            // surfacePoint away from the border, its arithmetic as it is there
            const Vec3 g((phi[c + 1] - phi[c - 1]) / d, (phi[c + sy] - phi[c - sy]) / d,
                         (phi[c + sz] - phi[c - sz]) / d);
            const float len = glm::length(g);
            if (!(len > 1e-12f)) continue;
            nn = g / len;
            xs = shape.cellCenter(i, j, k) - phi[c] * nn;
        } else if (!surfacePoint(phi, i, j, k, &xs, &nn)) {
            continue;
        }
        oc[put] = c;
        op[put] = xs;
        on[put] = nn;
        if (criticalShear) {
            ot[put] = (*criticalShear)[c];
            m = std::min(m, (*criticalShear)[c]);
        }
        if (taps) {
            if (tapFrom) tapFrom->push_back(-1);
            else out->taps.emplace_back();
        }
        ++put;
    }
    if (oldSites) copyRun(run, oEnd);
    out->cells.resize(base + put);
    out->points.resize(base + put);
    out->normals.resize(base + put);
    if (criticalShear) out->tauC.resize(base + put);
    *minTau = m;
}

void recordBuiltActive(const LevelSet& ls, SpeedSites* s) {
    const int64_t n = ls.bricks.brickCount();
    s->builtActive.resize(size_t(n));
    for (int64_t b = 0; b < n; ++b) s->builtActive[size_t(b)] = ls.bricks.active(b) ? 1 : 0;
    s->changed.assign(size_t(n), 0);
}
}  // namespace

void buildSpeedSites(const LevelSet& ls, const ScalarGrid* criticalShear, float uniformTauC, SpeedSites* out) {
    (void)uniformTauC;  // (read per sample: the material may change between samples)
    CORRODE_ASSERT(!criticalShear || criticalShear->shape() == ls.shape(),
                   "the critical shear map must be co-located with the level set");
    SpeedSites& s = *out;
    s.valid = true;
    s.shape = ls.shape();
    s.mapped = criticalShear != nullptr;
    SpeedSites::Next& x = s.next;
    x.cells.clear();
    x.points.clear();
    x.normals.clear();
    x.tauC.clear();
    s.bricks.clear();
    s.begin.clear();
    s.brickTauC.clear();
    s.tapped.clear();  // (the taps are found again for the new sites)
    // Serial, in brick order: a scan of the Active bricks' rows.
    for (int64_t b = 0; b < ls.bricks.brickCount(); ++b) {
        if (!ls.bricks.active(b)) continue;
        const size_t first = x.cells.size();
        float minTau;
        scanBrickSites(ls, criticalShear, b, nullptr, 0, 0, nullptr, false, &x, &minTau);
        if (x.cells.size() == first) continue;
        s.bricks.push_back(b);
        s.begin.push_back(int64_t(first));
        s.brickTauC.push_back(minTau);
    }
    s.begin.push_back(int64_t(x.cells.size()));
    s.cells.swap(x.cells);
    s.points.swap(x.points);
    s.normals.swap(x.normals);
    s.tauC.swap(x.tauC);
    recordBuiltActive(ls, &s);
}

void noteSpeedSitesChanged(const BrickMask& mask, SpeedSites* s) {
    if (!s->valid || s->changed.size() != size_t(mask.brickCount())) return;
    for (int64_t b = 0; b < mask.brickCount(); ++b)
        if (mask.dirty(b)) s->changed[size_t(b)] = 1;
}

namespace {

// Room for n elements written once (value-initialised, then the size restored): its pages mapped.
template <class T>
void touchRoom(size_t n, std::vector<T>* v) {
    const size_t size = v->size();
    if (n <= size) return;
    v->resize(n);
    v->resize(size);
}

// For an unchanged brick b: redo marks its cells on a face shared with a changed brick (their
// six-neighbour stencils reach into it, so their sites are found again); true when any face was.
bool markCellsNextToChangedBricks(const BrickMask& mask, const std::vector<uint8_t>& changed, int64_t b,
                                  uint8_t* redo) {
    const Vec3i nbr = mask.bricks(), bc = mask.brickCoord(b);
    bool touched = false;
    std::memset(redo, 0, size_t(kBrickSize * kBrickSize * kBrickSize));
    for (int a = 0; a < 3; ++a)
        for (int side = -1; side <= 1; side += 2) {
            Vec3i q = bc;
            q[a] += side;
            if (q[a] < 0 || q[a] >= nbr[a]) continue;
            if (!changed[size_t(mask.brickIndex(q.x, q.y, q.z))]) continue;
            touched = true;
            const int layer = side < 0 ? 0 : kBrickSize - 1;
            for (int u = 0; u < kBrickSize; ++u)
                for (int v = 0; v < kBrickSize; ++v) {
                    Vec3i l;
                    l[a] = layer;
                    l[(a + 1) % 3] = u;
                    l[(a + 2) % 3] = v;
                    redo[l.x + kBrickSize * (l.y + kBrickSize * l.z)] = 1;
                }
        }
    return touched;
}

}  // namespace

namespace {
// Bricks of the grid per part of updateSpeedSites (a fixed cut: the result does not depend on it
// nor on the thread count).
constexpr int64_t kSpeedSitePartBricks = 64;
}  // namespace

void reserveSpeedSites(float slack, SpeedSites* out) {
    SpeedSites& s = *out;
    const size_t n = size_t(double(slack) * double(s.cells.size())) + 64;
    const size_t nb = size_t(double(slack) * double(s.bricks.size())) + 8;
    const bool mapped = !s.tauC.empty(), brickMapped = !s.brickTauC.empty();
    // The sites' own arrays and the update's second set (SpeedSites::Next: the same names).
    auto touchAll = [&](auto& a) {
        touchRoom(n, &a.cells);
        touchRoom(n, &a.points);
        touchRoom(n, &a.normals);
        if (mapped) touchRoom(n, &a.tauC);
        touchRoom(nb, &a.bricks);
        touchRoom(nb + 1, &a.begin);
        if (brickMapped) touchRoom(nb, &a.brickTauC);
        if (s.keepTaps) touchRoom(n, &a.taps);  // (no room for taps a body never keeps)
    };
    touchAll(s);
    touchAll(s.next);
    touchRoom(nb, &s.next.tapped);
    // updateSpeedSites' parts: each scans at most its bricks' sites (as many as now, with the
    // slack) into its own arrays.
    const int64_t gridBricks = int64_t(s.changed.size());
    const int64_t parts = (gridBricks + kSpeedSitePartBricks - 1) / kSpeedSitePartBricks;
    if (s.parts.size() < size_t(parts)) s.parts.resize(size_t(parts));
    size_t slot = 0;
    for (int64_t p = 0; p < parts; ++p) {
        const int64_t b1 = std::min(gridBricks, (p + 1) * kSpeedSitePartBricks);
        size_t sites = 0;
        for (; slot < s.bricks.size() && s.bricks[slot] < b1; ++slot)
            sites += size_t(s.begin[slot + 1] - s.begin[slot]);
        const size_t room = size_t(double(slack) * double(sites)) + 16;
        SpeedSites::Part& part = s.parts[size_t(p)];
        touchRoom(room, &part.x.cells);
        touchRoom(room, &part.x.points);
        touchRoom(room, &part.x.normals);
        if (mapped) touchRoom(room, &part.x.tauC);
        if (s.keepTaps) touchRoom(room, &part.tapFrom);
        touchRoom(size_t(kSpeedSitePartBricks), &part.pieces);
    }
}

namespace {

// The update's new arrays (SpeedSites::next, filled) become the sites; the old ones are kept in
// `next` for the update after (their capacity), the taps only where `taps` (else none is kept).
void adoptNextSites(const LevelSet& ls, bool taps, SpeedSites* out) {
    SpeedSites& s = *out;
    SpeedSites::Next& x = s.next;
    s.cells.swap(x.cells);
    s.points.swap(x.points);
    s.normals.swap(x.normals);
    s.tauC.swap(x.tauC);
    s.bricks.swap(x.bricks);
    s.begin.swap(x.begin);
    s.brickTauC.swap(x.brickTauC);
    if (taps) {
        s.taps.swap(x.taps);
        s.tapped.swap(x.tapped);
    } else {
        s.tapped.clear();
    }
    recordBuiltActive(ls, &s);
}

// The update's common start: sites that do not fit the level set (or were never built) are built
// anew; false when that was done or nothing changed, else the bricks whose flag changed are marked
// changed (scanned anew) and the update goes on.
bool beginSiteUpdate(const LevelSet& ls, const ScalarGrid* criticalShear, SpeedSites* out) {
    SpeedSites& s = *out;
    const BrickMask& mask = ls.bricks;
    const int64_t nb = mask.brickCount();
    if (!s.valid || !(s.shape == ls.shape()) || s.mapped != (criticalShear != nullptr) ||
        s.changed.size() != size_t(nb) || s.builtActive.size() != size_t(nb)) {
        buildSpeedSites(ls, criticalShear, 0.0f, out);
        return false;
    }
    bool any = false;
    for (int64_t b = 0; b < nb && !any; ++b)
        any = s.changed[size_t(b)] || s.builtActive[size_t(b)] != (mask.active(b) ? 1 : 0);
    if (!any) return false;
    for (int64_t b = 0; b < nb; ++b)
        if (s.builtActive[size_t(b)] != (mask.active(b) ? 1 : 0)) s.changed[size_t(b)] = 1;
    return true;
}

}  // namespace

void updateSpeedSitesSerial(const LevelSet& ls, const ScalarGrid* criticalShear, SpeedSites* out) {
    if (!beginSiteUpdate(ls, criticalShear, out)) return;
    SpeedSites& s = *out;
    const BrickMask& mask = ls.bricks;
    const int64_t nb = mask.brickCount();
    SpeedSites::Next& x = s.next;
    const bool taps = s.taps.size() == s.cells.size() && s.tapped.size() == s.bricks.size();
    x.cells.clear();
    x.points.clear();
    x.normals.clear();
    x.tauC.clear();
    x.bricks.clear();
    x.begin.clear();
    x.brickTauC.clear();
    x.taps.clear();
    x.tapped.clear();
    uint8_t redo[kBrickSize * kBrickSize * kBrickSize];
    size_t old = 0;  // the old slot of the next brick with sites
    for (int64_t b = 0; b < nb; ++b) {
        while (old < s.bricks.size() && s.bricks[old] < b) ++old;
        if (!mask.active(b)) continue;
        const bool hadSites = old < s.bricks.size() && s.bricks[old] == b;
        const size_t first = x.cells.size();
        float minTau = std::numeric_limits<float>::infinity();
        uint8_t tapped = 0;
        if (s.changed[size_t(b)]) {
            scanBrickSites(ls, criticalShear, b, nullptr, 0, 0, nullptr, taps, &x, &minTau);
        } else {
            // The cells whose six neighbours reach into a changed brick: found again.
            const bool touched = markCellsNextToChangedBricks(mask, s.changed, b, redo);
            if (!touched && hadSites) {
                const size_t a0 = size_t(s.begin[old]), e0 = size_t(s.begin[old + 1]);
                x.cells.insert(x.cells.end(), s.cells.begin() + a0, s.cells.begin() + e0);
                x.points.insert(x.points.end(), s.points.begin() + a0, s.points.begin() + e0);
                x.normals.insert(x.normals.end(), s.normals.begin() + a0, s.normals.begin() + e0);
                if (s.mapped) x.tauC.insert(x.tauC.end(), s.tauC.begin() + a0, s.tauC.begin() + e0);
                if (taps) x.taps.insert(x.taps.end(), s.taps.begin() + a0, s.taps.begin() + e0);
                minTau = s.brickTauC[old];
                tapped = taps ? s.tapped[old] : 0;
            } else if (touched) {
                const size_t a0 = hadSites ? size_t(s.begin[old]) : 0, e0 = hadSites ? size_t(s.begin[old + 1]) : 0;
                scanBrickSites(ls, criticalShear, b, &s, a0, e0, redo, taps, &x, &minTau);
                // (the copied taps are kept, the new sites' are found: the brick's taps again)
            }
            // (an untouched brick without sites has none now: its phi is as it was)
        }
        if (x.cells.size() == first) continue;
        x.bricks.push_back(b);
        x.begin.push_back(int64_t(first));
        x.brickTauC.push_back(minTau);
        if (taps) x.tapped.push_back(tapped);
    }
    x.begin.push_back(int64_t(x.cells.size()));
    adoptNextSites(ls, taps, &s);
}


// updateSpeedSitesSerial's loop cut into parts of the grid's bricks, found in parallel: each part
// scans its changed and touched bricks into its own arrays (Part::x; of the taps only where each
// comes from, Part::tapFrom, the taps themselves copied once, into place) and notes, per brick with
// sites, where they are (Piece: its scan, or the old arrays for a brick copied as it was); then
// the prefix over the parts places each brick's sites, and the parts copy them into the new
// arrays in parallel (each site copied once, as in the serial loop). The same arrays bit for bit.
void updateSpeedSites(const LevelSet& ls, const ScalarGrid* criticalShear, SpeedSites* out) {
    if (!beginSiteUpdate(ls, criticalShear, out)) return;
    SpeedSites& s = *out;
    const BrickMask& mask = ls.bricks;
    const int64_t nb = mask.brickCount();
    const bool taps = s.taps.size() == s.cells.size() && s.tapped.size() == s.bricks.size();
    const bool mapped = s.mapped;
    const int64_t parts = (nb + kSpeedSitePartBricks - 1) / kSpeedSitePartBricks;
    if (s.parts.size() < size_t(parts)) s.parts.resize(size_t(parts));
    parallelFor(0, parts, 1, [&](int64_t p0, int64_t p1) {
        uint8_t redo[kBrickSize * kBrickSize * kBrickSize];
        for (int64_t p = p0; p < p1; ++p) {
            SpeedSites::Part& part = s.parts[size_t(p)];
            SpeedSites::Next& x = part.x;
            x.cells.clear();
            x.points.clear();
            x.normals.clear();
            x.tauC.clear();
            part.tapFrom.clear();
            part.pieces.clear();
            const int64_t b0 = p * kSpeedSitePartBricks, b1 = std::min(nb, b0 + kSpeedSitePartBricks);
            size_t old = size_t(std::lower_bound(s.bricks.begin(), s.bricks.end(), b0) - s.bricks.begin());
            for (int64_t b = b0; b < b1; ++b) {
                while (old < s.bricks.size() && s.bricks[old] < b) ++old;
                if (!mask.active(b)) continue;
                const bool hadSites = old < s.bricks.size() && s.bricks[old] == b;
                const size_t first = x.cells.size();
                float minTau = std::numeric_limits<float>::infinity();
                if (s.changed[size_t(b)]) {
                    scanTouchedBrickSites(ls, criticalShear, b, nullptr, 0, 0, nullptr, taps, &x, &minTau, &part.tapFrom);
                } else {
                    const bool touched = markCellsNextToChangedBricks(mask, s.changed, b, redo);
                    if (!touched && hadSites) {
                        SpeedSites::Piece pc;
                        pc.brick = b;
                        pc.src = size_t(s.begin[old]);
                        pc.count = size_t(s.begin[old + 1]) - pc.src;
                        pc.minTau = s.brickTauC[old];
                        pc.tapped = taps ? s.tapped[old] : 0;
                        pc.fromOld = 1;
                        if (pc.count > 0) part.pieces.push_back(pc);
                        continue;
                    }
                    if (touched) {
                        const size_t a0 = hadSites ? size_t(s.begin[old]) : 0,
                                     e0 = hadSites ? size_t(s.begin[old + 1]) : 0;
                        scanTouchedBrickSites(ls, criticalShear, b, &s, a0, e0, redo, taps, &x, &minTau, &part.tapFrom);
                    }
                }
                if (x.cells.size() == first) continue;
                SpeedSites::Piece pc;
                pc.brick = b;
                pc.src = first;
                pc.count = x.cells.size() - first;
                pc.minTau = minTau;
                pc.tapped = 0;
                pc.fromOld = 0;
                part.pieces.push_back(pc);
            }
        }
    });
    size_t total = 0, bricks = 0;
    for (int64_t p = 0; p < parts; ++p) {
        SpeedSites::Part& part = s.parts[size_t(p)];
        part.siteBase = total;
        part.brickBase = bricks;
        for (const SpeedSites::Piece& pc : part.pieces) total += pc.count;
        bricks += part.pieces.size();
    }
    // (x holds the arrays of two updates ago: resize constructs only what it lacks; every
    // element is written below)
    SpeedSites::Next& x = s.next;
    x.cells.resize(total);
    x.points.resize(total);
    x.normals.resize(total);
    x.tauC.resize(mapped ? total : 0);
    x.bricks.resize(bricks);
    x.begin.resize(bricks + 1);
    x.brickTauC.resize(bricks);
    x.taps.resize(taps ? total : 0);
    x.tapped.resize(taps ? bricks : 0);
    parallelFor(0, parts, 1, [&](int64_t p0, int64_t p1) {
        for (int64_t p = p0; p < p1; ++p) {
            const SpeedSites::Part& part = s.parts[size_t(p)];
            size_t at = part.siteBase, slot = part.brickBase;
            for (const SpeedSites::Piece& pc : part.pieces) {
                x.bricks[slot] = pc.brick;
                x.begin[slot] = int64_t(at);
                x.brickTauC[slot] = pc.minTau;
                if (taps) x.tapped[slot] = pc.tapped;
                ++slot;
                const size_t a0 = pc.src, e0 = pc.src + pc.count;
                if (pc.fromOld) {
                    std::copy(s.cells.begin() + a0, s.cells.begin() + e0, x.cells.begin() + at);
                    std::copy(s.points.begin() + a0, s.points.begin() + e0, x.points.begin() + at);
                    std::copy(s.normals.begin() + a0, s.normals.begin() + e0, x.normals.begin() + at);
                    if (mapped) std::copy(s.tauC.begin() + a0, s.tauC.begin() + e0, x.tauC.begin() + at);
                    if (taps) std::copy(s.taps.begin() + a0, s.taps.begin() + e0, x.taps.begin() + at);
                } else {
                    const SpeedSites::Next& y = part.x;
                    std::copy(y.cells.begin() + a0, y.cells.begin() + e0, x.cells.begin() + at);
                    std::copy(y.points.begin() + a0, y.points.begin() + e0, x.points.begin() + at);
                    std::copy(y.normals.begin() + a0, y.normals.begin() + e0, x.normals.begin() + at);
                    if (mapped) std::copy(y.tauC.begin() + a0, y.tauC.begin() + e0, x.tauC.begin() + at);
                    // (a scanned brick's tapped flag is 0: the next sample finds all its taps
                    // before it reads one, so a new site's tap is left as it is; the serial loop
                    // gives it Tap{}, never read)
                    if (taps)
                        for (size_t q = a0; q < e0; ++q) {
                            const int64_t from = part.tapFrom[q];
                            if (from >= 0) x.taps[at + (q - a0)] = s.taps[size_t(from)];
                        }
                }
                at += pc.count;
            }
        }
    });
    x.begin[bricks] = int64_t(total);
    adoptNextSites(ls, taps, &s);
}

float sampleSurfaceSpeeds(SpeedSites* sitesOut, const LevelSet& ls, const RigidBody& body,
                          const ErosionMaterial* erosion, const LiquidSampler& liquid,
                          const DepositionSampling* deposition, bool first, std::vector<float>* sum) {
    SpeedSites& sites = *sitesOut;
    CORRODE_ASSERT(sites.valid && sites.shape == ls.shape(), "the speed sites must be built for the level set");
    CORRODE_ASSERT(!erosion || liquid.velocity != nullptr ||
                       (liquid.grids && liquid.grids->velocity[0] && liquid.grids->velocity[1] &&
                        liquid.grids->velocity[2]),
                   "erosion needs a liquid velocity sampler");
    CORRODE_ASSERT(!deposition || (deposition->sampler && deposition->sediment &&
                                   (deposition->sampler->concentration != nullptr ||
                                    (deposition->sampler->grids && deposition->sampler->grids->concentration))),
                   "deposition needs a sediment sampler");
    sum->resize(sites.cells.size(), 0.0f);
    float* out = sum->data();
    const float h = ls.spacing();
    const float scale = body.pose.scale;
    const Transform& pose = body.pose;
    const SolidMotion solid(body);
    const Liquid fluid(&liquid.velocity, &liquid.liquidPhi, nullptr, liquid.grids);
    // computeErosionSpeed's cut-offs: the largest stress the flow can exert (with the grids and a
    // map), and the dry bricks.
    const float tauBound = erosion && liquid.grids && sites.mapped
                               ? shearStressBound(*erosion, ls, body, solid, liquid)
                               : std::numeric_limits<float>::infinity();
    const float dryReach = erosion ? 1.001f * (h * scale + liquid.cellSize) + 1e-6f : 0.0f;
    // Deposition's constants (computeDepositionSpeed).
    float us = 0.0f, toSpeed = 0.0f, l = 0.0f;
    Vec3 up(0.0f, 1.0f, 0.0f);
    std::function<float(const Vec3&)> noPhi;
    const SedimentSampler* ss = deposition ? deposition->sampler : nullptr;
    const Liquid liq(nullptr, ss ? &ss->liquidPhi : &noPhi, ss ? &ss->concentration : nullptr,
                     ss ? ss->grids : nullptr);
    if (deposition) {
        const float g = glm::length(deposition->gravity);
        us = g > 0.0f ? stokesSettlingSpeed(*deposition->sediment, deposition->fluid, g) : 0.0f;
        up = g > 0.0f ? -deposition->gravity / g : Vec3(0.0f, 1.0f, 0.0f);
        toSpeed = 1.0f / (deposition->depositDensity * pose.scale);
        l = ss->cellSize;
    }
    const bool settles = deposition && us > 0.0f;
    const int64_t nb = int64_t(sites.bricks.size());
    // A static body's taps (SpeedSites::Tap): kept while nothing they depend on changed.
    // (Only the erosion-only path below reads them: a body that also settles (the shore's) keeps
    // none, so that updateSpeedSites copies no 176-byte tap per site it does not read; nor does
    // one whose sites keep no taps (keepTaps: the castle's every sample follows a move).)
    const bool tapping = sites.keepTaps && erosion && !settles && !body.dynamic && liquid.grids && liquid.grids->velocity[0] &&
                         liquid.grids->velocity[1] && liquid.grids->velocity[2];
    if (!tapping && !sites.taps.empty()) {
        // (capacity kept: no page faults when they come back; found again then, the same bits)
        sites.taps.clear();
        sites.tapped.clear();
    }
    // Deposition reads the liquid the erosion read (the World's samplers: the same grids and
    // fluid cell): where erosion sampled a site, its wetness (liquid phi at q or at p < 0, the
    // same trilinear values: Trilinear4's lane 0 is trilinearScalar bit for bit) is the one
    // deposition's wetAt would find, and a brick the liquid cannot reach (brickIsDry, with the
    // same reach) is dry for both.
    const bool sameLiquid = erosion && settles && ss->grids && ss->grids == liquid.grids &&
                            std::memcmp(&l, &liquid.cellSize, sizeof(float)) == 0;
    if (tapping) {
        const ScalarGrid* lanes[4] = {liquid.grids->liquidPhi ? liquid.grids->liquidPhi : liquid.grids->velocity[0],
                                      liquid.grids->velocity[0], liquid.grids->velocity[1],
                                      liquid.grids->velocity[2]};
        auto same = [](const Transform& a, const Transform& b) {
            return std::memcmp(&a.translation, &b.translation, sizeof(Vec3)) == 0 &&
                   std::memcmp(&a.rotation, &b.rotation, sizeof(Quat)) == 0 &&
                   std::memcmp(&a.scale, &b.scale, sizeof(float)) == 0;
        };
        bool keep = sites.taps.size() == sites.cells.size() && sites.tapped.size() == size_t(nb) &&
                    same(sites.tapPose, pose) && same(sites.tapFrame, liquid.grids->frame) &&
                    std::memcmp(&sites.tapCell, &liquid.cellSize, sizeof(float)) == 0;
        for (int g = 0; g < 4 && keep; ++g) keep = sites.tapShapes[g] == lanes[g]->shape();
        if (!keep) {
            sites.taps.resize(sites.cells.size());
            sites.tapped.assign(size_t(nb), 0);
            sites.tapPose = pose;
            sites.tapFrame = liquid.grids->frame;
            sites.tapCell = liquid.cellSize;
            for (int g = 0; g < 4; ++g) sites.tapShapes[g] = lanes[g]->shape();
        }
    }
    std::vector<float> maxima(size_t(nb), 0.0f);
    parallelFor(0, nb, kGrain, [&](int64_t s0, int64_t s1) {
        for (int64_t slot = s0; slot < s1; ++slot) {
            const int64_t a = sites.begin[size_t(slot)], e = sites.begin[size_t(slot) + 1];
            bool erodes = erosion != nullptr;
            if (erodes && sites.mapped && sites.brickTauC[size_t(slot)] >= tauBound) erodes = false;
            bool depositsHere = settles;
            if ((erodes || sameLiquid) && liquid.grids && liquid.grids->liquidPhi) {
                Vec3i lo, hi;
                ls.bricks.cellRange(sites.bricks[size_t(slot)], &lo, &hi);
                if (brickIsDry(*liquid.grids, pose, ls.shape(), lo, hi, dryReach)) {
                    erodes = false;
                    if (sameLiquid) depositsHere = false;  // (no site wet at p nor at q)
                }
            }
            if (!erodes && !depositsHere) {
                if (first) std::fill(out + a, out + e, 0.0f);
                continue;
            }
            float largest = 0.0f;
            if (erodes && tapping && !settles) {
                // The static body's sites through their taps: the same F bit for bit (the same
                // points, samples and arithmetic as shear()).
                SpeedSites::Tap* taps = sites.taps.data();
                if (!sites.tapped[size_t(slot)]) {
                    for (int64_t s = a; s < e; ++s) {
                        SpeedSites::Tap& t = taps[s];
                        t.p = pose.toWorld(sites.points[size_t(s)]);
                        t.nw = pose.dirToWorld(sites.normals[size_t(s)]);
                        t.q = fluid.phiVelocity.tap(fluid.local(t.p + liquid.cellSize * t.nw));
                    }
                    sites.tapped[size_t(slot)] = 1;
                }
                const LiquidGrids& g = *liquid.grids;
                for (int64_t s = a; s < e; ++s) {
                    const SpeedSites::Tap& t = taps[s];
                    float f = 0.0f;
                    const float tauC = sites.mapped ? sites.tauC[size_t(s)] : erosion->criticalShearStress;
                    if (!(sites.mapped && tauC >= tauBound)) {
                        const tri4::F4 r = fluid.phiVelocity.gather(t.q);
                        if (!g.liquidPhi || r[0] * g.frame.scale < 0.0f || fluid.phi(t.p) < 0.0f) {
                            const Vec3 vq = g.frame.dirToWorld(Vec3(r[1], r[2], r[3])) * g.frame.scale;
                            const SurfaceShear sh = shearWith(*erosion, t.p, t.nw, solid, vq, liquid.cellSize);
                            const float eps = erosionRate(*erosion, sh.shearStress, tauC);
                            if (eps > 0.0f) f = eps / scale;  // eq 8; world m/s -> local units
                        }
                    }
                    largest = std::max(largest, f);
                    out[s] = first ? f : out[s] + f;
                }
                maxima[size_t(slot)] = largest;
                continue;
            }
            for (int64_t s = a; s < e; ++s) {
                const Vec3& xs = sites.points[size_t(s)];
                const Vec3& n = sites.normals[size_t(s)];
                float f = 0.0f;
                const Vec3 p = pose.toWorld(xs);
                const Vec3 nw = pose.dirToWorld(n);
                int wetSeen = -1;  // erosion's wetness of this site (sameLiquid), -1 unsampled
                if (erodes) {
                    const float tauC = sites.mapped ? sites.tauC[size_t(s)] : erosion->criticalShearStress;
                    if (!(sites.mapped && tauC >= tauBound)) {
                        const SurfaceShear sh = shear(*erosion, p, nw, solid, fluid, liquid.cellSize);
                        wetSeen = sh.wet ? 1 : 0;
                        if (sh.wet) {
                            const float eps = erosionRate(*erosion, sh.shearStress, tauC);
                            if (eps > 0.0f) f = eps / scale;  // eq 8; world m/s -> local units
                        }
                    }
                }
                if (depositsHere) {
                    const float facing = glm::dot(nw, up);
                    const Vec3 q = p + l * nw;
                    if (facing > 0.0f && (sameLiquid && wetSeen >= 0 ? wetSeen == 1 : wetAt(liq, q, p))) {
                        const float cs = liq.concentration(q);
                        if (cs > 0.0f) {
                            const SedimentSettings& sed = *deposition->sediment;
                            const float hinder = hinderedSettling(sed, sedimentFraction(sed, cs));
                            const float flux = cs * us * hinder * facing;  // kg/m^2/s
                            const float fd = -flux * toSpeed;              // eq 11
                            if (fd < 0.0f) f += fd;  // (as computeDepositionSpeed's Add)
                        }
                    }
                }
                largest = std::max(largest, std::abs(f));
                out[s] = first ? f : out[s] + f;
            }
            maxima[size_t(slot)] = largest;
        }
    });
    float m = 0.0f;
    for (float v : maxima) m = std::max(m, v);
    return m;
}

void writeSummedSpeed(const LevelSet& ls, const SpeedSites& sites, const std::vector<float>& sum, int samples,
                      ScalarGrid* speed, SurfaceSpeedScratch* scratch) {
    CORRODE_ASSERT(samples >= 1 && sum.size() == sites.cells.size(), "writeSummedSpeed: no samples");
    if (!(speed->shape() == ls.shape())) speed->reset(ls.shape(), 0.0f);
    SurfaceSpeedScratch& s = *scratch;
    s.sources.assign(size_t(ls.bricks.brickCount()), 0);
    s.bricks.clear();
    for (int64_t b = 0; b < ls.bricks.brickCount(); ++b)
        if (ls.bricks.active(b)) s.bricks.push_back(b);
    const float count = float(samples);
    // Every cell of the Active bricks 0, then the sites' F (bricks with sites are Active).
    parallelFor(0, int64_t(s.bricks.size()), 8, [&](int64_t s0, int64_t s1) {
        for (int64_t slot = s0; slot < s1; ++slot) {
            Vec3i lo, hi;
            ls.bricks.cellRange(s.bricks[size_t(slot)], &lo, &hi);
            for (int k = lo.z; k < hi.z; ++k)
                for (int j = lo.y; j < hi.y; ++j)
                    std::fill_n(&(*speed)[speed->index(lo.x, j, k)], size_t(hi.x - lo.x), 0.0f);
        }
    });
    parallelFor(0, int64_t(sites.bricks.size()), 8, [&](int64_t s0, int64_t s1) {
        for (int64_t slot = s0; slot < s1; ++slot) {
            bool source = false;
            for (int64_t i = sites.begin[size_t(slot)]; i < sites.begin[size_t(slot) + 1]; ++i) {
                const float f = sum[size_t(i)] / count;  // (x / 1 is x: one sample gives F bitwise)
                (*speed)[sites.cells[size_t(i)]] = f;
                source |= f != 0.0f;
            }
            if (source) s.sources[size_t(sites.bricks[size_t(slot)])] = 1;
        }
    });
}

}  // namespace corrode
