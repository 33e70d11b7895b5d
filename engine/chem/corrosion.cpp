#include "chem/corrosion.h"

#include <algorithm>
#include <cmath>
#include <cstring>
#include <limits>
#include <utility>
#include <vector>

#include "chem/film_rows.h"
#include "core/assert.h"
#include "core/parallel.h"

namespace corrode {
namespace {

constexpr int64_t kGrain = 2;
constexpr float kMaxSpeedScale = 2.0f;
constexpr int kMaxShiftPasses = 4;  // AdvectScheme::NormalShift passes per step (the cells clamp)
// With ChemistrySettings::maxSurfaceSpeed: the clamp in metres, as many shifts as it needs, at
// most this many (then the clamp is that many shifts' worth).
constexpr int kMaxShiftPassesMetres = 16;

// Sum over bricks of fn(lo, hi) -> double, per brick in parallel, combined in brick order.
template <class Fn>
double sumBricks(const std::vector<int64_t>& bricks, const BrickMask& mask,
                 std::vector<double>* partial, const Fn& fn) {
    partial->assign(bricks.size(), 0.0);
    parallelFor(0, int64_t(bricks.size()), kGrain, [&](int64_t s0, int64_t s1) {
        for (int64_t s = s0; s < s1; ++s) {
            Vec3i lo, hi;
            mask.cellRange(bricks[size_t(s)], &lo, &hi);
            (*partial)[size_t(s)] = fn(lo, hi);
        }
    });
    double sum = 0.0;
    for (double p : *partial) sum += p;
    return sum;
}

// The acid's mass normalisation (step 3): the mass the acid's share of F should remove this step
// (the debt with the mass correction on, else this step's reacted metal) over the mass its
// first-order estimate removes, clamped to [0, kMaxSpeedScale]; 0 when either is not positive.
double acidMassScale(const ChemistrySettings& settings, const ChemLedger& ledger, double predicted,
                     double* targetMass) {
#ifdef CORRODE_MUTANT_MASS_CORRECTION_OFF
    *targetMass = ledger.step.metalRemovedMass;  // mutant: the mass correction off
#else
    *targetMass = settings.massCorrection ? ledger.massDebt : ledger.step.metalRemovedMass;
#endif
    if (!(predicted > 0.0 && *targetMass > 0.0)) return 0.0;
    return std::min(*targetMass / predicted, double(kMaxSpeedScale));
}

// With normalShift (and maxSurfaceSpeed 0) a step is ONE shift (issue 23, session 25: a strong
// step costs one band pass, no re-tracks); it carries the surface at most this many
// cells less than the band half-width. phi + F dt is exact where phi is a distance and F the
// normal-extended speed, i.e. on the band cells (|phi| < bandCells h); a surface moved m cells
// lies between cells at depths m and m + 1 of the old band, both band cells while
// m <= bandCells - 1. (Four shifts with re-tracks between carried it no farther, ~bandCells: F is
// extended only over the band of the step's start, docs/corrosion-model.md.)
constexpr float kOneShiftMarginCells = 1.0f;

bool oneShift(const ChemistrySettings& settings) {
    return settings.normalShift && !(settings.maxSurfaceSpeed > 0.0f);
}

// The cells a step may move before it re-tracks (with normalShift: the band less the film).
float retrackCells(const ChemistrySettings& settings, const AdvectSettings& advectSettings, const LevelSet& ls) {
    return settings.normalShift ? std::max(advectSettings.retrackCells, ls.bandCells - 1.5f)
                                : advectSettings.retrackCells;
}

// The farthest a step's shifts carry the surface, cells (the F clamp is this over dt).
float maxShiftCells(const ChemistrySettings& settings, float trackCells, float h, float dt,
                    float bandCells) {
    if (!(settings.maxSurfaceSpeed > 0.0f)) return bandCells - kOneShiftMarginCells;
    return std::min(settings.maxSurfaceSpeed * dt / h, float(kMaxShiftPassesMetres) * trackCells);
}

// ChemistrySettings::speedSmoothing: F on the interface cells (|phi| < h) spread over those within
// `radius` metres, weights (1 - d / radius) delta(phi): each source cell with delta > 0 hands its
// delta F to its neighbours in proportion to their weights, so sum delta F (the first-order mass
// of step 3) is kept; sources with delta <= 0 keep their F. Serial, in brick order (the same
// result for any thread count). Experimental (issue 23): off by default.
void smoothSpeed(const LevelSet& ls, float radius, CorrosionScratch* sc) {
    CorrosionScratch& s = *sc;
    const ScalarGrid& phi = ls.phi;
    const float h = phi.spacing();
    const Vec3i n = phi.shape().size;
    const int R = int(std::floor(radius / h));
    if (R < 1) return;
    struct Src {
        int i, j, k;
        float m;
    };
    std::vector<Src> src;
    std::vector<std::pair<int64_t, float>> keep;
    for (int64_t b : s.chem.speedBricks) {
        const CellBox& box = s.chem.speedBox[size_t(b)];
        for (int k = box.lo.z; k < box.hi.z; ++k)
            for (int j = box.lo.y; j < box.hi.y; ++j)
                for (int i = box.lo.x; i < box.hi.x; ++i) {
                    const int64_t c = phi.index(i, j, k);
                    const float f = s.speed[c];
                    if (!(f > 0.0f)) continue;
                    const float d = surfaceDelta(phi[c], h);
                    if (d > 0.0f) src.push_back({i, j, k, d * f});
                    else keep.push_back({c, f});
                    s.speed[c] = 0.0f;
                }
    }
    // Visits the receivers around a source with their weights.
    auto around = [&](const Src& q, const auto& fn) {
        for (int dz = -R; dz <= R; ++dz)
            for (int dy = -R; dy <= R; ++dy)
                for (int dx = -R; dx <= R; ++dx) {
                    const int i = q.i + dx, j = q.j + dy, k = q.k + dz;
                    if (i < 0 || j < 0 || k < 0 || i >= n.x || j >= n.y || k >= n.z) continue;
                    const float K = 1.0f - std::sqrt(float(dx * dx + dy * dy + dz * dz)) * h / radius;
                    if (K <= 0.0f) continue;
                    const float p = phi.at(i, j, k);
                    if (!(std::abs(p) < h)) continue;
                    const float w = surfaceDelta(p, h);
                    if (w > 0.0f) fn(i, j, k, double(K), double(w));
                }
    };
    for (const Src& q : src) {
        double W = 0.0;
        around(q, [&](int, int, int, double K, double w) { W += K * w; });
        if (!(W > 0.0)) continue;
        around(q, [&](int i, int j, int k, double K, double) { s.speed.at(i, j, k) += float(double(q.m) * K / W); });
    }
    for (const auto& [c, f] : keep) s.speed[c] += f;
}

// True when pred(x) holds for one of the row's len cells: a full row (kBrickSize cells) with a
// constant trip count and no branch, which the compiler vectorizes; the rows where it is false
// are skipped by the mass sums below (their cells would all be passed by the same test).
template <class Pred>
inline bool anyInRow(int len, const Pred& pred) {
    bool any = false;
    if (len == kBrickSize) {
        for (int x = 0; x < kBrickSize; ++x) any |= pred(x);
    } else {
        for (int x = 0; x < len; ++x) any |= pred(x);
    }
    return any;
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

}  // namespace

float acidStepClampCells(const ChemistrySettings& settings, const AdvectSettings& advectSettings,
                         const LevelSet& ls, float dt) {
    if (!settings.normalShift) return std::numeric_limits<float>::infinity();
    return maxShiftCells(settings, retrackCells(settings, advectSettings, ls), ls.spacing(), dt, ls.bandCells);
}

ChemStepResult acidSpeed(const Material& material, const ChemistrySettings& settings,
                         const ScalarGrid& density, float dt, const LevelSet& ls, ChemGrids* chem,
                         CorrosionScratch* scratch, ChemLedger* ledger, StepProfile* profile) {
    CORRODE_ASSERT(ledger != nullptr, "the acid's speed needs a ledger");
    StepProfile unused;
    ScopedTimer timer(&(profile ? *profile : unused).chemistry);
    CorrosionScratch& s = *scratch;
    s.bricks.clear();
    for (int64_t b = 0; b < ls.bricks.brickCount(); ++b)
        if (ls.bricks.active(b)) s.bricks.push_back(b);
    // 1. Chemistry. F is cleared only where it may be non-zero (ChemScratch::trackSpeed): the
    //    surface moves below flag every brick they write F on.
    s.chem.trackSpeed = true;
    return stepChemistry(material, settings, density, ls, dt, chem, &s.speed, &s.chem, ledger);
}

void moveAcidSurface(const Material& material, const ChemistrySettings& settings,
                     const AdvectSettings& advectSettings, const ScalarGrid& density, float dt,
                     LevelSet* ls, CorrosionScratch* scratch, ChemLedger* ledger,
                     StepProfile* profile, CorrosionStepResult* out) {
    CORRODE_ASSERT(ledger != nullptr, "the acid's surface motion needs a ledger");
    CorrosionStepResult& result = *out;
    if (!(result.chemistry.maxSpeed > 0.0f)) return;
    StepProfile unused;
    StepProfile& prof = profile ? *profile : unused;
    CorrosionScratch& s = *scratch;
    const GridShape& shape = ls->shape();
    const float h = shape.spacing;
    const double cellVolume = double(h) * h * h;

    const ScalarGrid& phiNow = ls->phi;
    BrickMask& mask = ls->bricks;
    // The bricks that can move: those within the band half-width of a cell with F > 0 (where
    // extendSpeed carries F along the normals). While extendSpeed and advectNormal run, only
    // these stay Active, so their cost follows the acid; the full flags are restored after
    // (keeping the Dirty bits advectNormal set). A step that may move more than
    // advectSettings.retrackCells runs on the whole band instead, because the advection then
    // re-tracks, which rebuilds the Active flags.
    // With normalShift a step moves by phi += F dt, exact within the band: it needs no re-track
    // while it moves less than the band minus the film (bandCells - 1.5 cells). The mass scale
    // of step 3 is ~1 (at most kMaxSpeedScale): the shift's estimate takes 1.25, since a step
    // that then moves a little farther still lies inside the band (the redistancing follows).
    const float maxMotion =
        result.chemistry.maxSpeed * (settings.normalShift ? 1.25f : kMaxSpeedScale) * dt;
    const float trackCells = retrackCells(settings, advectSettings, *ls);
    // With normalShift a strong step (one that re-tracks between its shifts) stays restricted
    // too: the bricks are grown by the farthest the shifts may carry the surface (at most
    // kMaxShiftPasses chunks), and the re-tracks and the redistancing of step 5 run on those
    // bricks only (issue 23: a strong shot no longer redistances the whole band).
    // With one shift per step a strong step is one shift too (of at most bandCells - 1 cells, the
    // clamp below): it never re-tracks, so it is not a big motion; the bricks are grown by that
    // motion so that the redistancing of step 5 covers the band around the moved surface.
    const bool strong = advectSettings.retrackCells > 0.0f && maxMotion > trackCells * h;
    const bool bigMotion = strong && !oneShift(settings);
    const bool restrict = !bigMotion || settings.normalShift;
    int motionCells = 0;
    if (strong && settings.normalShift)
        motionCells = int(std::ceil(std::min(result.chemistry.maxSpeed * kMaxSpeedScale * dt / h,
                                             acidStepClampCells(settings, advectSettings, *ls, dt))));
    s.moving.clear();
    if (restrict) {
        // Bricks overlapping a speed box grown by the band half-width (+1 for rounding).
        s.near.assign(size_t(mask.brickCount()), 0);
        const int smoothCells = settings.speedSmoothing > 0.0f ? int(std::ceil(settings.speedSmoothing / h)) : 0;
        const int grow = int(std::ceil(ls->bandCells)) + 1 + motionCells + smoothCells;
        const Vec3i nb = mask.bricks();
        for (int64_t b : s.chem.speedBricks) {
            const CellBox& box = s.chem.speedBox[size_t(b)];
            const Vec3i blo = glm::max((box.lo - grow) / kBrickSize, Vec3i(0));
            const Vec3i bhi = glm::min((box.hi - 1 + grow) / kBrickSize, nb - 1);
            for (int z = blo.z; z <= bhi.z; ++z)
                for (int y = blo.y; y <= bhi.y; ++y)
                    for (int x = blo.x; x <= bhi.x; ++x) s.near[size_t(mask.brickIndex(x, y, z))] = 1;
        }
        for (int64_t b : s.bricks)
            if (s.near[size_t(b)]) s.moving.push_back(b);
    } else {
        s.moving = s.bricks;
    }
    // Snapshot of the surface before it moves: brick flags, and phi on the moving bricks (a
    // restricted pass holds the other Active bricks, ReinitScratch::held, so only these change).
    if (!(s.before.shape() == shape)) s.before.reset(shape, ls->bandCells);
    s.before.bandCells = ls->bandCells;
    s.before.bricks = mask;
    copyBricks(s.moving, mask, ls->phi, &s.before.phi);
    if (restrict) {
        s.savedMask = mask;
        for (int64_t b : s.bricks) mask.clear(b, BrickMask::Active);
        for (int64_t b : s.moving) mask.set(b, BrickMask::Active);
    }
    // The Active bricks outside the restricted ones, held by a redistancing on those.
    auto holdRest = [&](ReinitScratch* r) {
        r->held.assign(size_t(mask.brickCount()), 0);
        for (int64_t b : s.bricks)
            if (s.near[size_t(b)] != 1) r->held[size_t(b)] = 1;
    };
    // Restores the full flags after a restricted pass: the moving bricks keep the flags the pass
    // left (a re-track or redistancing rebuilt them exactly), the others their saved flags, plus
    // Active where a redistancing spilled into them (bricks outside the band), and Dirty
    // wherever it was set.
    auto restoreFlags = [&] {
        for (int64_t b = 0; b < mask.brickCount(); ++b) {
            const uint8_t now = mask.flags(b);
            const uint8_t f = s.near[size_t(b)] == 1
                                  ? uint8_t(now | (s.savedMask.flags(b) & BrickMask::Dirty))
                                  : uint8_t(s.savedMask.flags(b) | now);
            mask.clear(b, 0xff);
            mask.set(b, f);
        }
    };
    const float deltaWidth = kOccupancyWidthCells * h;
    auto predictedMass = [&]() {
        // First-order mass change of advecting by F for dt: sum rho delta(phi) h^3 F dt.
        return sumBricks(s.moving, mask, &s.partial, [&](const Vec3i& lo, const Vec3i& hi) {
            double m = 0.0;
            const float* const phiData = phiNow.data().data();
            for (int k = lo.z; k < hi.z; ++k)
                for (int j = lo.y; j < hi.y; ++j) {
                    const float* const row = phiData + phiNow.index(lo.x, j, k);
                    if (hi.x - lo.x == kBrickSize ? absLessBits8(row, deltaWidth) == 0
                                                  : !anyInRow(hi.x - lo.x, [&](int x) { return std::abs(row[x]) < deltaWidth; }))
                        continue;
                    for (int i = lo.x; i < hi.x; ++i) {
                        const int64_t c = phiNow.index(i, j, k);
                        // surfaceDelta is 0 from kOccupancyWidthCells h on: most band cells
                        // (F extended over the whole band) are passed by one compare.
                        if (!(std::abs(phiNow[c]) < deltaWidth)) continue;
                        const float f = s.speed[c];
                        if (f == 0.0f) continue;
                        const float d = surfaceDelta(phiNow[c], h);
                        if (d == 0.0f) continue;
                        const float rho = density[c] > 0.0f ? density[c] : material.density;
                        m += double(rho) * double(d) * double(f);
                    }
                }
            return m;
        }) * cellVolume * double(dt);
    };
    {
        ScopedTimer timer(&prof.advect);
        if (settings.speedSmoothing > 0.0f) {
            smoothSpeed(*ls, settings.speedSmoothing, &s);
            dropSpeedTracking(&s.chem);  // (writes around the sources, on any brick)
        }
        // 2. Extend F along the normals over the band (it writes the Active bricks).
        extendSpeed(*ls, &s.speed, &s.reinit);
        markSpeedActive(mask, &s.chem);
        // 3. Normalise to the target mass.
        const double predicted = predictedMass();
        const double scale = acidMassScale(settings, *ledger, predicted, &result.targetMass);
        result.speedScale = float(scale);
        if (scale > 0.0) {
            const float fs = float(scale);
            // With normalShift, F is clamped cell by cell at what the step's shifts can carry
            // (one shift: bandCells - 1 cells; maxSurfaceSpeed > 0: that speed, in shifts): only
            // the cells that would outrun them lag, and
            // what they ate beyond it stays in the mass debt. (Before, the step's time was cut
            // short for the whole surface once its fastest cell needed more shifts; at 256 cells
            // the wall's cut then lagged 128's by half its volume, issue 23.)
            // (ChemistrySettings::maxSurfaceSpeed > 0: at that speed, issue 23's experiment.)
            const float cap = settings.normalShift ? acidStepClampCells(settings, advectSettings, *ls, dt) * h / dt
                                                   : std::numeric_limits<float>::max();
            parallelFor(0, int64_t(s.moving.size()), kGrain, [&](int64_t s0, int64_t s1) {
                for (int64_t q = s0; q < s1; ++q) {
                    Vec3i lo, hi;
                    mask.cellRange(s.moving[size_t(q)], &lo, &hi);
                    for (int k = lo.z; k < hi.z; ++k)
                        for (int j = lo.y; j < hi.y; ++j)
                            for (int i = lo.x; i < hi.x; ++i) {
                                float& f = s.speed.at(i, j, k);
                                f = std::min(f * fs, cap);
                            }
                }
            });
            markSpeedBricks(s.moving, &s.chem);
            // 4. Move the surface: phi_t = F |grad phi|.
            AdvectSettings adv = advectSettings;
            // With normalShift every acid step moves by phi += F dt (one pass, exact for the
            // normal-extended F on a distance), not only those that would need more than one CFL
            // sub-step (session 26, issue 23: the slow steps' three WENO5 stages were 18 % of the
            // wall's median step at 256 cells; the bath's table moves by -0.3 %).
            if (settings.normalShift) {
                adv.scheme = AdvectScheme::NormalShift;
                // At most four shifts (three re-tracks): a step moves at most 4 (bandCells - 1.5)
                // cells (F is clamped to that above); what the acid ate beyond that stays in the
                // mass debt and is repaid by the next steps, so no step costs more than that.
                // (One shift per step: one, as a step that is not a big motion re-tracks never.)
                adv.maxSubsteps = settings.maxSurfaceSpeed > 0.0f
                                      ? std::min(std::max(adv.maxSubsteps, kMaxShiftPasses), kMaxShiftPassesMetres)
                                      : std::min(adv.maxSubsteps, kMaxShiftPasses);
            }
            // A restricted step re-tracks (on the restricted flags) only when it was grown for it.
            if (restrict && !bigMotion) adv.retrackCells = 0.0f;
            if (restrict && bigMotion) holdRest(&s.advect.reinit);
            // With the clamp in metres F is extended again after each re-track, so every shift
            // moves the band around the surface as it then stands.
            const bool reextend = settings.maxSurfaceSpeed > 0.0f && adv.scheme == AdvectScheme::NormalShift;
            if (reextend) dropSpeedTracking(&s.chem);  // (extended again on the re-tracked bricks)
            result.advect = advectNormal(s.speed, dt, adv, ls, &s.advect, reextend ? &s.speed : nullptr);
            s.advect.reinit.held.clear();
        }
        const bool retracked = result.advect.retracks > 0;
        if (restrict && !retracked) {
            // No re-track: the Active flags stay as they were on entry.
            for (int64_t b = 0; b < mask.brickCount(); ++b) {
                const uint8_t f = uint8_t(s.savedMask.flags(b) | (mask.flags(b) & BrickMask::Dirty));
                mask.clear(b, 0xff);
                mask.set(b, f);
            }
        } else if (restrict) {
            restoreFlags();
        }
        if (scale <= 0.0) return;
    }
    {
        ScopedTimer timer(&prof.reinit);
        // 5. Redistance once the surface has moved far enough (ChemistrySettings::redistanceCells).
        ledger->motionSinceRedistance +=
            double(result.chemistry.maxSpeed) * result.speedScale * result.advect.timeAdvanced;
        if (ledger->motionSinceRedistance >= double(settings.redistanceCells) * h) {
            if (restrict) {
                // Only the bricks that moved this step are redistanced (the others moved less
                // than redistanceCells since their last one, or not at all): the Active flags are
                // narrowed to them again, and restored as after a re-track.
                s.savedMask = mask;
                for (int64_t b : s.bricks) mask.clear(b, BrickMask::Active);
                for (int64_t b : s.moving)
                    if (s.savedMask.active(b)) mask.set(b, BrickMask::Active);
                holdRest(&s.reinit);
                reinitialize(ls, &s.reinit);
                s.reinit.held.clear();
                restoreFlags();
            } else {
                reinitialize(ls, &s.reinit);
            }
            ledger->motionSinceRedistance = 0.0;
            result.redistanced = true;
        }
    }
    {
        ScopedTimer timer(&prof.chemistry);
        result.moved = true;
        // 6. The mass the solid actually lost, over the bricks that moved (all Active bricks if
        //    step 5 redistanced; the surface moves less than a band width per step, so no other
        //    cell's occupancy changed).
        const ScalarGrid& before = s.before.phi;
        // (A restricted pass changed only the moving bricks: the rest of the band was held.)
        const std::vector<int64_t>& changed = result.redistanced && !restrict ? s.bricks : s.moving;
        result.measuredMass =
            sumBricks(changed, s.before.bricks, &s.partial, [&](const Vec3i& lo, const Vec3i& hi) {
                double m = 0.0;
                const float* const beforeData = before.data().data();
                const float* const afterData = ls->phi.data().data();
                for (int k = lo.z; k < hi.z; ++k)
                    for (int j = lo.y; j < hi.y; ++j) {
                        const int64_t row = before.index(lo.x, j, k);
                        const float* const b0 = beforeData + row;
                        const float* const b1 = afterData + row;
                        // (p0 != p1 with NaN is true, as the cell test's p0 == p1 is false.)
                        if (hi.x - lo.x == kBrickSize ? notEqualBits8(b0, b1) == 0
                                                      : !anyInRow(hi.x - lo.x, [&](int x) { return b0[x] != b1[x]; }))
                            continue;
                        for (int i = lo.x; i < hi.x; ++i) {
                            const int64_t c = before.index(i, j, k);
                            const float p0 = before[c], p1 = ls->phi[c];
                            if (p0 == p1) continue;
                            const float dw = subCellOccupancy(p0, h) - subCellOccupancy(p1, h);
                            if (dw == 0.0f) continue;
                            m += double(density[c]) * double(dw);
                        }
                    }
                return m;
            }) * cellVolume;
        ledger->step.geometryMassRemoved = result.measuredMass;
        ledger->total.geometryMassRemoved += result.measuredMass;
        ledger->massDebt -= result.measuredMass;
    }
}

void moveSharedSurface(const Material& material, const ChemistrySettings& settings,
                       const AdvectSettings& advectSettings, const ScalarGrid& density, float dt,
                       const SecondSpeedSource& second, LevelSet* ls, CorrosionScratch* scratch,
                       ChemLedger* ledger, StepProfile* profile, CorrosionStepResult* out,
                       SurfaceMoveResult* secondOut) {
    CORRODE_ASSERT(ledger && second.speed && second.state && second.scratch && secondOut,
                   "a shared surface move needs both sources' state");
    CorrosionStepResult& result = *out;
    StepProfile unused;
    StepProfile& prof = profile ? *profile : unused;
    CorrosionScratch& s = *scratch;
    const float h = ls->spacing();
    const double cellVolume = double(h) * h * h;
    const float w = ls->bandWidth();
    const BrickMask& mask = ls->bricks;
    ScalarGrid& acidF = s.speed;
    dropSpeedTracking(&s.chem);  // F is written over the band (and by moveSurface): all cleared next
    ScalarGrid& F = *second.speed;
    const float ts = second.timeScale;
    // Calls fn(c) for every cell of the Active bricks of the step's start (s.bricks, acidSpeed's).
    auto forBandCells = [&](const auto& fn) {
        parallelFor(0, int64_t(s.bricks.size()), kGrain, [&](int64_t s0, int64_t s1) {
            for (int64_t q = s0; q < s1; ++q) {
                Vec3i lo, hi;
                mask.cellRange(s.bricks[size_t(q)], &lo, &hi);
                for (int k = lo.z; k < hi.z; ++k)
                    for (int j = lo.y; j < hi.y; ++j)
                        for (int i = lo.x; i < hi.x; ++i) fn(ls->phi.index(i, j, k));
            }
        });
    };
    AdvectSettings adv = advectSettings;
    {
        ScopedTimer timer(&prof.advect);
        // 2. Each share extended along the normals on its own, as it would be alone.
        extendSpeed(*ls, &acidF, &s.reinit);
        extendSpeed(*ls, &F, &s.reinit);
        // 3. The acid's share normalised to its target mass, exactly as moveAcidSurface does.
        const ScalarGrid& phi = ls->phi;
        const double predicted =
            sumBricks(s.bricks, mask, &s.partial, [&](const Vec3i& lo, const Vec3i& hi) {
                double m = 0.0;
                for (int k = lo.z; k < hi.z; ++k)
                    for (int j = lo.y; j < hi.y; ++j)
                        for (int i = lo.x; i < hi.x; ++i) {
                            const int64_t c = phi.index(i, j, k);
                            const float f = acidF[c];
                            if (f == 0.0f) continue;
                            const float d = surfaceDelta(phi[c], h);
                            if (d == 0.0f) continue;
                            const float rho = density[c] > 0.0f ? density[c] : material.density;
                            m += double(rho) * double(d) * double(f);
                        }
                return m;
            }) * cellVolume * double(dt);
        double scale = acidMassScale(settings, *ledger, predicted, &result.targetMass);
        // The largest |F| of each share over the band (extended).
        float maxAcid = 0.0f, maxSecond = 0.0f;
        s.partial.assign(s.bricks.size() * 2, 0.0);
        parallelFor(0, int64_t(s.bricks.size()), kGrain, [&](int64_t s0, int64_t s1) {
            for (int64_t q = s0; q < s1; ++q) {
                Vec3i lo, hi;
                mask.cellRange(s.bricks[size_t(q)], &lo, &hi);
                float ma = 0.0f, me = 0.0f;
                for (int k = lo.z; k < hi.z; ++k)
                    for (int j = lo.y; j < hi.y; ++j)
                        for (int i = lo.x; i < hi.x; ++i) {
                            const int64_t c = phi.index(i, j, k);
                            if (!(std::abs(phi[c]) < w)) continue;
                            ma = std::max(ma, std::abs(acidF[c]));
                            me = std::max(me, std::abs(F[c]));
                        }
                s.partial[size_t(q) * 2] = ma;
                s.partial[size_t(q) * 2 + 1] = me;
            }
        });
        for (size_t q = 0; q < s.bricks.size(); ++q) {
            maxAcid = std::max(maxAcid, float(s.partial[q * 2]));
            maxSecond = std::max(maxSecond, float(s.partial[q * 2 + 1]));
        }
        maxSecond *= ts;
        // One move stays within the band (moveSurface's precondition): the acid's share moves at
        // most what the other leaves of (bandCells - 2) cells; what it reacted beyond that stays
        // in its mass debt and is repaid by the next steps (moveAcidSurface's sub-step rule).
        const float room = (ls->bandCells - 2.0f) * h - maxSecond * dt;
        if (maxAcid > 0.0f && scale > 0.0)
            scale = std::min(scale, std::max(0.0, double(room) / (double(maxAcid) * dt)));
        result.speedScale = float(scale);
        // The summed F: the acid's normalised share plus the other's (for timeScale * dt).
        const float fs = float(scale);
        forBandCells([&](int64_t c) {
            acidF[c] *= fs;
            F[c] = acidF[c] + F[c] * ts;
        });
        // 4. The scheme as the acid would choose it for the summed motion: with normalShift a
        //    step over one CFL sub-step moves by phi += F dt in one pass (it stays in the band,
        //    above, so it never splits or re-tracks).
        const float cflMotion = std::clamp(adv.cfl, 1e-3f, 1.0f) * h;
        if (settings.normalShift && (maxAcid * fs + maxSecond) * dt > cflMotion) {
            adv.scheme = AdvectScheme::NormalShift;
            adv.retrackCells = 0.0f;
        }
    }
    // 4-6. One move of the summed F (erosion/surface_move.h with the acid's share): advect,
    // redistance when either source's clock is due (the smaller of the two distances), the
    // measured mass change split between the acid and the other source.
    const float redistanceCells = std::min(settings.redistanceCells, second.redistanceCells);
    *secondOut = moveSurface(density, dt, adv, redistanceCells, second.state, ls, &F, second.scratch,
                             &prof, nullptr, &acidF);
    const SurfaceMoveResult& r = *secondOut;
    result.advect = r.advect;
    result.moved = r.moved;
    result.redistanced = r.redistanced;
    if (!r.moved) return;
    ScopedTimer timer(&prof.chemistry);
    // The acid's clock moves with its own share; one redistancing resets both clocks.
    ledger->motionSinceRedistance =
        r.redistanced ? 0.0
                      : ledger->motionSinceRedistance +
                            double(result.chemistry.maxSpeed) * result.speedScale * r.advect.timeAdvanced;
    if (r.redistanced) second.state->motionSinceRedistance = 0.0;
    // 6. The acid's part of the measured loss is booked against its debt, as moveAcidSurface's.
    result.measuredMass = r.acidMass;
    ledger->step.geometryMassRemoved = result.measuredMass;
    ledger->total.geometryMassRemoved += result.measuredMass;
    ledger->massDebt -= result.measuredMass;
}

double carryAcid(const ChemistrySettings& settings, const LevelSet& ls, ChemGrids* chem,
                 CorrosionScratch* scratch, StepProfile* profile) {
    StepProfile unused;
    ScopedTimer timer(&(profile ? *profile : unused).chemistry);
    // 7. Acid follows the surface, and takes its heat along.
    scratch->chem.carryBricks = scratch->chem.wetBricks;
    return carryAcidOnBricks(ls, chem, &scratch->chem, &settings);
}

CorrosionStepResult corrodeSolid(const Material& material, const ChemistrySettings& settings,
                                 const AdvectSettings& advectSettings, const ScalarGrid& density,
                                 float dt, LevelSet* ls, ChemGrids* chem,
                                 CorrosionScratch* scratch, ChemLedger* ledger,
                                 StepProfile* profile) {
    CorrosionStepResult result;
    result.chemistry = acidSpeed(material, settings, density, dt, *ls, chem, scratch, ledger, profile);
    moveAcidSurface(material, settings, advectSettings, density, dt, ls, scratch, ledger, profile, &result);
    if (result.moved) result.strandedAcid = carryAcid(settings, *ls, chem, scratch, profile);
    return result;
}

}  // namespace corrode
