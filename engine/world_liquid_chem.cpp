// Acid and heat in the liquid (paper 5.3 with the fluid of section 3; WorldSettings::acidInLiquid,
// scene key chemistry.acid_mode "liquid"). While the fluid runs, the acid concentration and the
// temperature of the liquid are the fluid's scalars (eq 1: advected, diffused with their own
// kappas), and each solid reacts with the liquid that touches it:
//
//  - The film at the interface. The reacting liquid is the diffusion boundary layer of thickness
//    delta = ChemistrySettings::filmThickness next to the surface, as for a bath
//    (docs/corrosion-model.md): it holds sigma = C delta mol/m^2, C the concentration of the
//    liquid cell one fluid cell out from the surface point, and reacts per unit AREA at
//    r_A = k(T) C delta (mol of solid / m^2 / s), k = A exp(-B / T) (eq 14) at the temperature T
//    of that liquid cell. The area is carried by the solid's interface cells (|phi| < h) with the
//    smoothed delta w(phi) = (1 + cos(pi phi / h)) / (2 h): A_c = w(phi) h^3.
//  - The exchange. All contacts drawing from one fluid cell f (volume V) take, over the step,
//       dC/dt = -C D_f / V,  D_f = sum_c nu_c k_c delta A_c   (m^3/s; nu: mol acid per mol solid)
//    integrated exactly: the cell gives C V (1 - exp(-D_f dt / V)) mol of acid, shared among its
//    contacts in proportion to nu_c k_c delta A_c, each reacting its share / nu_c mol of solid
//    (ChemGrids::liquidReacted, booked by stepChemistry with the material's gas). The rate is
//    thus per area (independent of the solid's cell size), first order and unconditionally
//    stable in dt, and the liquid can never go negative; what the liquid gives is exactly what
//    the solids' ledgers consume (to float rounding of the grids).
//  - Heat. The reaction heat dq = (mol solid) x reactionHeat goes into the same liquid cell:
//    dT = dq / (rho c_p V), rho c_p = ChemistrySettings::liquidHeatCapacity, clamped at
//    ChemistrySettings::maxTemperature (the liquid boils there; the excess leaves as steam and is
//    not tracked, as in the film).
//  - Films under the liquid dissolve: acid on a film cell whose liquid sample is liquid (a ball
//    that landed before the liquid rose) goes, whole, into that liquid cell.
//  - Acid balls whose centre is inside the liquid dissolve into the cell they are in.
//  - Pours become emitters of acid liquid: concentration C_p, volume flow rate / C_p through the
//    stream's radius, from where the stream enters the fluid's box; the hose pours acid liquid
//    when its emitter carries acid. A bath becomes an initial region of acid liquid (the liquid
//    cells below its level at its concentration and temperature) when the fluid is built.
//  - The transport. The acid moves in the fluid's flux form (fluid/conservative_transport.h, as the
//    sediment): none is made or lost by it. Emitters (pours, the hose) are sources of acid x
//    speed x pi r^2 x dt each sub-step (their rate x time, not a refill of their ball), drains
//    and open faces sinks; the fluid reports both (FluidStats::acidEmitted, acidOutflow) and
//    LiquidAcidLedger::corrected sums what the field changed by beyond them (float rounding).
//
// The exchange's gather (the interface cells' contacts) runs on parallelReduce's fixed chunks of
// bricks; everything that writes the liquid is serial, in body, brick and cell order: the same on
// any thread count.

#include <algorithm>
#include <cmath>
#include <cstdint>
#include <cstring>
#include <limits>

#include "core/parallel.h"
#include "fluid/ray_box.h"
#include "world.h"

