#include "erosion/surface_move.h"

#include <algorithm>
#include <cmath>
#include <cstring>
#include <optional>

#include "body/measures.h"
#include "chem/chemistry.h"
#include "core/assert.h"
#include "core/parallel.h"
#include "grid/row_bits.h"

namespace corrode {
namespace {

constexpr int64_t kGrain = 2;

// Bit x set when f[x] != 0.0f (a float compare: -0 is 0, NaN is not), for the 8 cells from f.
inline uint32_t nonZeroBits8(const float* f) {
#if CORRODE_ROW_BITS_SSE2
    const __m128 zero = _mm_setzero_ps();
    return uint32_t(_mm_movemask_ps(_mm_cmpneq_ps(_mm_loadu_ps(f), zero))) |
           (uint32_t(_mm_movemask_ps(_mm_cmpneq_ps(_mm_loadu_ps(f + 4), zero))) << 4);
#else
    uint32_t b = 0;
    for (int x = 0; x < kBrickSize; ++x) b |= uint32_t(f[x] != 0.0f) << x;
    return b;
#endif
}

// Bit x set when a[x] != b[x] as floats (NaN differs from everything, -0 equals +0), for the 8
// cells from a and b.
inline uint32_t floatsDifferBits8(const float* a, const float* b) {
#if CORRODE_ROW_BITS_SSE2
    return uint32_t(_mm_movemask_ps(_mm_cmpneq_ps(_mm_loadu_ps(a), _mm_loadu_ps(b)))) |
           (uint32_t(_mm_movemask_ps(_mm_cmpneq_ps(_mm_loadu_ps(a + 4), _mm_loadu_ps(b + 4)))) << 4);
#else
    uint32_t d = 0;
    for (int x = 0; x < kBrickSize; ++x) d |= uint32_t(a[x] != b[x]) << x;
    return d;
#endif
}

// Bit x set when f[x] != 0 and |phi[x]| < w, for the n (<= 8) cells of a brick row: eight at a
// time on a whole row, a plain loop on a short one (the grid's last brick).
inline uint32_t movingBits(const float* f, const float* phi, float w, int n) {
    if (n == kBrickSize) return nonZeroBits8(f) & inBandBits8(phi, w);
    uint32_t b = 0;
    for (int x = 0; x < n; ++x) b |= uint32_t(f[x] != 0.0f && std::abs(phi[x]) < w) << x;
    return b;
}

// Copies phi on the given bricks from src to dst (same shape).
void copyBricks(const std::vector<int64_t>& bricks, const BrickMask& mask, const ScalarGrid& src,
                ScalarGrid* dst) {
    parallelFor(0, int64_t(bricks.size()), kGrain, [&](int64_t s0, int64_t s1) {
        for (int64_t s = s0; s < s1; ++s) {
            Vec3i lo, hi;
            mask.cellRange(bricks[size_t(s)], &lo, &hi);
            const size_t row = size_t(hi.x - lo.x);
            for (int k = lo.z; k < hi.z; ++k)
                for (int j = lo.y; j < hi.y; ++j) {
                    const int64_t c = src.index(lo.x, j, k);
                    std::memcpy(&(*dst)[c], &src[c], row * sizeof(float));
                }
        }
    });
}

// Calls fn(i, j, k, c) for every cell of brick b.
template <class Fn>
void forCells(const BrickMask& mask, const ScalarGrid& g, int64_t b, const Fn& fn) {
    Vec3i lo, hi;
    mask.cellRange(b, &lo, &hi);
    for (int k = lo.z; k < hi.z; ++k)
        for (int j = lo.y; j < hi.y; ++j)
            for (int i = lo.x; i < hi.x; ++i) fn(i, j, k, g.index(i, j, k));
}

// Calls fn(x0, j, k, c0, n) for every x-row of brick b: its first cell (x0, j, k) at index c0 and
// its length n (<= kBrickSize).
template <class Fn>
void forRows(const BrickMask& mask, const ScalarGrid& g, int64_t b, const Fn& fn) {
    Vec3i lo, hi;
    mask.cellRange(b, &lo, &hi);
    for (int k = lo.z; k < hi.z; ++k)
        for (int j = lo.y; j < hi.y; ++j) fn(lo.x, j, k, g.index(lo.x, j, k), hi.x - lo.x);
}

// Unit normal of phi at cell (i, j, k), index c: central differences (gradientAt's, one-sided at
// the border); +Y where the gradient vanishes.
inline Vec3 cellNormal(const ScalarGrid& phi, int i, int j, int k, int64_t c) {
    const Vec3i n = phi.size();
    Vec3 g;
    if (i > 0 && j > 0 && k > 0 && i < n.x - 1 && j < n.y - 1 && k < n.z - 1) {
        const int64_t sy = n.x, sz = int64_t(n.x) * n.y;
        const float inv = 1.0f / (2.0f * phi.spacing());
        g = Vec3((phi[c + 1] - phi[c - 1]) * inv, (phi[c + sy] - phi[c - sy]) * inv,
                 (phi[c + sz] - phi[c - sz]) * inv);
    } else {
        g = gradientAt(phi, i, j, k);
    }
    const float len = glm::length(g);
    return len > 1e-12f ? g / len : Vec3(0.0f, 1.0f, 0.0f);
}

}  // namespace

void reserveSurfaceMove(const LevelSet& ls, float slack, SurfaceMoveScratch* scratch) {
    SurfaceMoveScratch& s = *scratch;
    const BrickMask& mask = ls.bricks;
    // The Active bricks, and their cells within the occupancy width (the most sites a move finds
    // on this surface: step 3's candidates).
    int64_t active = 0, sites = 0;
    const float occWidth = kOccupancyWidthCells * ls.spacing();
    for (int64_t b = 0; b < mask.brickCount(); ++b) {
        if (!mask.active(b)) continue;
        ++active;
        forCells(mask, ls.phi, b, [&](int, int, int, int64_t c) { sites += std::abs(ls.phi[c]) < occWidth ? 1 : 0; });
    }
    const int64_t slots = std::min(mask.brickCount(), int64_t(std::ceil(double(slack) * double(active))));
    reserveReinitScratch(slots, &s.reinit);
    // Room for the sites, written once (resize constructs, the second resize keeps the capacity).
    const size_t room = size_t(std::ceil(double(slack) * double(sites)));
    const size_t size = s.sites.size();
    if (room > size) {
        s.sites.resize(room);
        s.sites.resize(size);
    }
}

SurfaceMoveResult moveSurface(const ScalarGrid& density, float dt, const AdvectSettings& settings,
                              float redistanceCells, SurfaceMoveState* state, LevelSet* ls,
                              ScalarGrid* speed, SurfaceMoveScratch* scratch,
                              StepProfile* profile, const std::vector<uint8_t>* sources,
                              const ScalarGrid* acidShare, bool normalShift) {
    CORRODE_ASSERT(state && ls && speed && scratch, "moveSurface needs its outputs");
    StepProfile unused;
    StepProfile& prof = profile ? *profile : unused;
    std::optional<ScopedTimer> timer;
    timer.emplace(&prof.advect);
    CORRODE_ASSERT(speed->shape() == ls->shape(), "speed grid must match the level set");
    CORRODE_ASSERT(density.shape() == ls->shape(), "density grid must match the level set");
    CORRODE_ASSERT(!sources || sources->size() == size_t(ls->bricks.brickCount()),
                   "moveSurface: sources needs one entry per brick");
    CORRODE_ASSERT(!acidShare || acidShare->shape() == ls->shape(), "acid share must match the level set");
    SurfaceMoveScratch& s = *scratch;
    SurfaceMoveResult result;
    state->step = SurfaceMassTally{};
    s.sites.clear();
    s.changed.clear();
    s.moving.clear();
    const GridShape& shape = ls->shape();
    const float h = shape.spacing;
    const double cellVolume = double(h) * h * h;
    BrickMask& mask = ls->bricks;
    s.bricks.clear();
    for (int64_t b = 0; b < mask.brickCount(); ++b)
        if (mask.active(b)) s.bricks.push_back(b);
    const int64_t slots = int64_t(s.bricks.size());
    s.partial.assign(size_t(slots) * 3, 0.0);
    s.slotFlags.assign(size_t(slots), 0);
    s.siteCount.assign(size_t(slots) + 1, 0);

    // 0. Largest |F| on the interface cells (extendSpeed's sources).
    {
        const ScalarGrid& phi = ls->phi;
        parallelFor(0, slots, kGrain, [&](int64_t s0, int64_t s1) {
            for (int64_t q = s0; q < s1; ++q) {
                float m = 0.0f;
                const int64_t b = s.bricks[size_t(q)];
                if (sources && !(*sources)[size_t(b)]) {
                    s.partial[size_t(q) * 3] = 0.0;  // F == 0 on the whole brick
                    continue;
                }
                forRows(mask, phi, b, [&](int, int, int, int64_t c, int n) {
                    const float* p = &phi[c];
                    const float* f = &(*speed)[c];
                    if (n == kBrickSize) {
                        // (the interface cells only: max(m, 0) is m, m >= 0)
                        for (uint32_t bits = inBandBits8(p, h); bits; bits &= bits - 1)
                            m = std::max(m, std::abs(f[__builtin_ctz(bits)]));
                        return;
                    }
                    for (int x = 0; x < n; ++x)
                        m = std::max(m, std::abs(p[x]) < h ? std::abs(f[x]) : 0.0f);
                });
                s.partial[size_t(q) * 3] = m;
            }
        });
    }
    float maxF = 0.0f;
    for (int64_t q = 0; q < slots; ++q) maxF = std::max(maxF, float(s.partial[size_t(q) * 3]));
    if (!(dt > 0.0f) || !(maxF > 0.0f) || !std::isfinite(maxF)) return result;
    result.maxSpeed = maxF;

    // 1. Snapshot of the Active bricks' flags; their phi is copied below, once the bricks the
    //    motion can change are known (steps 2 and 3 leave phi as it is).
    if (!(s.before.shape() == shape)) s.before.reset(shape, ls->bandCells);
    s.before.bandCells = ls->bandCells;
    s.before.bricks = mask;

    // 2. F constant along the normals over the band. Bricks that neither hold a source with
    //    F != 0 nor touch one keep F == 0 on their band (every cell's closest point and its
    //    stencil lie in its own or a neighbouring brick): step 3 skips them.
    // (With an acid share the caller extended both shares and summed them: see the header.)
    if (!acidShare) extendSpeed(*ls, speed, &s.reinit);
    // (extendSpeed's reach, bandCells + 2 cells, within a brick; else every brick is scanned).
    const bool skipFar = int(std::ceil(ls->bandCells)) + 2 <= kBrickSize;
    s.near.assign(size_t(mask.brickCount()), skipFar ? 0 : 1);
    for (int64_t q = 0; q < slots && skipFar; ++q)
        if (s.partial[size_t(q) * 3] > 0.0) {
            const int64_t b = s.bricks[size_t(q)];
            forEachBrickAround(mask, b, [&](int64_t nb) { s.near[size_t(nb)] = 1; });
            s.near[size_t(b)] = 1;
        }

    // 3. Moving bricks, first-order mass, and the sites (count, prefix, fill: brick order).
    const float w = ls->bandWidth();
    const ScalarGrid& phi = ls->phi;
    const ScalarGrid& F = *speed;
    const float shareScale = float(cellVolume) * dt;
    const float occWidth = kOccupancyWidthCells * h;
    parallelFor(0, slots, kGrain, [&](int64_t s0, int64_t s1) {
        for (int64_t q = s0; q < s1; ++q) {
            // Counts candidate sites (F != 0 within the occupancy width); the fill below computes
            // delta once and gives those with delta <= 0 a zero share.
            bool movingBrick = false;
            int64_t sites = 0;
            if (!s.near[size_t(s.bricks[size_t(q)])]) {
                s.slotFlags[size_t(q)] = 0;
                s.siteCount[size_t(q) + 1] = 0;
                continue;
            }
            forRows(mask, phi, s.bricks[size_t(q)], [&](int, int, int, int64_t c, int n) {
                // (a candidate site: a moving cell within the occupancy width)
                const uint32_t moves = movingBits(&F[c], &phi[c], w, n);
                if (!moves) return;
                movingBrick = true;
                sites += __builtin_popcount(moves & movingBits(&F[c], &phi[c], occWidth, n));
            });
            s.slotFlags[size_t(q)] = movingBrick ? 1 : 0;
            s.siteCount[size_t(q) + 1] = sites;
        }
    });
    for (int64_t q = 0; q < slots; ++q) {
        s.siteCount[size_t(q) + 1] += s.siteCount[size_t(q)];
        if (s.slotFlags[size_t(q)] & 1) s.moving.push_back(s.bricks[size_t(q)]);
    }
    result.movingBricks = int64_t(s.moving.size());
    s.sites.resize(size_t(s.siteCount[size_t(slots)]));
    parallelFor(0, slots, kGrain, [&](int64_t s0, int64_t s1) {
        for (int64_t q = s0; q < s1; ++q) {
            s.partial[size_t(q) * 3] = 0.0;
            if (s.siteCount[size_t(q) + 1] == s.siteCount[size_t(q)]) continue;
            SurfaceSite* out = s.sites.data() + s.siteCount[size_t(q)];
            double predicted = 0.0, acidFirst = 0.0;
            forRows(mask, phi, s.bricks[size_t(q)], [&](int x0, int j, int k, int64_t c0, int n) {
                // (the cells with F != 0 within the occupancy width, in x order)
                for (uint32_t bits = movingBits(&F[c0], &phi[c0], occWidth, n); bits; bits &= bits - 1) {
                    const int x = __builtin_ctz(bits);
                    const int64_t c = c0 + x;
                    const float f = F[c];
                    const float d = surfaceDelta(phi[c], h);
                    predicted += double(density[c]) * double(d) * double(f);
                    SurfaceSite site;
                    site.normal = cellNormal(phi, x0 + x, j, k, c);
                    site.point = shape.cellCenter(x0 + x, j, k) - phi[c] * site.normal;
                    // max(delta, 0): delta dips below 0 near |phi| = 1.5 h (a quadrature weight);
                    // a share never changes sign.
                    // With an acid share only the erosion/deposition part F - F_acid counts.
                    const float fe = acidShare ? f - (*acidShare)[c] : f;
                    site.share = d > 0.0f ? density[c] * d * fe * shareScale : 0.0f;
                    if (acidShare && d > 0.0f)
                        acidFirst += double(density[c] * d * (*acidShare)[c] * shareScale);
                    *out++ = site;
                }
            });
            s.partial[size_t(q) * 3] = predicted;
            s.partial[size_t(q) * 3 + 1] = acidFirst;
        }
    });
    double predicted = 0.0, acidFirstOrder = 0.0;  // kg: the acid share's like the sites' shares
    for (int64_t q = 0; q < slots; ++q) {
        predicted += s.partial[size_t(q) * 3];
        acidFirstOrder += s.partial[size_t(q) * 3 + 1];
    }
    result.predictedMass = predicted * cellVolume * double(dt);

    // The bricks whose phi can change: moving ones (advection), and with them, when a redistancing
    // runs, their neighbours (26-neighbourhood); the others get their snapshot back in step 5.
    s.near.assign(size_t(mask.brickCount()), 0);
    for (int64_t b : s.moving)
        forEachBrickAround(mask, b, [&](int64_t nb) {
            if (s.near[size_t(nb)] == 0) s.near[size_t(nb)] = 2;
        });
    for (int64_t b : s.moving) s.near[size_t(b)] = 1;

    // 4. Move the surface. The motion stays on the moving bricks unless it may re-track.
    AdvectSettings adv = settings;
    // With normalShift a move within the band (bandCells - 1.5 cells, the precondition) moves by
    // phi += F dt in one pass (AdvectScheme::NormalShift: exact for the normal-extended F on a
    // signed distance, as the acid's strong steps), no split, no re-track: one pass over the
    // moving bricks' band instead of three WENO5 stages per CFL sub-step.
    if (normalShift && maxF * dt <= std::max(ls->bandCells - 1.5f, 0.0f) * h) {
        adv.scheme = AdvectScheme::NormalShift;
        adv.retrackCells = 0.0f;
    }
    const bool restrict = !(adv.retrackCells > 0.0f && maxF * dt > adv.retrackCells * h);
    // The snapshot's phi: with the motion restricted only the moving bricks change before a
    // redistancing (which snapshots the others it may reach first, step 5); else all of them.
    copyBricks(restrict ? s.moving : s.bricks, mask, ls->phi, &s.before.phi);
    if (restrict) {
        s.savedMask = mask;
        for (int64_t b : s.bricks) mask.clear(b, BrickMask::Active);
        for (int64_t b : s.moving) mask.set(b, BrickMask::Active);
        adv.retrackCells = 0.0f;  // never re-track on the restricted flags
    }
    result.advect = advectNormal(*speed, dt, adv, ls, &s.advect);
    if (restrict) {
        for (int64_t b = 0; b < mask.brickCount(); ++b) {
            const uint8_t fl = uint8_t(s.savedMask.flags(b) | (mask.flags(b) & BrickMask::Dirty));
            mask.clear(b, 0xff);
            mask.set(b, fl);
        }
    }

    // 5. Redistance when due; the bricks away from the motion keep their snapshot.
    timer.emplace(&prof.reinit);
    result.redistanced = result.advect.retracks > 0;
    state->motionSinceRedistance += double(maxF) * double(result.advect.timeAdvanced);
    if (state->motionSinceRedistance >= double(redistanceCells) * h) {
        // Only the moving bricks are redistanced: the others (near != 1) hold F == 0 on their
        // band, the surface did not move there, and they keep (or get back below) their
        // snapshot, so they stay out of the sweeps: held (ReinitScratch::held), their phi is
        // read as it is where a swept brick's stencil reaches them and the band never spills
        // into them (a spilled brick has no fixed interface cells: its values would climb for
        // the sweeps' whole budget, to be thrown away). With the motion restricted they still
        // hold their entry phi, so their snapshot needs no copy.
        s.reinit.held.assign(size_t(mask.brickCount()), 0);
        for (int64_t b : s.bricks)
            if (s.near[size_t(b)] != 1) {
                mask.clear(b, BrickMask::Active);
                s.reinit.held[size_t(b)] = 1;
            }
        reinitialize(ls, &s.reinit);
        s.reinit.held.clear();
        state->motionSinceRedistance = 0.0;
        result.redistanced = true;
    }
    if (result.redistanced) {
        s.changed.clear();  // reused below as the list of bricks to restore
        // Restricted, only the moving bricks were advected and the sweeps held the others: they
        // still hold their entry phi. Else the advection may have re-tracked them all.
        if (!restrict)
            for (int64_t b : s.bricks)
                if (s.near[size_t(b)] != 1) s.changed.push_back(b);
        copyBricks(s.changed, mask, s.before.phi, &ls->phi);
        for (int64_t b : s.bricks)
            if (s.near[size_t(b)] != 1) {
                mask.clear(b, 0xff);
                mask.set(b, s.before.bricks.flags(b));
            }
        s.changed.clear();
    }
    // The band cells of the moving bricks whose (extended) F is 0 get their snapshot back too:
    // erosion moves the surface only where tau > tau_c, and redistancing the rest would shift its
    // crossings (sharp edges and corners most: the interface cells' rescaling is exact only for
    // planes), a mass change no shear caused. The advection left them as they were (F == 0).
    {
        const ScalarGrid& before = s.before.phi;
        parallelFor(0, int64_t(s.moving.size()), kGrain, [&](int64_t s0, int64_t s1) {
            for (int64_t q = s0; q < s1; ++q)
                forRows(mask, ls->phi, s.moving[size_t(q)], [&](int, int, int, int64_t c, int n) {
                    const float* p0 = &before[c];
                    const float* f = &F[c];
                    float* p1 = &ls->phi[c];
                    // (every cell stored, most with its own value: the loop vectorises)
                    for (int x = 0; x < n; ++x) p1[x] = f[x] == 0.0f && std::abs(p0[x]) < w ? p0[x] : p1[x];
                });
        });
    }

    timer.emplace(&prof.advect);
    // 6. The measured mass change over the snapshot bricks, split by the sign of each cell's
    //    (extended) F: erosion, deposition, and cells the speed did not reach (changed only by
    //    redistancing, which moves mass between neighbouring cells in both directions).
    const ScalarGrid& before = s.before.phi;
    s.partial.assign(size_t(slots) * 3, 0.0);
    parallelFor(0, slots, kGrain, [&](int64_t s0, int64_t s1) {
        for (int64_t q = s0; q < s1; ++q) {
            const int64_t b = s.bricks[size_t(q)];
            // Other bricks are bitwise as they were: F == 0 there, and restored if redistanced.
            if (s.near[size_t(b)] != 1) continue;
            double sums[3] = {0.0, 0.0, 0.0};  // F > 0, F < 0, F == 0
            bool changed = false;
            forRows(s.before.bricks, before, b, [&](int, int, int, int64_t c, int n) {
                const float* p0 = &before[c];
                const float* p1 = &ls->phi[c];
                // (the cells whose phi changed: p0 != p1 as floats, eight at a time on a whole row)
                uint32_t differs = 0;
                if (n == kBrickSize) {
                    differs = floatsDifferBits8(p0, p1);
                } else {
                    for (int x = 0; x < n; ++x) differs |= uint32_t(p0[x] != p1[x]) << x;
                }
                if (!differs) return;
                changed = true;
                for (; differs; differs &= differs - 1) {
                    const int x = __builtin_ctz(differs);
                    const float dw = cellOccupancy(p0[x], h) - cellOccupancy(p1[x], h);
                    if (dw == 0.0f) continue;
                    const float f = std::abs(p0[x]) < w ? F[c + x] : 0.0f;
                    sums[f > 0.0f ? 0 : (f < 0.0f ? 1 : 2)] += double(density[c + x]) * double(dw);
                }
            });
            for (int t = 0; t < 3; ++t) s.partial[size_t(q) * 3 + size_t(t)] = sums[t];
            if (changed) s.slotFlags[size_t(q)] |= 2;
        }
    });
    double sums[3] = {0.0, 0.0, 0.0};
    for (int64_t q = 0; q < slots; ++q) {
        for (int t = 0; t < 3; ++t) sums[t] += s.partial[size_t(q) * 3 + size_t(t)];
        if (s.slotFlags[size_t(q)] & 2) s.changed.push_back(s.bricks[size_t(q)]);
    }
    // Eroded = the loss of the eroding cells, deposited = the gain of the depositing cells; the
    // cells F did not reach join the kind whose first-order mass is larger. A bucket that came
    // out negative (a tiny motion drowned by redistancing) moves to the other side, so that
    // eroded - deposited is always the measured net loss.
    double erosionShare = 0.0, depositShare = 0.0;
    for (const SurfaceSite& site : s.sites) {
        if (site.share > 0.0f) erosionShare += site.share;
        else depositShare -= site.share;
    }
    double lost = sums[0], gained = -sums[1];
    if (erosionShare + acidFirstOrder >= depositShare) lost += sums[2];
    else gained -= sums[2];
    // With an acid share the removing side's loss is split by the first-order shares: the acid
    // takes acidFirstOrder / (acidFirstOrder + erosionShare) of it, erosion keeps the rest (so a
    // redistancing's small shifts between neighbouring cells are shared in proportion too).
    double acidLost = 0.0;
    if (acidFirstOrder > 0.0) {
        acidLost = lost * (acidFirstOrder / (acidFirstOrder + erosionShare));
        lost -= acidLost;
    }
    if (lost < 0.0) {
        gained -= lost;
        lost = 0.0;
    }
    if (gained < 0.0) {
        lost -= gained;
        gained = 0.0;
    }
    // Bricks the band spilled into (not in the snapshot): their cells were at least a band
    // half-width from the surface, so their occupancy was 0 or 1 and must still be.
    for (int64_t b = 0; b < mask.brickCount(); ++b) {
        if (!mask.active(b) || s.before.bricks.active(b)) continue;
        s.changed.push_back(b);
        forCells(mask, ls->phi, b, [&](int, int, int, int64_t c) {
            if (std::abs(ls->phi[c]) < occWidth) result.untracked = true;
        });
    }
    std::sort(s.changed.begin(), s.changed.end());
    result.erodedMass = lost * cellVolume;
    result.depositedMass = gained * cellVolume;
    result.acidMass = acidLost * cellVolume;
    result.unmovedMass = sums[2] * cellVolume;
    result.moved = true;
    state->step.erodedMass = result.erodedMass;
    state->step.depositedMass = result.depositedMass;
    state->step.unmovedMass = result.unmovedMass;
    state->total.unmovedMass += result.unmovedMass;
    state->total.erodedMass += result.erodedMass;
    state->total.depositedMass += result.depositedMass;
    return result;
}

float interfaceSpeedMax(const LevelSet& ls, const ScalarGrid& speed,
                        const std::vector<uint8_t>* sources) {
    CORRODE_ASSERT(speed.shape() == ls.shape(), "speed grid must match the level set");
    const float h = ls.spacing();
    const std::vector<int64_t> bricks = ls.bricks.list(BrickMask::Active);
    return parallelReduce(
        0, int64_t(bricks.size()), kGrain, 0.0f,
        [&](int64_t s0, int64_t s1) {
            float m = 0.0f;
            for (int64_t q = s0; q < s1; ++q) {
                const int64_t b = bricks[size_t(q)];
                if (sources && !(*sources)[size_t(b)]) continue;
                forCells(ls.bricks, ls.phi, b, [&](int, int, int, int64_t c) {
                    if (std::abs(ls.phi[c]) < h) m = std::max(m, std::abs(speed[c]));
                });
            }
            return m;
        },
        [](float a, float b) { return std::max(a, b); });
}

int64_t fillDepositDensity(const LevelSet& ls, float depositDensity, ScalarGrid* density) {
    CORRODE_ASSERT(density->shape() == ls.shape(), "density grid must match the level set");
    const float h = ls.spacing();
    const float occWidth = kOccupancyWidthCells * h;
    std::vector<int64_t> bricks = ls.bricks.list(BrickMask::Active);
    return parallelReduce(
        0, int64_t(bricks.size()), kGrain, int64_t(0),
        [&](int64_t s0, int64_t s1) {
            int64_t n = 0;
            for (int64_t q = s0; q < s1; ++q)
                forCells(ls.bricks, ls.phi, bricks[size_t(q)], [&](int, int, int, int64_t c) {
                    // Occupancy exactly 0 (cellOccupancy): the cell weighs nothing yet.
                    if (ls.phi[c] >= occWidth && (*density)[c] != depositDensity) {
                        (*density)[c] = depositDensity;
                        ++n;
                    }
                });
            return n;
        },
        [](int64_t a, int64_t b) { return a + b; });
}

double spreadSurfaceMass(const SurfaceMoveScratch& scratch, SurfaceSiteKind kind, double mass,
                         const Transform& pose, float fluidCellSize,
                         const std::function<void(const Vec3& world, double kg)>& sink) {
    if (!(mass > 0.0) || scratch.sites.empty()) return 0.0;
    const std::vector<SurfaceSite>& sites = scratch.sites;
    float sign = kind == SurfaceSiteKind::Erosion ? 1.0f : -1.0f;
    auto weightOf = [&](float share) { return std::max(0.0, double(sign * share)); };
    auto totalWeight = [&]() {
        double t = 0.0;
        for (const SurfaceSite& site : sites) t += weightOf(site.share);
        return t;
    };
    double total = totalWeight();
    if (!(total > 0.0)) {
        sign = -sign;  // only the other kind moved: it takes the redistancing's change
        total = totalWeight();
        if (!(total > 0.0)) return 0.0;
    }
    size_t last = 0;
    for (size_t i = 0; i < sites.size(); ++i)
        if (weightOf(sites[i].share) > 0.0) last = i;
    double handed = 0.0;
    for (size_t i = 0; i <= last; ++i) {
        const double wgt = weightOf(sites[i].share);
        if (!(wgt > 0.0)) continue;
        const double kg = i == last ? mass - handed : mass * (wgt / total);
        const Vec3 p = pose.toWorld(sites[i].point) + fluidCellSize * pose.dirToWorld(sites[i].normal);
        sink(p, kg);
        handed += kg;
    }
    return handed;
}

}  // namespace corrode
