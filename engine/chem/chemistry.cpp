#include "chem/chemistry.h"

#include <algorithm>
#include <cmath>
#include <cstring>
#include <limits>
#include <sstream>

#include "chem/film_rows.h"
#include "core/assert.h"
#include "core/parallel.h"

namespace corrode {
namespace {

// reactionProducts (chemistry.h) for this file's reactions; the heat_halved mutant
// (scripts/mutants.sh) halves their heat here.
ReactionProducts productsOf(const Material& material, double solidMoles) {
    ReactionProducts p = reactionProducts(material, solidMoles);
#ifdef CORRODE_MUTANT_HEAT_HALVED
    p.heat *= 0.5;  // mutant: the reaction heat halved
#endif
    return p;
}

constexpr int64_t kGrain = 2;         // bricks per parallel chunk
constexpr float kMaxAlpha = 0.16f;    // explicit 7-point diffusion is stable for D dt/h^2 <= 1/6
// A cell's temperature excess below these snaps to ambient, so that cooled bricks become exactly
// ambient and are skipped: kSnapKelvin in bricks holding acid (where the reaction reads the
// temperature), kIdleSnapKelvin in the others (issue 27: the cost of a cooling solid ends with
// its warmth). 0.01 K: the Arrhenius rate (eq 14) of a later reaction there is off by at most
// B dT / T^2, 2.3e-4 of itself for the presets' B = 2000 K at 293 K, and the heat glow by 1.7e-4
// of its range (60 K); cooling at 0.5 /s from the boiling clamp (80 K above ambient) then ends
// after 18 s instead of 27 s.
constexpr float kSnapKelvin = 1e-4f;
constexpr float kIdleSnapKelvin = 1e-2f;
constexpr int kSpeedReachCells = 4;  // see the speed pass
constexpr float kFloatMax = std::numeric_limits<float>::max();  // finite-value checks

// Per-brick bits in ChemScratch::brickFlags. Invariant between calls: non-zero only for bricks
// in ChemScratch::bricks, and ChemScratch::reacted is zero outside bricks flagged kReacted.
enum : uint8_t {
    kHasAcid = 1, kWarm = 2, kReacted = 4, kHasGas = 8, kWork = 16, kBath = 32,
    kCooled = 64,  // step 2 applied this step's Newton cooling already (a brick without acid)
    kKept = 0x80
};
constexpr int kFullScanCalls = 30;  // ChemScratch::keptFlags: a full scan at least this often

struct BrickRange {
    Vec3i lo, hi;
};

// Calls fn(x) for x = 0..len-1 of one brick row: a full row (kBrickSize cells) with a
// constant trip count, which the compiler unrolls and vectorizes (the per-cell arithmetic is
// the same either way: bitwise).
template <class Fn>
inline void forRowCells(int len, const Fn& fn) {
    if (len == kBrickSize) {
        for (int x = 0; x < kBrickSize; ++x) fn(x);
    } else {
        for (int x = 0; x < len; ++x) fn(x);
    }
}

// True when one of the row's len cells (phi from row) is a film cell (isAcidShell), branch-free
// (vectorized for a full row): the film passes skip the rows without one.
inline bool rowHasFilm(const float* row, int len, float h) {
    const float film = kAcidShellCells * h;
    if (len == kBrickSize) return filmBits8(row, film) != 0;
    bool any = false;
    for (int x = 0; x < len; ++x) any |= (row[x] > 0.0f) & (row[x] <= film);
    return any;
}

// The film stencil of steps 1 and 2 on one full row (kBrickSize cells from v, index c0 = 0):
// for each film cell x (bit x of m.c), out[x] = v[x] + alpha sum of (v[nb] - v[x]) over the
// neighbours in the order -x, +x, -y, +y, -z, +z whose bit is set in their mask (the cell next
// to x along that direction is a film cell the stencil may use): the same sums, in the same
// order, as the cell-by-cell loops.
struct FilmRowMasks {
    uint32_t c = 0, xm = 0, xp = 0, ym = 0, yp = 0, zm = 0, zp = 0;
};
inline void filmStencilRow8(const float* v, float* out, int64_t sy, int64_t sz, const FilmRowMasks& m,
                            float alpha) {
    // The film cells in increasing x, by their bits (each cell's update reads only v).
    for (uint32_t bits = m.c; bits != 0; bits &= bits - 1) {
#if defined(__GNUC__)
        const int x = __builtin_ctz(bits);
#else
        int x = 0;
        while (!((bits >> x) & 1u)) ++x;
#endif
        const float vc = v[x];
        float sum = 0.0f;
        if ((m.xm >> x) & 1u) sum += v[x - 1] - vc;
        if ((m.xp >> x) & 1u) sum += v[x + 1] - vc;
        if ((m.ym >> x) & 1u) sum += v[x - sy] - vc;
        if ((m.yp >> x) & 1u) sum += v[x + sy] - vc;
        if ((m.zm >> x) & 1u) sum += v[x - sz] - vc;
        if ((m.zp >> x) & 1u) sum += v[x + sz] - vc;
        out[x] = vc + alpha * sum;
    }
}

// The masks of filmStencilRow8 for the row at phi + row: mc its film cells (not 0), the x
// neighbours past the row's ends used when xLo / xHi, the rows at -y, +y, -z, +z when their flag.
inline FilmRowMasks filmRowMasks(const float* phi, int64_t row, int64_t sy, int64_t sz, uint32_t mc,
                                 float film, bool xLo, bool xHi, bool yLo, bool yHi, bool zLo, bool zHi) {
    auto shell = [&](float p) { return p > 0.0f && p <= film; };
    FilmRowMasks m;
    m.c = mc;
    m.xm = ((mc << 1) | uint32_t(xLo && shell(phi[row - 1]))) & 0xFFu;
    m.xp = (mc >> 1) | (uint32_t(xHi && shell(phi[row + kBrickSize])) << (kBrickSize - 1));
    m.ym = yLo ? filmBits8(phi + row - sy, film) : 0u;
    m.yp = yHi ? filmBits8(phi + row + sy, film) : 0u;
    m.zm = zLo ? filmBits8(phi + row - sz, film) : 0u;
    m.zp = zHi ? filmBits8(phi + row + sz, film) : 0u;
    return m;
}

inline BrickRange rangeOf(const BrickMask& mask, int64_t b) {
    BrickRange r;
    mask.cellRange(b, &r.lo, &r.hi);
    return r;
}

// Calls fn(slot, brick, lo, hi) for every brick slot of `bricks`, in parallel; each brick is
// handled by one task.
template <class Fn>
void forBricks(const std::vector<int64_t>& bricks, const BrickMask& mask, const Fn& fn) {
    parallelFor(0, int64_t(bricks.size()), kGrain, [&](int64_t s0, int64_t s1) {
        for (int64_t s = s0; s < s1; ++s) {
            const BrickRange r = rangeOf(mask, bricks[size_t(s)]);
            fn(s, bricks[size_t(s)], r.lo, r.hi);
        }
    });
}

// True when brick b or one of its face neighbours has any bit of `bits`.
bool nearFlag(const BrickMask& mask, const std::vector<uint8_t>& flags, int64_t b, uint8_t bits) {
    if (flags[size_t(b)] & bits) return true;
    const Vec3i c = mask.brickCoord(b);
    const Vec3i n = mask.bricks();
    for (int axis = 0; axis < 3; ++axis)
        for (int d = -1; d <= 1; d += 2) {
            Vec3i q = c;
            q[axis] += d;
            if (q[axis] < 0 || q[axis] >= n[axis]) continue;
            if (flags[size_t(mask.brickIndex(q.x, q.y, q.z))] & bits) return true;
        }
    return false;
}

// Substeps and per-substep alpha = D dt_sub / h^2 for an explicit diffusion of dt seconds.
void diffusionSubsteps(float diffusion, float dt, float h, int cap, int* steps, float* alpha,
                       bool* capHit) {
    const float total = diffusion * dt / (h * h);
    if (!(total > 0.0f)) {
        *steps = 0;
        *alpha = 0.0f;
        return;
    }
    const float need = std::ceil(total / kMaxAlpha);
    if (need > float(cap)) {
        *steps = cap;
        *alpha = kMaxAlpha;  // the diffusivity is reduced to what `cap` sub-steps allow
        *capHit = true;
    } else {
        *steps = std::max(1, int(need));
        *alpha = total / float(*steps);
    }
}

// Marks kWork on the bricks that `bits` (on themselves or a face neighbour) says need a pass.
void markWork(const BrickMask& mask, ChemScratch* s, uint8_t bits) {
    for (int64_t b : s->bricks) {
        if (nearFlag(mask, s->brickFlags, b, bits)) s->brickFlags[size_t(b)] |= kWork;
        else s->brickFlags[size_t(b)] &= uint8_t(~kWork);
    }
}

void zeroBrick(const BrickMask& mask, int64_t b, ScalarGrid* g) {
    const BrickRange r = rangeOf(mask, b);
    for (int k = r.lo.z; k < r.hi.z; ++k)
        for (int j = r.lo.y; j < r.hi.y; ++j)
            for (int i = r.lo.x; i < r.hi.x; ++i) g->at(i, j, k) = 0.0f;
}

int64_t carryTarget(const LevelSet& after, int i, int j, int k);

// The film cell at the surface next to interface cell (i, j, k) where a bath's reaction there
// takes its temperature from and leaves its heat (3b-3c): the hottest of the film cells nearest
// to the points 0.25, 0.75 and 1.25 h out from the surface along the normal (the liquid across
// the film; the hottest, so a hot spot keeps heating itself while the surface recedes through
// it, as the film cells did when they reacted on their own); failing those, the cell the acid
// carry would send the cell's contents to; -1 when there is none.
int64_t bathReactionCell(const LevelSet& ls, const ScalarGrid& temp, int i, int j, int k) {
    const ScalarGrid& phi = ls.phi;
    const float h = ls.spacing();
    const float p = phi.at(i, j, k) / h;  // cells
    Vec3 g = gradientAt(phi, i, j, k);
    const float len = glm::length(g);
    int64_t best = -1;
    if (len > 0.5f) {
        g /= len;
        const Vec3i size = ls.shape().size;
        for (float out : {0.25f, 0.75f, 1.25f}) {
            const Vec3 q = Vec3(float(i), float(j), float(k)) + (out - p) * g;
            const Vec3i c(glm::floor(q + 0.5f));
            if (c.x < 0 || c.y < 0 || c.z < 0 || c.x >= size.x || c.y >= size.y || c.z >= size.z) continue;
            const int64_t idx = phi.index(c.x, c.y, c.z);
            if (!isAcidShell(phi[idx], h)) continue;
            if (best < 0 || temp[idx] > temp[best]) best = idx;
        }
    }
    return best >= 0 ? best : carryTarget(ls, i, j, k);
}

}  // namespace

void accumulateTally(const ChemTally& add, ChemTally* into) {
    into->acidConsumed += add.acidConsumed;
    into->metalRemoved += add.metalRemoved;
    into->metalRemovedMass += add.metalRemovedMass;
    into->heatReleased += add.heatReleased;
    into->gasProduced += add.gasProduced;
    into->acidDeposited += add.acidDeposited;
    into->acidFromBath += add.acidFromBath;
    into->acidFromLiquid += add.acidFromLiquid;
    into->geometryMassRemoved += add.geometryMassRemoved;
    into->reactingCells += add.reactingCells;
}

std::string validateMaterial(const Material& m) {
    std::ostringstream e;
    auto in = [](float v, float lo, float hi) { return std::isfinite(v) && v >= lo && v <= hi; };
    if (!(in(m.density, 0.0f, 3e4f) && m.density > 0.0f))
        e << "Material.density: expected kg/m^3 in (0, 3e4], got " << m.density << "\n";
    if (!(in(m.molarMass, 0.0f, 1.0f) && m.molarMass > 0.0f))
        e << "Material.molarMass: expected kg/mol in (0, 1], got " << m.molarMass << "\n";
    if (!in(m.arrheniusA, 0.0f, 1e9f))
        e << "Material.arrheniusA: expected 1/s in [0, 1e9], got " << m.arrheniusA << "\n";
    if (!in(m.arrheniusB, 0.0f, 1e5f))
        e << "Material.arrheniusB: expected K in [0, 1e5], got " << m.arrheniusB << "\n";
    if (!in(m.heatCapacity, 1e3f, 1e8f))
        e << "Material.heatCapacity: expected J/(m^3 K) in [1e3, 1e8], got " << m.heatCapacity
          << "\n";
    if (!in(m.reactionHeat, -1e7f, 1e7f))
        e << "Material.reactionHeat: expected J/mol in [-1e7, 1e7], got " << m.reactionHeat << "\n";
    if (!(in(m.acidPerSolid, 0.0f, 100.0f) && m.acidPerSolid > 0.0f))
        e << "Material.acidPerSolid: expected mol/mol in (0, 100], got " << m.acidPerSolid << "\n";
    if (!in(m.gasPerSolid, 0.0f, 100.0f))
        e << "Material.gasPerSolid: expected mol/mol in [0, 100], got " << m.gasPerSolid << "\n";
    return e.str();
}

std::string validateChemistrySettings(const ChemistrySettings& s) {
    std::ostringstream e;
    auto in = [](float v, float lo, float hi) { return std::isfinite(v) && v >= lo && v <= hi; };
    if (!in(s.acidDiffusion, 0.0f, 1e-2f))
        e << "ChemistrySettings.acidDiffusion: expected m^2/s in [0, 1e-2], got "
          << s.acidDiffusion << "\n";
    if (!in(s.heatDiffusion, 0.0f, 1e-2f))
        e << "ChemistrySettings.heatDiffusion: expected m^2/s in [0, 1e-2], got "
          << s.heatDiffusion << "\n";
    if (!in(s.heatLossRate, 0.0f, 1e3f))
        e << "ChemistrySettings.heatLossRate: expected 1/s in [0, 1e3], got " << s.heatLossRate
          << "\n";
    if (!in(s.ambientTemperature, 1.0f, 1e4f))
        e << "ChemistrySettings.ambientTemperature: expected K in [1, 1e4], got "
          << s.ambientTemperature << "\n";
    if (!(std::isfinite(s.maxTemperature) && s.maxTemperature >= s.ambientTemperature))
        e << "ChemistrySettings.maxTemperature: expected K >= ambientTemperature, got "
          << s.maxTemperature << "\n";
    if (!in(s.gasVentRate, 0.0f, 1e3f))
        e << "ChemistrySettings.gasVentRate: expected 1/s in [0, 1e3], got " << s.gasVentRate
          << "\n";
    if (s.maxDiffusionSubsteps < 1 || s.maxDiffusionSubsteps > 1000)
        e << "ChemistrySettings.maxDiffusionSubsteps: expected [1, 1000], got "
          << s.maxDiffusionSubsteps << "\n";
    if (!(in(s.filmThickness, 0.0f, 1.0f) && s.filmThickness > 0.0f))
        e << "ChemistrySettings.filmThickness: expected m in (0, 1], got " << s.filmThickness
          << "\n";
    if (!(in(s.heatFilmThickness, 0.0f, 1.0f) && s.heatFilmThickness > 0.0f))
        e << "ChemistrySettings.heatFilmThickness: expected m in (0, 1], got " << s.heatFilmThickness
          << "\n";
    if (s.acidSubsteps < 1 || s.acidSubsteps > 16)
        e << "ChemistrySettings.acidSubsteps: expected [1, 16], got " << s.acidSubsteps << "\n";
    if (!(in(s.heatConductionLength, 0.0f, 1.0f) && s.heatConductionLength > 0.0f))
        e << "ChemistrySettings.heatConductionLength: expected m in (0, 1], got "
          << s.heatConductionLength << "\n";
    if (!in(s.maxSurfaceSpeed, 0.0f, 1e3f))
        e << "ChemistrySettings.maxSurfaceSpeed: expected m/s in [0, 1e3], got " << s.maxSurfaceSpeed
          << "\n";
    if (!in(s.speedSmoothing, 0.0f, 1.0f))
        e << "ChemistrySettings.speedSmoothing: expected m in [0, 1], got " << s.speedSmoothing << "\n";
    if (!in(s.liquidHeatCapacity, 1e3f, 1e8f))
        e << "ChemistrySettings.liquidHeatCapacity: expected J/(m^3 K) in [1e3, 1e8], got "
          << s.liquidHeatCapacity << "\n";
    if (!in(s.redistanceCells, 0.0f, 2.0f))
        e << "ChemistrySettings.redistanceCells: expected cells in [0, 2], got "
          << s.redistanceCells << "\n";
    return e.str();
}

void noteListedWrite(const BrickMask& bricks, const Vec3i& lo, const Vec3i& hi, ChemGrids* chem) {
    ++chem->version;
    const Vec3i blo = glm::max(lo, Vec3i(0)) / kBrickSize;
    const Vec3i bhi = glm::min(hi / kBrickSize, bricks.bricks() - 1);
    if (glm::any(glm::lessThan(bhi, blo))) {
        ++chem->listedWrites;  // no cell of the grid
        return;
    }
    const Vec3i span = bhi - blo + 1;
    constexpr size_t kMaxListed = size_t(1) << 16;
    if (chem->writtenBricks.size() + size_t(span.x) * size_t(span.y) * size_t(span.z) > kMaxListed)
        return;  // unlisted: the next stepChemistry scans every brick
    ++chem->listedWrites;
    for (int k = blo.z; k <= bhi.z; ++k)
        for (int j = blo.y; j <= bhi.y; ++j)
            for (int i = blo.x; i <= bhi.x; ++i) chem->writtenBricks.push_back(bricks.brickIndex(i, j, k));
}

void resetChemGrids(const GridShape& shape, const ChemistrySettings& settings, bool withGas,
                    ChemGrids* chem) {
    ++chem->version;
    chem->acid.reset(shape, 0.0f);
    chem->temperature.reset(shape, settings.ambientTemperature);
    if (withGas) chem->gas.reset(shape, 0.0f);
    else chem->gas = ScalarGrid();
}

double computeMoles(const ScalarGrid& c) {
    const double v = double(c.spacing()) * c.spacing() * c.spacing();
    double sum = 0.0;
    for (float x : c.data()) sum += double(x);
    return sum * v;
}

std::string checkChemistry(const ChemGrids& chem, const LevelSet& ls, double strayTolerance) {
    std::ostringstream e;
    if (!(chem.acid.shape() == ls.shape())) e << "acid grid shape differs from the level set\n";
    if (!(chem.temperature.shape() == ls.shape()))
        e << "temperature grid shape differs from the level set\n";
    const bool gas = chem.gas.cellCount() > 0;
    if (gas && !(chem.gas.shape() == ls.shape())) e << "gas grid shape differs from the level set\n";
    if (!e.str().empty()) return e.str();
    const float h = ls.spacing();
    const double v = double(h) * h * h;
    int64_t badAcid = 0, badT = 0, badGas = 0;
    double stray = 0.0;
    for (int64_t n = 0; n < ls.phi.cellCount(); ++n) {
        const float a = chem.acid[n], t = chem.temperature[n];
        if (!std::isfinite(a) || a < 0.0f) ++badAcid;
        else if (a > 0.0f && !isAcidShell(ls.phi[n], h)) stray += double(a) * v;
        if (!std::isfinite(t) || t <= 0.0f) ++badT;
        if (gas && (!std::isfinite(chem.gas[n]) || chem.gas[n] < 0.0f)) ++badGas;
    }
    if (badAcid) e << badAcid << " acid cells are negative or not finite\n";
    if (badT) e << badT << " temperature cells are not positive or not finite\n";
    if (badGas) e << badGas << " gas cells are negative or not finite\n";
    if (stray > strayTolerance) e << stray << " mol of acid lie outside the film\n";
    return e.str();
}

namespace {

// Books one cell's reaction into a tally: `acid` mol of HCl consumed, `metal` mol of metal
// reacted (eq 15), and the products' heat (eq 17) and gas. The film, the bath and the liquid book
// alike; each adds where its acid came from.
void bookReaction(double acid, double metal, const ReactionProducts& made, ChemTally* t) {
    t->acidConsumed += acid;
    t->metalRemoved += metal;
    t->heatReleased += made.heat;
    t->gasProduced += made.gas;
    ++t->reactingCells;
}

// One stepChemistry call: its inputs, the grids and the constants every stage reads. The stages
// are the paper's equations; the brick bookkeeping (which bricks hold acid, heat or gas, which
// reacted, the quiet skip, the kept flags) lives in ChemScratch and the helpers below.
struct ChemPass {
    ChemPass(const Material& material_, const ChemistrySettings& settings_, const ScalarGrid& density_,
             const LevelSet& ls_, float dt_, ChemGrids* chem_, ChemScratch* s_, ChemLedger* ledger_)
        : material(material_), settings(settings_), density(density_), ls(ls_), dt(dt_), chem(chem_),
          s(*s_), ledger(ledger_), shape(ls_.shape()), mask(ls_.bricks), brickCount(mask.brickCount()),
          withGas(chem_->gas.cellCount() > 0), h(shape.spacing), cellVolume(double(h) * h * h),
          ta(settings_.ambientTemperature), phi(ls_.phi), n(shape.size), sy(n.x), sz(int64_t(n.x) * n.y),
          acid(chem_->acid), temp(chem_->temperature), flags(s_->brickFlags) {
        acidData = acid.data().data();
        tempData = temp.data().data();
        gasData = withGas ? chem->gas.data().data() : nullptr;
        // The film's loss per unit area (docs/corrosion-model.md, "Heat"): Newton cooling at
        // heatLossRate plus conduction into the metal, C kappa (T - Ta) / L per m^2 over the
        // film's C delta_T, both exact over the step.
        cooling = std::exp(-(double(settings.heatLossRate) +
                             double(settings.heatDiffusion) /
                                 (double(settings.heatFilmThickness) * double(settings.heatConductionLength))) *
                           double(dt));
        vent = std::exp(-settings.gasVentRate * dt);
#ifdef CORRODE_MUTANT_ARRHENIUS_B_IGNORED
        arrA = material.arrheniusA, arrB = 0.0f;  // mutant: Arrhenius B ignored
#else
        arrA = material.arrheniusA, arrB = material.arrheniusB;
#endif
        // J/K per film cell: the film's heat capacity per unit area, C delta_T, spread over the
        // grid's film of thickness kAcidShellCells h (the film cells' volume per unit area).
        heatCapacity = double(material.heatCapacity) * cellVolume * double(settings.heatFilmThickness) /
                       (double(kAcidShellCells) * double(h));
        molarMass = material.molarMass;
        nuAcid = material.acidPerSolid;  // eq 16's 2 for Mg
        maxT = settings.maxTemperature;
        // Bath coverage (holdBath): the covered film holds sigma_b / L, L = kAcidShellCells h (the
        // grid film's thickness), of which only acid above that reacts through the film; the bath's
        // own reaction is per unit area of the covered surface (below).
        withBath = !chem->bathBricks.empty() && chem->bath.shape() == shape;
        bathData = withBath ? chem->bath.data().data() : nullptr;
        invFilm = 1.0f / (kAcidShellCells * h);
    }