namespace corrode {

namespace {

double worldCellVolume(const FluidState& fs) {
    const double l = double(fs.cells.spacing) * fs.config.pose.scale;
    return l * l * l;
}

// The fluid cell (index) whose liquid touches the solid at local cell (i, j, k) of body b: the
// cell one fluid cell out from the surface point along the normal; -1 when that is not a liquid
// cell (air, a solid, or outside the box).
// Where the central differences nearly cancel (|grad phi| <= 0.5: a local extremum of phi, a
// ligament or sliver thinner than a cell), the normal is the steepest one-sided difference on
// each axis, towards the side where phi rises most: before, such a cell had no liquid contact,
// and a sub-cell ligament left across a cut never corroded (pillars_acid at 48 cells: two cells
// at phi ~ -1 cm under a full stream, unchanged from frame 150, so the bar split or not on a
// 0.3 mm shift of its start).
Vec3 steepestOneSided(const ScalarGrid& phi, int i, int j, int k) {
    const Vec3i n = phi.size();
    const float c = phi.at(i, j, k);
    Vec3 g(0.0f);
    for (int axis = 0; axis < 3; ++axis) {
        Vec3i lo(i, j, k), hi(i, j, k);
        lo[axis] = std::max(lo[axis] - 1, 0);
        hi[axis] = std::min(hi[axis] + 1, n[axis] - 1);
        const float up = phi.at(hi.x, hi.y, hi.z) - c;    // forward difference x h
        const float down = phi.at(lo.x, lo.y, lo.z) - c;  // rise towards -axis x h
        g[axis] = (up >= down ? std::max(up, 0.0f) : -std::max(down, 0.0f)) / phi.spacing();
    }
    return g;
}

int64_t liquidCellAt(const Body& b, const FluidState& fs, int i, int j, int k, float outWorld) {
    const LevelSet& ls = b.levelSet;
    const float p = ls.phi.at(i, j, k);
    Vec3 g = gradientAt(ls.phi, i, j, k);
    float len = glm::length(g);
    if (!(len > 0.5f)) {
        g = steepestOneSided(ls.phi, i, j, k);
        len = glm::length(g);
        if (!(len > 0.5f)) return -1;
    }
    g /= len;
    const Vec3 x = ls.shape().cellCenter(i, j, k);
    // One fluid cell out; failing that (air there), half a cell out: a ligament thinner than a
    // fluid cell at the edge of a stream has the liquid beside it, not a whole cell off.
    for (const float out : {1.0f, 0.5f}) {
        const Vec3 local = x + g * (out * outWorld / b.pose().scale - p);
        const Vec3 fp = fs.config.pose.toLocal(b.pose().toWorld(local));
        const Vec3 q = fs.cells.toIndex(fp);
        const Vec3i c(glm::floor(q + 0.5f));
        if (!fs.cells.contains(c.x, c.y, c.z)) continue;
        const int64_t f = fs.acid.index(c.x, c.y, c.z);
        if (!(fs.surface.phi()[f] < 0.0f)) continue;
        if (fs.solidPhi.cellCount() == fs.acid.cellCount() && !(fs.solidPhi[f] > 0.0f)) continue;
        return f;
    }
    return -1;
}

}  // namespace

double liquidAcidMoles(const FluidPart& fluid) {
    if (!fluid.built || fluid.state.acid.cellCount() == 0) return 0.0;
    double sum = 0.0;
    for (float c : fluid.state.acid.data()) sum += double(c);
    return sum * worldCellVolume(fluid.state);
}

bool World::liquidAcidOn() const { return settings.acidInLiquid && mFluid.enabled && mFluid.built; }

void World::discardLiquidAcid() {
    if (settings.acidInLiquid) mFluid.liquidAcid.discarded += liquidAcidMoles(mFluid);
}

void World::fillLiquidAcid() {
    if (!settings.acidInLiquid) return;
    FluidState& fs = mFluid.state;
    const Transform& frame = fs.config.pose;
    const bool solids = fs.solidPhi.cellCount() == fs.acid.cellCount();
    const double v = worldCellVolume(fs);
    double added = 0.0;
    for (const AcidBath& bath : settings.sources.baths)
        for (int k = 0; k < fs.cells.size.z; ++k)
            for (int j = 0; j < fs.cells.size.y; ++j)
                for (int i = 0; i < fs.cells.size.x; ++i) {
                    const int64_t f = fs.acid.index(i, j, k);
                    if (!(fs.surface.phi()[f] < 0.0f) || (solids && !(fs.solidPhi[f] > 0.0f))) continue;
                    if (frame.toWorld(fs.cells.cellCenter(i, j, k)).y > bath.level) continue;
                    added += (double(bath.concentration) - double(fs.acid[f])) * v;
                    fs.acid[f] = bath.concentration;
                    fs.temperature[f] = bath.temperature;
                }
    mFluid.liquidAcid.initial += added;
}

void World::beginLiquidAcid(float dt) {
    mLiquidAcid.emitters.clear();
    mLiquidAcid.pouredStep = 0.0;
    if (!liquidAcidOn()) return;
    const FluidState& fs = mFluid.state;
    const Transform& frame = mFluid.config.pose;
    const float h = mFluid.config.spacing;
    for (const AcidPour& pour : settings.sources.pours) {
        const double moles = pourMoles(pour, mClock.time, dt);
        if (!(moles > 0.0) || !(dt > 0.0f)) continue;
        FluidEmitter e;
        e.direction = glm::normalize(frame.dirToLocal(pour.direction));
        e.radius = std::max(pour.radius / frame.scale, 0.75f * h);
        // The stream enters the box where its ray does (slabs), a nozzle's width inside.
        const Vec3 lo = fs.cells.origin + Vec3(e.radius + 1.5f * h);
        const Vec3 hi = fs.cells.origin + fs.cells.extent() - Vec3(e.radius + 1.5f * h);
        Vec3 p = frame.toLocal(pour.position);
        e.position = rayEntryClamped(p, e.direction, lo, hi);
        // Volume flow (world m^3/s) = rate / concentration over this step's share, through the
        // nozzle's disc: the speed in the fluid's frame.
        const double flow = moles / double(dt) / double(pour.concentration);
        const double discWorld = kPi * double(e.radius) * e.radius * double(frame.scale) * frame.scale;
        e.speed = float(flow / discWorld / frame.scale);
        e.acid = pour.concentration;

        e.temperature = pour.temperature;
        mLiquidAcid.emitters.push_back(e);
        mLiquidAcid.pouredStep += moles;
    }
    auto emitted = [&](const FluidEmitter& e) {
        if (!e.enabled || !(e.acid > 0.0f)) return 0.0;
        const double speed = e.speed > 0.0f ? e.speed : e.rate / (kPi * double(e.radius) * e.radius);
        const double s = frame.scale;
        return double(e.acid) * speed * s * kPi * double(e.radius) * e.radius * s * s * dt;
    };
    for (const FluidEmitter& e : mFluid.settings.emitters) mLiquidAcid.pouredStep += emitted(e);
    if (mFluid.hoseOn) mLiquidAcid.pouredStep += emitted(mFluid.hose);
    mLiquidAcid.before = liquidAcidMoles(mFluid);
}

void World::endLiquidAcid(float dt) {
    if (!liquidAcidOn()) return;
    (void)dt;
    FluidPart::LiquidAcidLedger& led = mFluid.liquidAcid;
    // The fluid moved the acid in flux form (fluid/conservative_transport.h) and reports what its
    // emitters and inflow layers brought and what left through open faces and drains: nothing is
    // rescaled, and what the field changed by beyond them is float rounding (`corrected`).
    // Acid the liquid left behind (stranded in a cell that became air or solid) stays counted
    // where it is: the next transport gives it to the open neighbours.
    const double s = mFluid.config.pose.scale, s3 = s * s * s;
    const double after = liquidAcidMoles(mFluid);
    const double brought = mFluid.stats.acidEmitted * s3;
    const double out = mFluid.stats.acidOutflow * s3;
    led.corrected += std::abs(after - (mLiquidAcid.before + brought - out));
    led.poured += brought;
    mLedger.acidPoured += brought;
    led.outflow += mLiquidAcid.before + brought - after;
}

void World::dissolveBallsInLiquid() {
    if (!liquidAcidOn() || mShots.balls.projectiles().empty()) return;
    FluidState& fs = mFluid.state;
    const double v = worldCellVolume(fs);
    const bool solids = fs.solidPhi.cellCount() == fs.acid.cellCount();
    std::vector<Projectile> kept;
    bool any = false;
    for (const Projectile& p : mShots.balls.projectiles()) {
        const Vec3 q = fs.cells.toIndex(fs.config.pose.toLocal(p.position));
        const Vec3i c(glm::floor(q + 0.5f));
        bool in = fs.cells.contains(c.x, c.y, c.z);
        int64_t f = -1;
        if (in) {
            f = fs.acid.index(c.x, c.y, c.z);
            in = fs.surface.phi()[f] < 0.0f && (!solids || fs.solidPhi[f] > 0.0f);
        }
        if (!in) {
            kept.push_back(p);
            continue;
        }
        any = true;
        const float before = fs.acid[f];
        fs.acid[f] = float(double(before) + double(p.acid) / v);
        mFluid.liquidAcid.fromBalls += (double(fs.acid[f]) - double(before)) * v;
    }
    if (any) mShots.balls.restore(std::move(kept));
}

void World::reactWithLiquid(float dt) {
    if (!liquidAcidOn() || !(dt > 0.0f)) return;
    ScopedTimer timer(&mProfile.chemistry);  // the reaction's exchange with the liquid
    FluidState& fs = mFluid.state;
    FluidPart::LiquidAcidLedger& led = mFluid.liquidAcid;
    const double vf = worldCellVolume(fs);
    const float outWorld = fs.cells.spacing * fs.config.pose.scale;  // one fluid cell out
    const double delta = settings.chemistry.filmThickness;
    mLiquidAcid.demand.assign(size_t(fs.acid.cellCount()), 0.0);
    mLiquidAcid.contacts.clear();
    const Vec3 boxLo = fs.config.pose.toWorld(fs.cells.origin);
    const Vec3 boxHi = fs.config.pose.toWorld(fs.cells.origin + fs.cells.extent());
    for (size_t bi = 0; bi < mBodies.size(); ++bi) {
        Body& b = mBodies[bi];
        // Quick reject: the body's surface box misses the fluid's box.
        Vec3 lo, hi;
        boxToWorld(b.localMin, b.localMax, b.pose(), &lo, &hi);
        const Vec3 pad(2.0f * outWorld + 2.0f * b.levelSet.spacing() * b.pose().scale);
        if (glm::any(glm::lessThan(hi + pad, glm::min(boxLo, boxHi))) ||
            glm::any(glm::greaterThan(lo - pad, glm::max(boxLo, boxHi))))
            continue;
        const LevelSet& ls = b.levelSet;
        const float h = ls.spacing();
        const double cellVolume = double(h) * h * h;  // local m^3 (the chemistry's moles)
        const double s2 = double(b.pose().scale) * b.pose().scale;
        const Material& m = b.material;
        const BrickMask& mask = ls.bricks;
        // The gather runs in parallel over chunks of kChunk active bricks (boundaries independent
        // of the thread count); each chunk lists its contacts and film moves in cell order, and
        // they are applied below serially in chunk order: the same as one serial pass.
        constexpr int64_t kChunk = 4;
        mLiquidAcid.bricks.clear();
        for (int64_t brick = 0; brick < mask.brickCount(); ++brick)
            if (mask.active(brick)) mLiquidAcid.bricks.push_back(brick);
        const int64_t bricks = int64_t(mLiquidAcid.bricks.size());
        const int64_t chunks = (bricks + kChunk - 1) / kChunk;
        if (int64_t(mLiquidAcid.chunks.size()) < chunks) mLiquidAcid.chunks.resize(size_t(chunks));
        ChemGrids& chem = b.chem;
        const bool reacts = m.arrheniusA != 0.0f;
        parallelReduce(
            int64_t(0), bricks, kChunk, 0,
            [&](int64_t b0, int64_t b1) {
                std::vector<LiquidContact>& out = mLiquidAcid.chunks[size_t(b0 / kChunk)];
                out.clear();
                // eq 14's rate depends only on the liquid's temperature, which neighbouring
                // interface cells share (they touch the same fluid cell): computed once per value.
                // (Keyed on the value's bits: -0 and +0 differ here, a NaN never matches.)
                uint32_t lastBits = 0;
                bool have = false;
                double lastK14 = 0.0;
                for (int64_t bi2 = b0; bi2 < b1; ++bi2) {
                    Vec3i blo, bhi;
                    mask.cellRange(mLiquidAcid.bricks[size_t(bi2)], &blo, &bhi);
                    for (int k = blo.z; k < bhi.z; ++k)
                        for (int j = blo.y; j < bhi.y; ++j)
                            for (int i = blo.x; i < bhi.x; ++i) {
                                const int64_t c = ls.phi.index(i, j, k);
                                const float p = ls.phi[c];
                                const bool film = isAcidShell(p, h) && chem.acid[c] > 0.0f;
                                // A material with A = 0 (eq 14's k is 0) never asks for acid: its
                                // interface cells are skipped (their demand was 0, never listed).
                                const bool interface = reacts && std::abs(p) < h;
                                if (!film && !interface) continue;
                                const int64_t f = liquidCellAt(b, fs, i, j, k, outWorld);
                                if (f < 0) continue;
                                LiquidContact lc{int(bi), c, f, 0.0, 0.0};
                                if (film) {  // the film's acid dissolves into the liquid over it
                                    lc.filmMoles = double(chem.acid[c]) * cellVolume;
                                    chem.acid[c] = 0.0f;  // this cell is this chunk's alone
                                }
                                if (interface) {
                                    const double w = 0.5 * (1.0 + std::cos(kPi * double(p) / double(h))) / double(h);
                                    const double area = w * cellVolume * s2;  // world m^2
                                    const float tf = fs.temperature[f];
                                    uint32_t bits;
                                    std::memcpy(&bits, &tf, 4);
                                    if (!have || bits != lastBits) {
                                        const double t = tf;
                                        lastK14 = double(m.arrheniusA) * std::exp(-double(m.arrheniusB) / t);  // eq 14
                                        lastBits = bits;
                                        have = true;
                                    }
                                    const double k14 = lastK14;
                                    lc.demand = double(m.acidPerSolid) * k14 * delta * area;  // m^3/s
                                }
                                if (lc.filmMoles > 0.0 || lc.demand > 0.0) out.push_back(lc);
                            }
                }
                return 0;
            },
            [](int x, int y) { return x + y; });
        bool filmsMoved = false;
        for (int64_t ch = 0; ch < chunks; ++ch)
            for (const LiquidContact& lc : mLiquidAcid.chunks[size_t(ch)]) {
                const int64_t f = lc.fluidCell;
                if (lc.filmMoles > 0.0) {
                    const float before = fs.acid[f];
                    fs.acid[f] = float(double(before) + lc.filmMoles / vf);
                    led.fromFilms += (double(fs.acid[f]) - double(before)) * vf;
                    filmsMoved = true;
                }
                if (!(lc.demand > 0.0)) continue;
                mLiquidAcid.contacts.push_back({lc.body, lc.cell, f, lc.demand, 0.0});
                mLiquidAcid.demand[size_t(f)] += lc.demand;
            }
        if (filmsMoved) ++b.chem.version;
    }
    if (mLiquidAcid.contacts.empty()) return;
    // Each contact's share of its cell's exact decay over the step; the acid and heat per fluid
    // cell are summed in contact order and applied after (mLiquidAcid.demand is reused for the acid).
    const double cv = settings.chemistry.liquidHeatCapacity;
    const float maxT = settings.chemistry.maxTemperature;  // the liquid boils here
    std::vector<double>& removed = mLiquidAcid.demand;
    // The fraction each cell gives: computed from the demand before `removed` overwrites it.
    for (LiquidContact& lc : mLiquidAcid.contacts) {
        const double d = mLiquidAcid.demand[size_t(lc.fluidCell)];
        if (d > 0.0) lc.demand = lc.demand / d * (1.0 - std::exp(-d * double(dt) / vf));  // share
    }
    for (LiquidContact& lc : mLiquidAcid.contacts) removed[size_t(lc.fluidCell)] = 0.0;
    for (const LiquidContact& lc : mLiquidAcid.contacts) {
        Body& b = mBodies[size_t(lc.body)];
        const Material& m = b.material;
        const double available = double(fs.acid[lc.fluidCell]) * vf;  // mol, before this step's removal
        const float dSolid = float(available * lc.demand / double(m.acidPerSolid));
        if (!(dSolid > 0.0f)) continue;
        ChemGrids& chem = b.chem;
        if (!(chem.liquidReacted.shape() == b.levelSet.shape())) {
            chem.liquidReacted.reset(b.levelSet.shape(), 0.0f);
            chem.liquidBricks.clear();
        }
        const ReactionProducts made = reactionProducts(m, double(dSolid));
        chem.liquidReacted[lc.cell] += dSolid;
        removed[size_t(lc.fluidCell)] += made.acid;
        // Heat into the liquid cell: dT = dq / (rho c_p V).
        fs.temperature[lc.fluidCell] = std::clamp(
            float(double(fs.temperature[lc.fluidCell]) + made.heat / (cv * vf)), 1.0f, maxT);
        const Vec3i n = b.levelSet.shape().size;
        const int ci = int(lc.cell % n.x), cj = int((lc.cell / n.x) % n.y), ck = int(lc.cell / (int64_t(n.x) * n.y));
        const int64_t brick = b.levelSet.bricks.brickIndex(ci / kBrickSize, cj / kBrickSize, ck / kBrickSize);
        if (chem.liquidBricks.empty() || chem.liquidBricks.back() != brick) {
            if (std::find(chem.liquidBricks.begin(), chem.liquidBricks.end(), brick) == chem.liquidBricks.end())
                chem.liquidBricks.push_back(brick);
        }
        ++chem.version;
    }
    for (const LiquidContact& lc : mLiquidAcid.contacts) {
        double& r = removed[size_t(lc.fluidCell)];
        if (!(r > 0.0)) continue;
        fs.acid[lc.fluidCell] = std::max(0.0f, float(double(fs.acid[lc.fluidCell]) - r / vf));
        led.consumed += r;
        r = 0.0;
    }
    for (Body& b : mBodies) std::sort(b.chem.liquidBricks.begin(), b.chem.liquidBricks.end());
}

}  // namespace corrode