    void sizeScratch(ScalarGrid* normalSpeed);  // to this level set's grid and bricks
    bool quietSkip();            // nothing to do since the last call found so (ChemScratch::quiet)
    void retireBricks(ScalarGrid* normalSpeed);  // the last call's bricks, and this call's list
    void scanBricks();           // 0. per-brick flags, non-finite values repaired
    void diffuseAcid();          // 1. dC/dt = D lap C in the film
    void diffuseHeat();          // 2. dT/dt = kappa lap T - lambda (T - Ta)
    void reactInFilm();          // 3. eqs 13-17 in the film cells, then cooling and venting
    void reactUnderBath();       // 3b. r_A = k sigma_b per unit area under a bath
    void bathHeatAndGas();       // 3c. the bath's heat and gas into the film at the surface
    void bookLiquidReaction();   // 3d. the liquid's reaction (World's liquid mode)
    void endBathCoverage();      // the bath's coverage holds for this step only
    void interfaceSpeed(ScalarGrid* normalSpeed);  // 4. F = (mass per area) / (rho dt)
    void finish();               // brick lists, kept flags, quiet state, the ledger

    // The film cell at the surface next to interface cell (i, j, k) (index c, brick b) that the
    // bath's and the liquid's heat and gas go to (bathReactionCell), and its brick (*tb); the
    // cell itself when there is none or it lies in a brick that is not Active.
    int64_t surfaceTarget(int i, int j, int k, int64_t c, int64_t b, int64_t* tb) const;

    const Material& material;
    const ChemistrySettings& settings;
    const ScalarGrid& density;
    const LevelSet& ls;
    const float dt;
    ChemGrids* const chem;
    ChemScratch& s;
    ChemLedger* const ledger;
    const GridShape& shape;
    const BrickMask& mask;
    const int64_t brickCount;
    const bool withGas;
    const float h;
    const double cellVolume;
    const float ta;  // K, ambient
    const ScalarGrid& phi;
    const Vec3i n;
    const int64_t sy, sz;
    ScalarGrid& acid;
    ScalarGrid& temp;
    std::vector<uint8_t>& flags;
    float* acidData = nullptr;
    float* tempData = nullptr;
    float* gasData = nullptr;
    int64_t slots = 0;            // bricks of this call (ChemScratch::bricks)
    uint64_t activeHash = 0;      // of the Active brick indices (the quiet skip's key)
    float cooling = 1.0f;         // exp(-lambda dt): Newton cooling over the step
    float vent = 1.0f;            // exp(-gasVentRate dt)
    // The reaction's constants (step 3).
    float arrA = 0.0f, arrB = 0.0f;  // Arrhenius A (1/s), B (K), eq 14
    double heatCapacity = 0.0;    // J/K per cell
    double molarMass = 0.0;       // kg/mol
    float nuAcid = 0.0f;          // eq 16's 2 for Mg
    float maxT = 0.0f;            // K
    bool withBath = false;
    const float* bathData = nullptr;
    float invFilm = 0.0f;         // 1 / m
    ChemStepResult result;
};

bool ChemPass::quietSkip() {
    // Quiet skip (ChemScratch::quiet): nothing to react, diffuse or cool, and nothing has
    // touched the grids or moved the band since the last call found so.
    activeHash = 1469598103934665603ull;  // FNV-1a over the Active brick indices
    for (int64_t b = 0; b < brickCount; ++b)
        if (mask.active(b)) activeHash = (activeHash ^ uint64_t(b)) * 1099511628211ull;
    if (s.quiet && s.quietVersion == chem->version && s.quietActiveHash == activeHash &&
        s.quietPhi == ls.phi.data().data()) {
        s.wetBricks.clear();
        s.speedBricks.clear();
        if (ledger) ledger->step = ChemTally{};
        return true;
    }
    s.quiet = false;
    return false;
}

void ChemPass::sizeScratch(ScalarGrid* normalSpeed) { prepareChemScratch(ls, normalSpeed, &s); }

void ChemPass::retireBricks(ScalarGrid* normalSpeed) {
    // Retire the previous call's bricks (keeps the invariants of brickFlags and reacted), and
    // clear the speed on bricks that left the band.
    for (int64_t b : s.bricks) {
        if (s.brickFlags[size_t(b)] & kReacted) zeroBrick(mask, b, &s.reacted);
        if (!mask.active(b)) zeroBrick(mask, b, normalSpeed);
        s.brickFlags[size_t(b)] = 0;
        s.speedBox[size_t(b)] = CellBox{};
    }
    s.bricks.clear();
    for (int64_t b = 0; b < brickCount; ++b)
        if (mask.active(b)) s.bricks.push_back(b);
    slots = int64_t(s.bricks.size());
    s.partial.assign(size_t(slots), ChemTally{});
    s.partialSpeed.assign(size_t(slots), 0.0f);
    s.slotRepaired.assign(size_t(slots), 0);
}

void ChemPass::scanBricks() {
    // 0. Per-brick flags, and repair of non-finite values (flagged, never thrown). Bricks whose
    //    flags were kept from the last call and that nothing has written since are not read.
    if (s.keptFlags.size() != size_t(brickCount)) {
        s.keptFlags.assign(size_t(brickCount), 0);
        s.carried.assign(size_t(brickCount), 0);
        s.keptBricks.clear();
        s.keptValid = false;
    }
    // Every write since the kept flags were taken is a listed one (ChemGrids::writtenBricks):
    // those bricks are read again, like the carried ones.
    const bool onlyListed = chem->version - s.keptVersion == chem->listedWrites - s.keptListed;
    const bool useKept = s.keptValid && onlyListed && s.keptPhi == ls.phi.data().data() &&
                         s.keptCalls < kFullScanCalls;
    s.keptCalls = useKept ? s.keptCalls + 1 : 0;
    if (useKept)
        for (int64_t b : chem->writtenBricks)
            if (b >= 0 && b < brickCount) s.carried[size_t(b)] = 1;
    forBricks(s.bricks, mask, [&](int64_t slot, int64_t b, const Vec3i& lo, const Vec3i& hi) {
        s.slotRepaired[size_t(slot)] = 0;
        if (useKept && (s.keptFlags[size_t(b)] & kKept) && !s.carried[size_t(b)]) {
            flags[size_t(b)] = uint8_t(s.keptFlags[size_t(b)] & (kHasAcid | kWarm | kHasGas));
            return;
        }
        bool anyAcid = false, anyWarm = false, anyGas = false, bad = false;
        const int len = hi.x - lo.x;
        for (int k = lo.z; k < hi.z; ++k)
            for (int j = lo.y; j < hi.y; ++j) {
                const int64_t row = acid.index(lo.x, j, k);
                const float* a = acidData + row;
                const float* t = tempData + row;
                forRowCells(len, [&](int x) {
                    anyAcid |= a[x] > 0.0f;
                    anyWarm |= t[x] != ta;
                    // NaN fails both comparisons, +-Inf the second.
                    bad |= !(a[x] >= 0.0f && a[x] <= kFloatMax) | !(t[x] > 0.0f && t[x] <= kFloatMax);
                });
                if (gasData) {
                    const float* g = gasData + row;
                    forRowCells(len, [&](int x) {
                        anyGas |= g[x] > 0.0f;
                        bad |= !(g[x] >= 0.0f && g[x] <= kFloatMax);
                    });
                }
            }
        bool repaired = false;
        if (bad) {  // rare: repair, then recompute the flags of this brick
            anyAcid = anyWarm = anyGas = false;
            for (int k = lo.z; k < hi.z; ++k)
                for (int j = lo.y; j < hi.y; ++j)
                    for (int i = lo.x; i < hi.x; ++i) {
                        const int64_t c = acid.index(i, j, k);
                        float& a = acid[c];
                        if (!(a >= 0.0f && a <= kFloatMax)) {
                            repaired |= !std::isfinite(a);
                            a = 0.0f;
                        }
                        float& t = temp[c];
                        if (!(t > 0.0f && t <= kFloatMax)) {
                            repaired = true;
                            t = ta;
                        }
                        if (gasData && !(gasData[c] >= 0.0f && gasData[c] <= kFloatMax))
                            gasData[c] = 0.0f;
                        anyAcid |= a > 0.0f;
                        anyWarm |= t != ta;
                        anyGas |= gasData && gasData[c] > 0.0f;
                    }
        }
        flags[size_t(b)] = uint8_t((anyAcid ? kHasAcid : 0) | (anyWarm ? kWarm : 0) |
                                   (anyGas ? kHasGas : 0));
        s.slotRepaired[size_t(slot)] = repaired;
    });
    for (uint8_t r : s.slotRepaired) result.nonFinite |= r != 0;
}

void ChemPass::diffuseAcid() {
    // 1. Acid diffusion in the film: dC/dt = D lap C between 6-adjacent film cells, no flux
    //    elsewhere. Each face flux alpha (C_j - C_i) enters i and leaves j, so the sum is kept.
    float alpha = 0.0f;
    diffusionSubsteps(settings.acidDiffusion, dt, h, settings.maxDiffusionSubsteps,
                      &result.acidSubsteps, &alpha, &result.diffusionCapHit);
    for (int step = 0; step < result.acidSubsteps; ++step) {
        markWork(mask, &s, kHasAcid);
        forBricks(s.bricks, mask, [&](int64_t, int64_t b, const Vec3i& lo, const Vec3i& hi) {
            if (!(flags[size_t(b)] & kWork)) return;
            const float* const phiData = phi.data().data();
            const float film = kAcidShellCells * h;
            float* const tmp = s.tmp.data().data();
            for (int k = lo.z; k < hi.z; ++k)
                for (int j = lo.y; j < hi.y; ++j) {
                    const int64_t row = acid.index(lo.x, j, k);
                    if (hi.x - lo.x == kBrickSize) {
                        // A full row: the film cells by bit masks (neighbours within the grid).
                        const uint32_t mc = filmBits8(phiData + row, film);
                        if (mc == 0) continue;
                        const FilmRowMasks m = filmRowMasks(phiData, row, sy, sz, mc, film, lo.x > 0, hi.x < n.x,
                                                            j > 0, j + 1 < n.y, k > 0, k + 1 < n.z);
                        filmStencilRow8(acidData + row, tmp + row, sy, sz, m, alpha);
                        continue;
                    }
                    if (!rowHasFilm(phiData + row, hi.x - lo.x, h)) continue;
                    for (int i = lo.x; i < hi.x; ++i) {
                        const int64_t c = acid.index(i, j, k);
                        if (!isAcidShell(phi[c], h)) continue;
                        const float ac = acid[c];
                        float sum = 0.0f;
                        if (i > 0 && isAcidShell(phi[c - 1], h)) sum += acid[c - 1] - ac;
                        if (i + 1 < n.x && isAcidShell(phi[c + 1], h)) sum += acid[c + 1] - ac;
                        if (j > 0 && isAcidShell(phi[c - sy], h)) sum += acid[c - sy] - ac;
                        if (j + 1 < n.y && isAcidShell(phi[c + sy], h)) sum += acid[c + sy] - ac;
                        if (k > 0 && isAcidShell(phi[c - sz], h)) sum += acid[c - sz] - ac;
                        if (k + 1 < n.z && isAcidShell(phi[c + sz], h)) sum += acid[c + sz] - ac;
                        s.tmp[c] = ac + alpha * sum;
                    }
                }
        });
        forBricks(s.bricks, mask, [&](int64_t, int64_t b, const Vec3i& lo, const Vec3i& hi) {
            if (!(flags[size_t(b)] & kWork)) return;
            bool any = false;
            const float* const phiData = phi.data().data();
            const float* const tmp = s.tmp.data().data();
            const float film = kAcidShellCells * h;
            for (int k = lo.z; k < hi.z; ++k)
                for (int j = lo.y; j < hi.y; ++j) {
                    const int64_t row = acid.index(lo.x, j, k);
                    // Branch-free: the film cells take the new value, the others keep theirs.
                    if (hi.x - lo.x == kBrickSize) {
                        any |= acidCommitRow8(phiData + row, tmp + row, acidData + row, film);
                        continue;
                    }
                    forRowCells(hi.x - lo.x, [&](int x) {
                        const float p = phiData[row + x];
                        const bool shell = (p > 0.0f) & (p <= film);
                        const float v = shell ? std::max(tmp[row + x], 0.0f) : acidData[row + x];
                        acidData[row + x] = v;
                        any |= v > 0.0f;
                    });
                }
            if (any) flags[size_t(b)] |= kHasAcid;
            else flags[size_t(b)] &= uint8_t(~kHasAcid);
        });
    }
}

void ChemPass::diffuseHeat() {
    // 2. Heat diffusion over the Active bricks (solid and liquid), insulated at their edge, then
    //    Newton cooling towards ambient: dT/dt = kappa lap T - lambda (T - Ta).
    float alpha = 0.0f;
    diffusionSubsteps(settings.heatDiffusion, dt, h, settings.maxDiffusionSubsteps,
                      &result.heatSubsteps, &alpha, &result.diffusionCapHit);
    for (int step = 0; step < result.heatSubsteps; ++step) {
        // The last sub-step's commit also cools the bricks without acid (nothing reacts there
        // before step 3 would cool them): the same arithmetic in one pass instead of two, with
        // the snap of a brick without acid (kIdleSnapKelvin).
        const bool coolHere = step + 1 == result.heatSubsteps && cooling != 1.0f;
        markWork(mask, &s, kWarm);
        forBricks(s.bricks, mask, [&](int64_t, int64_t b, const Vec3i& lo, const Vec3i& hi) {
            if (!(flags[size_t(b)] & kWork)) return;
            // Neighbours in the same brick are Active; across a face, the neighbour brick's
            // flag (false past the grid border) decides for the whole face.
            const Vec3i bc = mask.brickCoord(b);
            const Vec3i nbr = mask.bricks();
            auto faceActive = [&](int axis, int d) {
                Vec3i q = bc;
                q[axis] += d;
                return q[axis] >= 0 && q[axis] < nbr[axis] && mask.active(mask.brickIndex(q.x, q.y, q.z));
            };
            const bool x0 = faceActive(0, -1), x1 = faceActive(0, 1);
            const bool y0 = faceActive(1, -1), y1 = faceActive(1, 1);
            const bool z0 = faceActive(2, -1), z1 = faceActive(2, 1);
            float* const tmp = s.tmp.data().data();
            const float* const phiData = phi.data().data();
            const float film = kAcidShellCells * h;
            for (int k = lo.z; k < hi.z; ++k)
                for (int j = lo.y; j < hi.y; ++j) {
                    const bool inY0 = j > lo.y || y0, inY1 = j + 1 < hi.y || y1;
                    const bool inZ0 = k > lo.z || z0, inZ1 = k + 1 < hi.z || z1;
                    const int64_t row = temp.index(lo.x, j, k);
                    if (hi.x - lo.x == kBrickSize) {
                        // A full row: every cell keeps its temperature, then the film cells take
                        // the stencil's (by bit masks; neighbours across a face where it is Active).
                        std::memcpy(tmp + row, tempData + row, kBrickSize * sizeof(float));
                        const uint32_t mc = filmBits8(phiData + row, film);
                        if (mc == 0) continue;
                        const FilmRowMasks m =
                            filmRowMasks(phiData, row, sy, sz, mc, film, x0, x1, inY0, inY1, inZ0, inZ1);
                        filmStencilRow8(tempData + row, tmp + row, sy, sz, m, alpha);
                        continue;
                    }
                    if (!rowHasFilm(phiData + row, hi.x - lo.x, h)) {
                        // No film cell: every cell keeps its temperature (as below, cell by cell).
                        forRowCells(hi.x - lo.x, [&](int x) { tmp[row + x] = tempData[row + x]; });
                        continue;
                    }
                    for (int i = lo.x; i < hi.x; ++i) {
                        const int64_t c = temp.index(i, j, k);
                        const float tc = tempData[c];
                        // Heat diffuses along the film only (the film cells, 6-adjacent, like the
                        // acid): the metal and the liquid off the film hold no reaction heat.
                        if (!isAcidShell(phiData[c], h)) {
                            tmp[c] = tc;
                            continue;
                        }
                        float sum = 0.0f;
                        if ((i > lo.x || x0) && isAcidShell(phiData[c - 1], h)) sum += tempData[c - 1] - tc;
                        if ((i + 1 < hi.x || x1) && isAcidShell(phiData[c + 1], h)) sum += tempData[c + 1] - tc;
                        if (inY0 && isAcidShell(phiData[c - sy], h)) sum += tempData[c - sy] - tc;
                        if (inY1 && isAcidShell(phiData[c + sy], h)) sum += tempData[c + sy] - tc;
                        if (inZ0 && isAcidShell(phiData[c - sz], h)) sum += tempData[c - sz] - tc;
                        if (inZ1 && isAcidShell(phiData[c + sz], h)) sum += tempData[c + sz] - tc;
                        tmp[c] = tc + alpha * sum;
                    }
                }
        });
        forBricks(s.bricks, mask, [&](int64_t, int64_t b, const Vec3i& lo, const Vec3i& hi) {
            if (!(flags[size_t(b)] & kWork)) return;
            bool warm = false;
            const float* const tmp = s.tmp.data().data();
            float taRow[kBrickSize];
            std::fill_n(taRow, kBrickSize, ta);
            if (coolHere && !(flags[size_t(b)] & kHasAcid)) {
                for (int k = lo.z; k < hi.z; ++k)
                    for (int j = lo.y; j < hi.y; ++j) {
                        const int64_t row = temp.index(lo.x, j, k);
                        if (hi.x - lo.x == kBrickSize) {
                            warm |= coolRow8(tmp + row, tempData + row, ta, cooling, kIdleSnapKelvin);
                            continue;
                        }
                        forRowCells(hi.x - lo.x, [&](int x) {
                            const float d = (tmp[row + x] - ta) * cooling;  // as in step 3
                            const float t = std::abs(d) < kIdleSnapKelvin ? ta : ta + d;
                            tempData[row + x] = t;
                            warm |= t != ta;
                        });
                    }
                flags[size_t(b)] |= kCooled;
            } else {
                for (int k = lo.z; k < hi.z; ++k)
                    for (int j = lo.y; j < hi.y; ++j) {
                        const int64_t row = temp.index(lo.x, j, k);
                        if (hi.x - lo.x == kBrickSize) {
                            std::memcpy(tempData + row, tmp + row, kBrickSize * sizeof(float));
                            warm |= notEqualBits8(tmp + row, taRow) != 0;
                            continue;
                        }
                        forRowCells(hi.x - lo.x, [&](int x) {
                            tempData[row + x] = tmp[row + x];
                            warm |= tmp[row + x] != ta;
                        });
                    }
            }
            if (warm) flags[size_t(b)] |= kWarm;
            else flags[size_t(b)] &= uint8_t(~kWarm);
        });
    }
}

void ChemPass::reactInFilm() {
    // 3. Reaction in the film (eqs 13-17), then cooling and gas venting, brick by brick.
    if (withBath)
        for (int64_t b : chem->bathBricks)
            if (mask.active(b)) flags[size_t(b)] |= kBath;
    forBricks(s.bricks, mask, [&](int64_t slot, int64_t b, const Vec3i& lo, const Vec3i& hi) {
        uint8_t& f = flags[size_t(b)];
        ChemTally& tally = s.partial[size_t(slot)];
        CellBox& box = s.reactedBox[size_t(b)];
        box = CellBox{};
        const bool bathBrick = (f & kBath) != 0;
        if (f & kHasAcid) {
            bool anyAcid = false;
            for (int k = lo.z; k < hi.z; ++k)
                for (int j = lo.y; j < hi.y; ++j) {
                    // Rows without acid are passed by one branch-free test (their cells would all
                    // be passed by a0 <= 0 below).
                    const float* const arow = acidData + acid.index(lo.x, j, k);
                    bool rowAcid = false;
                    if (hi.x - lo.x == kBrickSize) rowAcid = notNonPositiveBits8(arow) != 0;
                    else forRowCells(hi.x - lo.x, [&](int x) { rowAcid |= !(arow[x] <= 0.0f); });
                    if (!rowAcid) continue;
                    for (int i = lo.x; i < hi.x; ++i) {
                        const int64_t c = acid.index(i, j, k);
                        const float a0 = acid[c];
                        if (a0 <= 0.0f) continue;
                        if (!isAcidShell(phi[c], h)) {
                            anyAcid = true;  // acid off the film stays (carry moves it)
                            continue;
                        }
                        // The part a bath holds here reacts as the bath's (per area, below).
                        const float held = bathBrick ? bathData[c] * invFilm : 0.0f;
                        if (a0 <= held) {
                            anyAcid = true;
                            continue;
                        }
                        const float t = temp[c];
                        const float rate = arrA * std::exp(-arrB / t);   // k, eq 14 (1/s)
                        float e1 = (a0 - held) * std::exp(-nuAcid * rate * dt);  // eq 16, exact
                        if (e1 < kAcidCutoff) e1 = 0.0f;  // the tail reacts completely
                        const float a1 = held + e1;
                        anyAcid |= a1 > 0.0f;
                        if (a1 == a0) continue;
                        acid[c] = a1;
                        const double dAcid = (double(a0) - double(a1)) * cellVolume;  // mol HCl
                        const double dMetal = dAcid / double(nuAcid);  // mol Mg, eqs 12, 15
                        const ReactionProducts made = productsOf(material, dMetal);
                        const double dq = made.heat;  // J, eq 17
                        temp[c] = std::max(std::min(float(double(t) + dq / heatCapacity), maxT), 1.0f);
                        if (withGas) chem->gas[c] += float(made.gas / cellVolume);
                        s.reacted[c] = float(dMetal * molarMass / cellVolume);  // kg/m^3
                        bookReaction(dAcid, dMetal, made, &tally);
                        f |= kReacted | kWarm;
                        if (withGas) f |= kHasGas;
                        box.add(i, j, k);
                    }
                }
            if (!anyAcid) f &= uint8_t(~kHasAcid);
        }
        const bool cooled = (f & kCooled) != 0;
        f &= uint8_t(~kCooled);
        if ((f & kWarm) && cooling != 1.0f && !cooled) {
            bool warm = false;
            for (int k = lo.z; k < hi.z; ++k)
                for (int j = lo.y; j < hi.y; ++j) {
                    float* const row = tempData + temp.index(lo.x, j, k);
                    if (hi.x - lo.x == kBrickSize) {
                        warm |= coolRow8(row, row, ta, cooling, kSnapKelvin);  // in place
                        continue;
                    }
                    forRowCells(hi.x - lo.x, [&](int x) {
                        float& t = row[x];
                        const float d = (t - ta) * cooling;  // exact Newton cooling over dt
                        t = std::abs(d) < kSnapKelvin ? ta : ta + d;
                        warm |= t != ta;
                    });
                }
            if (!warm) f &= uint8_t(~kWarm);
        }
        if (withGas && (f & kHasGas) && vent != 1.0f) {
            bool any = false;
            for (int k = lo.z; k < hi.z; ++k)
                for (int j = lo.y; j < hi.y; ++j)
                    for (int i = lo.x; i < hi.x; ++i) {
                        float& g = chem->gas.at(i, j, k);
                        g *= vent;
                        if (g < 1e-30f) g = 0.0f;
                        any |= g > 0.0f;
                    }
            if (!any) f &= uint8_t(~kHasGas);
        }
    });
}

void ChemPass::reactUnderBath() {
    // 3b. The bath's reaction per unit area of the covered surface: the paper's volumetric rate
    //     (13) integrated across the bath's film of thickness delta,
    //       r_A = k [HCl]_bath delta = k sigma_b   (mol Mg / m^2 / s),
    //     with the surface area carried by the interface cells through the smoothed delta
    //     w(phi) = (1 + cos(pi phi / h)) / (2 h), |phi| < h (a partition of unity along any grid
    //     line: exact area for grid-aligned planes, O(h^2) on curved ones). The bath holds
    //     sigma_b over the step, so the consumption k sigma_b A dt is exact for any dt. The
    //     reaction runs at the temperature of the liquid at the surface: the film cell L(c) that
    //     the acid carry would send the cell to (the film's middle along the normal), and its
    //     heat and gas go there (3c), so a still bath's hot spots heat themselves as the film
    //     cells did (pitting). Per brick in parallel, reading T; chem->bath[c] keeps the mol of
    //     metal reacted at c for 3c.
    const double dtd = double(dt);
    forBricks(s.bricks, mask, [&](int64_t slot, int64_t b, const Vec3i& lo, const Vec3i& hi) {
        uint8_t& f = flags[size_t(b)];
        if (!(f & kBath)) return;
        ChemTally& tally = s.partial[size_t(slot)];
        CellBox& box = s.reactedBox[size_t(b)];
        float* const bathCells = chem->bath.data().data();
        for (int k = lo.z; k < hi.z; ++k)
            for (int j = lo.y; j < hi.y; ++j)
                for (int i = lo.x; i < hi.x; ++i) {
                    const int64_t c = acid.index(i, j, k);
                    const float sb = bathCells[c];
                    if (!(sb > 0.0f)) continue;
                    bathCells[c] = 0.0f;
                    const float p = phi[c];
                    if (!(std::abs(p) < h)) continue;
                    const double w = 0.5 * (1.0 + std::cos(kPi * double(p) / double(h))) / double(h);
                    const double area = w * cellVolume;  // m^2
                    const int64_t target = bathReactionCell(ls, temp, i, j, k);
                    const float t = temp[target >= 0 ? target : c];
                    const double rate = double(arrA) * std::exp(-double(arrB) / double(t));  // eq 14
                    const double dMetal = rate * double(sb) * area * dtd;  // mol Mg, eq 15
                    if (!(dMetal > 0.0)) continue;
                    const ReactionProducts made = productsOf(material, dMetal);
                    const double dAcid = made.acid;  // mol HCl from the bath, eq 16
                    s.reacted[c] += float(dMetal * molarMass / cellVolume);  // kg/m^3
                    bathCells[c] = float(dMetal);
                    bookReaction(dAcid, dMetal, made, &tally);  // heat J, eq 17
                    tally.acidFromBath += dAcid;
                    f |= kReacted;
                    box.add(i, j, k);
                }
    });
}

int64_t ChemPass::surfaceTarget(int i, int j, int k, int64_t c, int64_t b, int64_t* tb) const {
    const int64_t nxy = int64_t(n.x) * n.y;
    int64_t target = bathReactionCell(ls, temp, i, j, k);
    *tb = b;
    if (target >= 0) {
        const int ti = int(target % n.x), tj = int((target / n.x) % n.y), tk = int(target / nxy);
        *tb = mask.brickIndex(ti / kBrickSize, tj / kBrickSize, tk / kBrickSize);
        if (!mask.active(*tb)) target = -1, *tb = b;
    }
    return target < 0 ? c : target;
}

void ChemPass::bathHeatAndGas() {
    // 3c. Heat and gas of 3b into the film cells at the surface, serially in brick and cell
    //     order (the targets may lie in a neighbouring brick).
    for (int64_t b : chem->bathBricks) {
        if (!(flags[size_t(b)] & kBath)) continue;
        flags[size_t(b)] &= uint8_t(~kBath);  // listed twice when two baths cover it
        const BrickRange r = rangeOf(mask, b);
        for (int k = r.lo.z; k < r.hi.z; ++k)
            for (int j = r.lo.y; j < r.hi.y; ++j)
                for (int i = r.lo.x; i < r.hi.x; ++i) {
                    const int64_t c = acid.index(i, j, k);
                    const float dMetal = chem->bath[c];
                    if (!(dMetal > 0.0f)) continue;
                    chem->bath[c] = 0.0f;
                    int64_t tb = b;
                    const int64_t target = surfaceTarget(i, j, k, c, b, &tb);
                    const ReactionProducts made = productsOf(material, double(dMetal));
                    const double dq = made.heat;  // J, eq 17
                    // The heat of the surface under cell c goes into the one film cell at the
                    // surface: the whole film's heat capacity under that area, C delta_T per m^2
                    // (a film cell holds 1 / kAcidShellCells of it, see heatCapacity).
                    const double columnCapacity = heatCapacity * double(kAcidShellCells);
                    temp[target] = std::max(std::min(float(double(temp[target]) + dq / columnCapacity), maxT), 1.0f);
                    flags[size_t(tb)] |= kWarm;
                    if (withGas) {
                        chem->gas[target] += float(made.gas / cellVolume);
                        flags[size_t(tb)] |= kHasGas;
                    }
                }
    }
}

void ChemPass::bookLiquidReaction() {
    // 3d. The liquid's reaction (World's liquid mode, ChemGrids::liquidReacted): the World drew
    //     the acid from the fluid's cells and put the heat into the liquid's temperature; here
    //     the solid reacted is booked like the bath's (tally, reacted mass for the speed) and its
    //     gas goes into the film cell at the surface (bathReactionCell), serially in brick and
    //     cell order.
    if (!chem->liquidBricks.empty() && chem->liquidReacted.shape() == shape) {
        ChemTally liquidTally;
        for (int64_t b : chem->liquidBricks) {
            const BrickRange r = rangeOf(mask, b);
            const bool active = mask.active(b);
            for (int k = r.lo.z; k < r.hi.z; ++k)
                for (int j = r.lo.y; j < r.hi.y; ++j)
                    for (int i = r.lo.x; i < r.hi.x; ++i) {
                        const int64_t c = acid.index(i, j, k);
                        const float dMetal = chem->liquidReacted[c];
                        if (!(dMetal > 0.0f)) continue;
                        chem->liquidReacted[c] = 0.0f;
                        const ReactionProducts made = productsOf(material, double(dMetal));
                        bookReaction(made.acid, double(dMetal), made, &liquidTally);  // heat: in the liquid
                        liquidTally.acidFromLiquid += made.acid;
                        if (!active) continue;  // (the World writes only Active bricks)
                        s.reacted[c] += float(made.mass / cellVolume);  // kg/m^3
                        flags[size_t(b)] |= kReacted;
                        s.reactedBox[size_t(b)].add(i, j, k);
                        if (!withGas) continue;
                        int64_t tb = b;
                        const int64_t target = surfaceTarget(i, j, k, c, b, &tb);
                        chem->gas[target] += float(made.gas / cellVolume);
                        flags[size_t(tb)] |= kHasGas;
                    }
        }
        chem->liquidBricks.clear();
        if (slots > 0) accumulateTally(liquidTally, &s.partial[0]);
        else if (ledger) accumulateTally(liquidTally, &ledger->total);
    }
}

void ChemPass::endBathCoverage() {
    // The bath coverage is for this step only (holdBath sets it again before the next).
    if (withBath) {
        for (int64_t b : chem->bathBricks) {
            zeroBrick(mask, b, &chem->bath);
            if (size_t(b) < flags.size()) flags[size_t(b)] &= uint8_t(~kBath);
        }
    }
    chem->bathBricks.clear();
}

void ChemPass::interfaceSpeed(ScalarGrid* normalSpeed) {
    // 4. Normal speed on the interface cells: the reacted mass per area under the surface point
    //    x - phi n is the integral of `reacted` (kg/m^3) along the normal across the film. With
    //    trilinear samples at spacing h, s = -0.5, 0.5, 1.5, 2.5 h from the surface, the sum is
    //    exact for a grid-aligned plane (hat functions at spacing h sum to one) and covers the
    //    support (-h, 2.5 h) of the film's interpolated values.
    //    F = (mass per area) / (rho dt)  (m/s): the surface recedes by the metal's volume.
    const float invDt = dt > 0.0f ? 1.0f / dt : 0.0f;
    const float floorDensity = material.density;
    const float* const reacted = s.reacted.data().data();
    float* const speedData = normalSpeed->data().data();
    const float* const phiData = phi.data().data();
    const float twoH = 2.0f * phi.spacing();  // gradientAt's span
    // Trilinear sample of `reacted` at continuous index coordinates q (cell centres at integers),
    // all eight corners inside the grid.
    // Here q >= 0 (its corners lie inside), so the truncation is floor (bitwise: float(int(x))
    // == floor(x) for 0 <= x < 2^23), without floor's software sequence (no SSE4.1 baseline).
    auto sampleInside = [&](const Vec3& q) {
        const Vec3i c(int(q.x), int(q.y), int(q.z));
        const Vec3 t = q - Vec3(c);
        const float* p = reacted + (c.x + sy * c.y + sz * c.z);
        const float c00 = p[0] + (p[1] - p[0]) * t.x;
        const float c10 = p[sy] + (p[sy + 1] - p[sy]) * t.x;
        const float c01 = p[sz] + (p[sz + 1] - p[sz]) * t.x;
        const float c11 = p[sz + sy] + (p[sz + sy + 1] - p[sz + sy]) * t.x;
        const float c0 = c00 + (c10 - c00) * t.y, c1 = c01 + (c11 - c01) * t.y;
        return c0 + (c1 - c0) * t.z;
    };
    // The same, clamped at the border (ScalarGrid::sample) where a corner lies outside.
    auto sampleReacted = [&](const Vec3& q) {
        const Vec3 f = glm::floor(q);
        const Vec3i c(f);
        if (c.x < 0 || c.y < 0 || c.z < 0 || c.x + 1 >= n.x || c.y + 1 >= n.y || c.z + 1 >= n.z)
            return s.reacted.sample(shape.origin + (q + 0.5f) * h);  // clamped at the border
        return sampleInside(q);
    };
    // Speed tracking (ChemScratch::trackSpeed): a brick whose F is known to be 0 is not cleared.
    const bool tracked = s.trackSpeed && s.speedTrackedData == speedData &&
                         s.speedMayHold.size() == size_t(brickCount);
    if (!tracked) s.speedMayHold.assign(size_t(brickCount), 1);  // unknown: every brick may hold F
    s.speedTrackedData = s.trackSpeed ? speedData : nullptr;
    forBricks(s.bricks, mask, [&](int64_t slot, int64_t b, const Vec3i& lo, const Vec3i& hi) {
        const int len = hi.x - lo.x;
        const bool clear = s.speedMayHold[size_t(b)] != 0;
        s.speedMayHold[size_t(b)] = 0;  // set again below when F > 0 is written
        // F cleared on the brick: a full brick's rows with a fixed-size clear (inline stores, not
        // one memset call per row of 8 cells).
        if (clear) {
            for (int k = lo.z; k < hi.z; ++k)
                for (int j = lo.y; j < hi.y; ++j) {
                    float* const row = speedData + phi.index(lo.x, j, k);
                    if (len == kBrickSize) std::memset(row, 0, kBrickSize * sizeof(float));
                    else std::memset(row, 0, size_t(len) * sizeof(float));
                }
        }
        s.partialSpeed[size_t(slot)] = 0.0f;
        CellBox& fbox = s.speedBox[size_t(b)];
        fbox = CellBox{};
        // Cells whose normal column can reach a reacted cell: the reacted boxes of this brick
        // and its neighbours, grown by the column's reach, clipped to the brick. The samples lie
        // at (m - 0.5 - phi/h) cells along the unit normal, m = 0..3, |phi| < h: within 3.5
        // cells of the cell along every axis, so their trilinear corners within 4 cells.
        CellBox work;
        forEachBrickAround(mask, b, [&](int64_t q) {
            if (flags[size_t(q)] & kReacted) work.merge(s.reactedBox[size_t(q)]);
        });
        if (work.empty()) return;
        work.lo = glm::max(work.lo - kSpeedReachCells, lo);
        work.hi = glm::min(work.hi + kSpeedReachCells, hi);
        float maxF = 0.0f;
        const int nx = work.hi.x - work.lo.x;
        for (int k = work.lo.z; k < work.hi.z; ++k)
            for (int j = work.lo.y; j < work.hi.y; ++j) {
                // Rows without an interface cell (|phi| < h) are skipped by a branch-free test:
                // most of a brick's rows lie off the surface.
                const float* row = phiData + phi.index(work.lo.x, j, k);
                bool any = false;
                if (nx == kBrickSize) {
                    any = absLessBits8(row, h) != 0;
                } else {
                    for (int i = 0; i < nx; ++i) any |= std::abs(row[i]) < h;
                }
                if (!any) continue;
                const bool innerJK = j > 0 && k > 0 && j + 1 < n.y && k + 1 < n.z;
                const bool farJK = j >= kSpeedReachCells && k >= kSpeedReachCells &&
                                   j + kSpeedReachCells < n.y && k + kSpeedReachCells < n.z;
                for (int i = work.lo.x; i < work.hi.x; ++i) {
                    const int64_t c = phi.index(i, j, k);
                    const float p = phiData[c];
                    if (!(std::abs(p) < h)) continue;  // F stays 0 (cleared above)
                    // gradientAt's central differences, without its border clamps inside.
                    Vec3 g;
                    if (innerJK && i > 0 && i + 1 < n.x)
                        g = Vec3((phiData[c + 1] - phiData[c - 1]) / twoH, (phiData[c + sy] - phiData[c - sy]) / twoH,
                                 (phiData[c + sz] - phiData[c - sz]) / twoH);
                    else
                        g = gradientAt(phi, i, j, k);
                    const float len2 = glm::dot(g, g);
                    if (!(len2 > 1e-12f)) continue;
                    g *= 1.0f / std::sqrt(len2);
                    const Vec3 q{float(i), float(j), float(k)};
                    const float pCells = p / h;
                    float perArea = 0.0f;
                    if (farJK && i >= kSpeedReachCells && i + kSpeedReachCells < n.x) {
                        // Every sample's trilinear corners lie inside the grid (|along| < 3.5).
                        for (int m = 0; m < 4; ++m) perArea += sampleInside(q + (float(m) - 0.5f - pCells) * g);
                    } else {
                        for (int m = 0; m < 4; ++m) perArea += sampleReacted(q + (float(m) - 0.5f - pCells) * g);
                    }
                    perArea *= h;  // kg/m^2
                    if (!(perArea > 0.0f)) continue;
                    const float rho = density[c] > 0.0f ? density[c] : floorDensity;
                    const float speed = perArea / rho * invDt;
                    if (speed > 0.0f) {
                        speedData[c] = speed;
                        maxF = std::max(maxF, speed);
                        fbox.add(i, j, k);
                    }
                }
            }
        s.partialSpeed[size_t(slot)] = maxF;
        if (!fbox.empty()) s.speedMayHold[size_t(b)] = 1;
    });
}

void ChemPass::finish() {
    // Brick lists for corrodeSolid: where acid or gas is, and where F was computed.
    s.wetBricks.clear();
    s.speedBricks.clear();
    for (int64_t b : s.bricks) {
        if (flags[size_t(b)] & (kHasAcid | kHasGas)) s.wetBricks.push_back(b);
        if (!s.speedBox[size_t(b)].empty()) s.speedBricks.push_back(b);
    }

    ChemTally stepTally;
    for (int64_t slot = 0; slot < slots; ++slot) {
        accumulateTally(s.partial[size_t(slot)], &stepTally);
        result.maxSpeed = std::max(result.maxSpeed, s.partialSpeed[size_t(slot)]);
    }
    stepTally.metalRemovedMass = stepTally.metalRemoved * molarMass;
    // Keep this call's final flags for the next call's scan.
    for (int64_t b : s.keptBricks) s.keptFlags[size_t(b)] = 0;
    for (int64_t b : s.bricks)
        s.keptFlags[size_t(b)] = uint8_t(kKept | (flags[size_t(b)] & (kHasAcid | kWarm | kHasGas)));
    s.keptBricks = s.bricks;
    std::fill(s.carried.begin(), s.carried.end(), uint8_t(0));
    s.keptVersion = chem->version;
    s.keptListed = chem->listedWrites;
    chem->writtenBricks.clear();
    s.keptPhi = ls.phi.data().data();
    s.keptValid = !result.nonFinite;
    // Quiet when no brick holds acid, gas or heat and nothing reacted: F is 0 everywhere, and the
    // next call would find the same (unless something writes the grids or the band moves).
    bool quiet = !result.nonFinite && stepTally.reactingCells == 0;
    for (int64_t b : s.bricks) quiet &= (flags[size_t(b)] & (kHasAcid | kHasGas | kWarm | kReacted)) == 0;
    s.quiet = quiet;
    s.quietVersion = chem->version;
    s.quietActiveHash = activeHash;
    s.quietPhi = ls.phi.data().data();
    if (ledger) {
        ledger->step = stepTally;
        accumulateTally(stepTally, &ledger->total);
        ledger->massDebt += stepTally.metalRemovedMass;
    }
}

}  // namespace

void markSpeedActive(const BrickMask& mask, ChemScratch* scratch) {
    if (scratch->speedMayHold.size() != size_t(mask.brickCount())) return dropSpeedTracking(scratch);
    for (int64_t b = 0; b < mask.brickCount(); ++b)
        if (mask.active(b)) scratch->speedMayHold[size_t(b)] = 1;
}

void markSpeedBricks(const std::vector<int64_t>& bricks, ChemScratch* scratch) {
    for (int64_t b : bricks) {
        if (b < 0 || size_t(b) >= scratch->speedMayHold.size()) return dropSpeedTracking(scratch);
        scratch->speedMayHold[size_t(b)] = 1;
    }
}

void prepareChemScratch(const LevelSet& ls, ScalarGrid* normalSpeed, ChemScratch* scratch) {
    ChemScratch& s = *scratch;
    const GridShape& shape = ls.shape();
    const int64_t brickCount = ls.bricks.brickCount();
    if (!(normalSpeed->shape() == shape)) normalSpeed->reset(shape, 0.0f);
    if (!(s.reacted.shape() == shape) || int64_t(s.brickFlags.size()) != brickCount) {
        s.reacted.reset(shape, 0.0f);
        s.tmp.reset(shape, 0.0f);
        s.brickFlags.assign(size_t(brickCount), 0);
        s.reactedBox.assign(size_t(brickCount), CellBox{});
        s.speedBox.assign(size_t(brickCount), CellBox{});
        s.bricks.clear();
    }
}

// The paper's section 5.3 on the film, step by step (ChemPass's stages; chemistry.h).
ChemStepResult stepChemistry(const Material& material, const ChemistrySettings& settings,
                             const ScalarGrid& density, const LevelSet& ls, float dt,
                             ChemGrids* chem, ScalarGrid* normalSpeed, ChemScratch* scratch,
                             ChemLedger* ledger) {
    const GridShape& shape = ls.shape();
    CORRODE_ASSERT(chem->acid.shape() == shape, "acid grid must match the level set");
    CORRODE_ASSERT(chem->temperature.shape() == shape, "temperature grid must match the level set");
    CORRODE_ASSERT(density.shape() == shape, "density grid must match the level set");
    CORRODE_ASSERT(ls.bandCells >= 3.0f, "chemistry needs a band of at least 3 cells");
    CORRODE_ASSERT(dt >= 0.0f, "dt must be >= 0");
    if (chem->gas.cellCount() > 0) CORRODE_ASSERT(chem->gas.shape() == shape, "gas grid must match the level set");

    ChemPass pass(material, settings, density, ls, dt, chem, scratch, ledger);
    pass.sizeScratch(normalSpeed);
    if (pass.quietSkip()) return pass.result;
    pass.retireBricks(normalSpeed);
    pass.scanBricks();          // 0. which bricks hold acid, heat, gas
    pass.diffuseAcid();         // 1. acid spreads along the film
    pass.diffuseHeat();         // 2. heat spreads and is lost to the ambient
    pass.reactInFilm();         // 3. the film reacts: eqs 13-17
    if (pass.withBath) {
        pass.reactUnderBath();  // 3b. a bath reacts per unit area
        pass.bathHeatAndGas();  // 3c. its heat and gas into the film
    }
    pass.bookLiquidReaction();  // 3d. the liquid's reaction (liquid mode)
    pass.endBathCoverage();
    pass.interfaceSpeed(normalSpeed);  // 4. F on the interface cells
    pass.finish();
    return pass.result;
}



double depositAcid(const Vec3& localPoint, float radius, double moles, const LevelSet& ls,
                   ChemGrids* chem, ChemLedger* ledger) {
    CORRODE_ASSERT(chem->acid.shape() == ls.shape(), "acid grid must match the level set");
    if (!(moles > 0.0) || !std::isfinite(localPoint.x + localPoint.y + localPoint.z)) return 0.0;
    const GridShape& shape = ls.shape();
    const float h = shape.spacing;
    const float r = std::max(radius, kAcidShellCells * h);
    const float sigma = 0.5f * r;
    const Vec3 g = shape.toIndex(localPoint);
    const float rc = r / h;
    const Vec3i lo = glm::max(Vec3i(glm::floor(g - rc)), Vec3i(0));
    const Vec3i hi = glm::min(Vec3i(glm::ceil(g + rc)), shape.size - 1);
    noteListedWrite(ls.bricks, lo, hi, chem);  // the acid written below lies in [lo, hi]
    auto weight = [&](int i, int j, int k) {
        if (!isAcidShell(ls.phi.at(i, j, k), h)) return 0.0;
        const Vec3 d = shape.cellCenter(i, j, k) - localPoint;
        const float d2 = glm::dot(d, d);
        if (d2 > r * r) return 0.0;
        return std::exp(-double(d2) / (2.0 * double(sigma) * sigma));
    };
    double total = 0.0;
    for (int k = lo.z; k <= hi.z; ++k)
        for (int j = lo.y; j <= hi.y; ++j)
            for (int i = lo.x; i <= hi.x; ++i) total += weight(i, j, k);
    if (!(total > 0.0)) return 0.0;
    const double cellVolume = double(h) * h * h;
    const double perWeight = moles / (total * cellVolume);  // mol/m^3 per unit weight
    double deposited = 0.0;
    for (int k = lo.z; k <= hi.z; ++k)
        for (int j = lo.y; j <= hi.y; ++j)
            for (int i = lo.x; i <= hi.x; ++i) {
                const double w = weight(i, j, k);
                if (w <= 0.0) continue;
                float& a = chem->acid.at(i, j, k);
                const float before = a;
                a = float(double(a) + w * perWeight);
                deposited += (double(a) - double(before)) * cellVolume;
            }
    if (ledger) ledger->total.acidDeposited += deposited;
    return deposited;
}

namespace {

// The film cell (after.phi) where an orphan at (i, j, k) goes, or -1.
int64_t carryTarget(const LevelSet& after, int i, int j, int k) {
    const GridShape& shape = after.shape();
    const ScalarGrid& phi = after.phi;
    const float h = shape.spacing;
    const float p = phi.at(i, j, k);
    int64_t best = -1;
    float bestD2 = 0.0f;
    auto consider = [&](int a, int b, int c, const Vec3& target) {
        if (!shape.contains(a, b, c) || !isAcidShell(phi.at(a, b, c), h)) return;
        const Vec3 d = shape.cellCenter(a, b, c) - target;
        const float d2 = glm::dot(d, d);
        if (best < 0 || d2 < bestD2) {
            best = phi.index(a, b, c);
            bestD2 = d2;
        }
    };
    const Vec3 x = shape.cellCenter(i, j, k);
    Vec3 g = gradientAt(phi, i, j, k);
    const float len = glm::length(g);
    if (std::abs(p) < after.bandWidth() && len > 0.5f) {
        // Project to the middle of the film along the normal.
        const Vec3 target = x - (p - 0.5f * kAcidShellCells * h) * (g / len);
        const Vec3i c = Vec3i(glm::floor(shape.toIndex(target) + 0.5f));
        for (int dz = -1; dz <= 1; ++dz)
            for (int dy = -1; dy <= 1; ++dy)
                for (int dx = -1; dx <= 1; ++dx) consider(c.x + dx, c.y + dy, c.z + dz, target);
        if (best >= 0) return best;
    }
    for (int r = 1; r <= 4 && best < 0; ++r)
        for (int dz = -r; dz <= r; ++dz)
            for (int dy = -r; dy <= r; ++dy)
                for (int dx = -r; dx <= r; ++dx) consider(i + dx, j + dy, k + dz, x);
    return best;
}

}  // namespace

double carryAcidWithInterface(const LevelSet& before, const LevelSet& after, ChemGrids* chem,
                              ChemScratch* scratch) {
    const GridShape& shape = after.shape();
    CORRODE_ASSERT(chem->acid.shape() == shape, "acid grid must match the level set");
    CORRODE_ASSERT(before.bricks.brickCount() == after.bricks.brickCount(),
                   "before and after must have the same grid");
    thread_local ChemScratch localScratch;
    ChemScratch& s = scratch ? *scratch : localScratch;
    s.carryBricks.clear();
    for (int64_t b = 0; b < after.bricks.brickCount(); ++b)
        if (before.bricks.active(b) || after.bricks.active(b)) s.carryBricks.push_back(b);
    return carryAcidOnBricks(after, chem, &s);
}

double carryAcidOnBricks(const LevelSet& after, ChemGrids* chem, ChemScratch* scratch,
                         const ChemistrySettings* heat) {
    const GridShape& shape = after.shape();
    CORRODE_ASSERT(chem->acid.shape() == shape, "acid grid must match the level set");
    ChemScratch& s = *scratch;
    const bool withGas = chem->gas.cellCount() > 0;
    const float h = shape.spacing;
    const BrickMask& mask = after.bricks;
    const int64_t slots = int64_t(s.carryBricks.size());
    s.carryCount.assign(size_t(slots) + 1, 0);

    auto orphan = [&](int64_t c) {
        const bool has = chem->acid[c] > 0.0f || (withGas && chem->gas[c] > 0.0f);
        return has && !isAcidShell(after.phi[c], h);
    };
    // Count, then fill per brick at fixed offsets, so the move list is in brick order whatever
    // the thread count.
    forBricks(s.carryBricks, mask, [&](int64_t slot, int64_t, const Vec3i& lo, const Vec3i& hi) {
        // orphan(c) for every cell, branch-free per row (the same count).
        int64_t count = 0;
        const float* const acidData = chem->acid.data().data();
        const float* const gasData = withGas ? chem->gas.data().data() : nullptr;
        const float* const phiData = after.phi.data().data();
        const float film = kAcidShellCells * h;
        for (int k = lo.z; k < hi.z; ++k)
            for (int j = lo.y; j < hi.y; ++j) {
                const int64_t row = after.phi.index(lo.x, j, k);
                const float* const a = acidData + row;
                const float* const p = phiData + row;
                int rowCount = 0;
                if (hi.x - lo.x == kBrickSize) {
                    rowCount = orphanCount8(a, gasData ? gasData + row : nullptr, p, film);
                } else if (gasData) {
                    const float* const g = gasData + row;
                    forRowCells(hi.x - lo.x, [&](int x) {
                        rowCount += int((a[x] > 0.0f) | (g[x] > 0.0f)) & int(!((p[x] > 0.0f) & (p[x] <= film)));
                    });
                } else {
                    forRowCells(hi.x - lo.x, [&](int x) {
                        rowCount += int(a[x] > 0.0f) & int(!((p[x] > 0.0f) & (p[x] <= film)));
                    });
                }
                count += rowCount;
            }
        s.carryCount[size_t(slot) + 1] = count;
    });
    for (int64_t slot = 0; slot < slots; ++slot) s.carryCount[size_t(slot) + 1] += s.carryCount[size_t(slot)];
    const int64_t moves = s.carryCount[size_t(slots)];
    if (moves == 0) return 0.0;
    // The grids change here: the kept flags stay usable if nothing else wrote since the last
    // stepChemistry, with the bricks written into listed as carried.
    const bool kept = s.keptValid && s.keptVersion == chem->version && s.carried.size() == size_t(mask.brickCount());
    ++chem->version;
    if (kept) s.keptVersion = chem->version;
    else s.keptValid = false;
    s.moveFrom.resize(size_t(moves));
    s.moveTo.resize(size_t(moves));
    forBricks(s.carryBricks, mask, [&](int64_t slot, int64_t, const Vec3i& lo, const Vec3i& hi) {
        int64_t m = s.carryCount[size_t(slot)];
        if (m == s.carryCount[size_t(slot) + 1]) return;  // no orphan in this brick (counted above)
        for (int k = lo.z; k < hi.z; ++k)
            for (int j = lo.y; j < hi.y; ++j)
                for (int i = lo.x; i < hi.x; ++i) {
                    const int64_t c = after.phi.index(i, j, k);
                    if (!orphan(c)) continue;
                    s.moveFrom[size_t(m)] = c;
                    s.moveTo[size_t(m)] = carryTarget(after, i, j, k);
                    ++m;
                }
    });
    // Apply serially: targets are film cells, never orphans, so the order only matters for
    // rounding, and it is fixed.
    double stranded = 0.0;
    const double cellVolume = double(h) * h * h;
    const int64_t nx = shape.size.x, ny = shape.size.y;
    auto brickOf = [&](int64_t c) {
        const int ci = int(c % nx), cj = int((c / nx) % ny), ck = int(c / (nx * ny));
        return mask.brickIndex(ci / kBrickSize, cj / kBrickSize, ck / kBrickSize);
    };
    for (int64_t m = 0; m < moves; ++m) {
        const int64_t from = s.moveFrom[size_t(m)], to = s.moveTo[size_t(m)];
        if (to < 0) {
            stranded += double(chem->acid[from]) * cellVolume;
            continue;
        }
        chem->acid[to] += chem->acid[from];
        chem->acid[from] = 0.0f;
        if (kept) s.carried[size_t(brickOf(to))] = 1;
        if (heat) {
            // The liquid's heat goes with it: same cell volume and heat capacity, so the
            // temperature excess moves as it is (energy kept up to the boiling clamp).
            float& tFrom = chem->temperature[from];
            float& tTo = chem->temperature[to];
            const float ta = heat->ambientTemperature;
            const float excess = tFrom - ta;
            if (excess != 0.0f) {
                tTo = std::min(std::max(tTo + excess, 1.0f), heat->maxTemperature);
                tFrom = ta;
                if (kept) s.carried[size_t(brickOf(from))] = 1;  // its warm flag may clear
            }
        }
        if (withGas) {
            chem->gas[to] += chem->gas[from];
            chem->gas[from] = 0.0f;
        }
    }
    return stranded;
}

}  // namespace corrode
