// World's bubble stage (paper figure 1 and section 7; fluid/bubbles.h): the gas the reaction left
// on the films vents, as bubbles where the liquid covers the film and to the air elsewhere; the
// bubbles rise, ride the flow and pop at the free surface. Runs after the rigid step, so gas is
// placed where the bodies now are.
//
// Venting: every film cell holding gas g (mol/m^3) loses g (1 - exp(-gasVentRate dt)) this step,
// exactly what stepChemistry's own venting did (the World runs the chemistry with a vent rate of 0
// while it tracks gas, so the venting and its ledger live in one place). The cells visited are
// the bricks the last chemistry step found holding acid or gas (ChemScratch::wetBricks), so the
// cost follows the reaction, not the body. (The chemistry's per-brick gas flags are left as they
// are: venting only lowers gas, so they stay a superset of where gas is, which is all they need
// to be; a quiet solid holds no gas and is never touched here.)
//
// Spawning: the gas vented under the liquid is added, cell by cell in brick and cell order, to its
// body's pending amount; each time that holds a bubble's worth (BubbleSettings::molesPerBubble) a
// bubble is made in that cell, at a seeded position inside it (a hash of the step, body and cell:
// no random state, the same for any thread count), at the liquid's temperature there.
#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstring>

#include "core/parallel.h"
#include "world.h"

namespace corrode {

namespace {

uint64_t splitmix(uint64_t x) {
    x += 0x9e3779b97f4a7c15ull;
    x = (x ^ (x >> 30)) * 0xbf58476d1ce4e5b9ull;
    x = (x ^ (x >> 27)) * 0x94d049bb133111ebull;
    return x ^ (x >> 31);
}
float unit(uint64_t h) { return float(h >> 40) * (1.0f / 16777216.0f); }  // [0, 1)

BubblePart::Pending* pendingFor(std::vector<BubblePart::Pending>* list, int body) {
    auto it = std::lower_bound(list->begin(), list->end(), body,
                               [](const BubblePart::Pending& p, int id) { return p.body < id; });
    if (it == list->end() || it->body != body) it = list->insert(it, BubblePart::Pending{body, 0.0});
    return &*it;
}

}  // namespace

void World::stepBubbles(float dt) {
    ScopedTimer timer(&mProfile.bubbles);
    BubblePart& bp = mBubbles;
    bp.stats = BubbleStats{};
    const auto start = std::chrono::steady_clock::now();
    const BubbleSettings& bs = settings.bubbles;
    const bool liquid = mFluid.enabled && mFluid.built && bs.enabled;
    const FluidState& fs = mFluid.state;

    // 1. The bubbles rise and pop; without the liquid they all pop.
    if (liquid) {
        const BubbleStats s = bp.system.step(bs, mFluid.settings, fs, dt);
        bp.stats.popped = s.popped;
        bp.stats.gasPopped = s.gasPopped;
    } else if (bp.system.size() > 0) {
        bp.stats.popped = int64_t(bp.system.size());
        bp.stats.gasPopped = bp.system.gas();
        bp.system.clear();
    }
    bp.gasPopped += bp.stats.gasPopped;
    bp.poppedTotal += bp.stats.popped;

    // Pending gas of bodies that are gone goes to the air.
    for (size_t i = 0; i < bp.pending.size();) {
        bool alive = false;
        for (const Body& b : mBodies) alive |= b.id == bp.pending[i].body;
        if (alive) {
            ++i;
            continue;
        }
        bp.gasToAir += bp.pending[i].moles;
        bp.pending.erase(bp.pending.begin() + std::ptrdiff_t(i));
    }

    // 2. The films vent; under the liquid the gas makes bubbles.
    if (settings.trackGas && dt > 0.0f) {
        const float keep = std::exp(-settings.chemistry.gasVentRate * dt);
        const Transform fluidFrame = mFluid.config.pose;
        const Vec3 boxLo = fs.cells.origin;
        const Vec3 boxHi = fs.cells.origin + Vec3(fs.cells.size) * fs.cells.spacing;
        const float bubbleMoles = float(bs.molesPerBubble);
        for (Body& b : mBodies) {
            ScalarGrid& gas = b.chem.gas;
            const BrickMask& mask = b.levelSet.bricks;
            const ChemScratch& cs = b.corrosionScratch.chem;
            if (gas.cellCount() == 0 || int64_t(cs.brickFlags.size()) != mask.brickCount()) continue;
            const std::vector<int64_t>& bricks = cs.wetBricks;
            const int64_t slots = int64_t(bricks.size());
            if (slots == 0) continue;
            if (int64_t(mGasVents.underLiquid.size()) < slots) mGasVents.underLiquid.resize(size_t(slots));
            mGasVents.toAir.assign(size_t(slots), 0.0);
            const GridShape& shape = gas.shape();
            const double cellVolume = double(shape.spacing) * shape.spacing * shape.spacing;
            const Transform pose = b.pose();
            // Cell (i, j, k) of the body is at base + i ex + j ey + k ez in the fluid's frame
            // (the two poses compose to an affine map).
            const Vec3 base = fluidFrame.toLocal(pose.toWorld(shape.cellCenter(0, 0, 0)));
            const Vec3 ex = fluidFrame.toLocal(pose.toWorld(shape.cellCenter(1, 0, 0))) - base;
            const Vec3 ey = fluidFrame.toLocal(pose.toWorld(shape.cellCenter(0, 1, 0))) - base;
            const Vec3 ez = fluidFrame.toLocal(pose.toWorld(shape.cellCenter(0, 0, 1))) - base;
            const FluidCellSampler sampler(fs.cells);
            const float* liquidPhi = liquid ? fs.surface.phi().data().data() : nullptr;
            parallelFor(0, slots, 4, [&](int64_t s0, int64_t s1) {
                for (int64_t slot = s0; slot < s1; ++slot) {
                    std::vector<GasVent>& under = mGasVents.underLiquid[size_t(slot)];
                    under.clear();
                    double air = 0.0;
                    Vec3i lo, hi;
                    mask.cellRange(bricks[size_t(slot)], &lo, &hi);
                    for (int k = lo.z; k < hi.z; ++k)
                        for (int j = lo.y; j < hi.y; ++j)
                            for (int i = lo.x; i < hi.x; ++i) {
                                const int64_t c = gas.index(i, j, k);
                                const float g0 = gas[c];
                                if (!(g0 > 0.0f)) continue;
                                float g1 = g0 * keep;
                                if (g1 < 1e-30f) g1 = 0.0f;
                                gas[c] = g1;
                                const double moles = (double(g0) - double(g1)) * cellVolume;
                                if (!(moles > 0.0)) continue;
                                if (liquid) {
                                    const Vec3 fp = base + float(i) * ex + float(j) * ey + float(k) * ez;
                                    const bool inBox = glm::all(glm::greaterThanEqual(fp, boxLo)) &&
                                                       glm::all(glm::lessThanEqual(fp, boxHi));
                                    if (inBox && sampler.at(liquidPhi, fp) < 0.0f) {
                                        under.push_back({c, moles});
                                        continue;
                                    }
                                }
                                air += moles;
                            }
                    mGasVents.toAir[size_t(slot)] = air;
                }
            });
            // In slot and cell order: the same bubbles for any thread count.
            BubblePart::Pending* pend = nullptr;
            for (int64_t slot = 0; slot < slots; ++slot) {
                bp.gasToAir += mGasVents.toAir[size_t(slot)];
                for (const GasVent& v : mGasVents.underLiquid[size_t(slot)]) {
                    if (!pend) pend = pendingFor(&bp.pending, b.id);
                    pend->moles += v.moles;
                    int made = 0;
                    while (pend->moles >= double(bubbleMoles)) {
                        const int i = int(v.cell % shape.size.x);
                        const int j = int((v.cell / shape.size.x) % shape.size.y);
                        const int k = int(v.cell / (int64_t(shape.size.x) * shape.size.y));
                        uint64_t h = splitmix(uint64_t(mClock.steps) * 0x100000001b3ull ^ uint64_t(b.id));
                        h = splitmix(h ^ uint64_t(v.cell));
                        h = splitmix(h ^ uint64_t(made));
                        const Vec3 jitter(unit(h) - 0.5f, unit(splitmix(h + 1)) - 0.5f, unit(splitmix(h + 2)) - 0.5f);
                        const Vec3 local = shape.cellCenter(i, j, k) + jitter * shape.spacing;
                        const Vec3 fp = fluidFrame.toLocal(pose.toWorld(local));
                        const float t = scalarAt(fs, FluidScalar::Temperature, fp);
                        if (!bp.system.spawn(bs, mFluid.settings, fs, fp, bubbleMoles,
                                             t > 0.0f ? t : 293.15f)) {
                            bp.gasToAir += pend->moles;  // full: to the air
                            pend->moles = 0.0;
                            break;
                        }
                        pend->moles -= double(bubbleMoles);
                        ++made;
                        ++bp.stats.spawned;
                    }
                }
            }
        }
    }
    bp.spawnedTotal += bp.stats.spawned;
    bp.stats.count = int64_t(bp.system.size());
    bp.stats.ms = std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - start).count();
}

void World::addGasTotals(const ChemTally& all, WorldTotals* t) const {
    t->gasProduced = all.gasProduced;
    for (const Body& b : mBodies) t->gasInFilms += computeMoles(b.chem.gas);
    t->gasInBubbles = mBubbles.system.gas() + mBubbles.pendingGas();
    t->gasPopped = mBubbles.gasPopped;
    t->gasToAir = mBubbles.gasToAir;
    t->gasDissolved = mBubbles.gasDissolved;
    t->bubbles = int64_t(mBubbles.system.size());
}

// The bubble part's state for checkpoints (World::State::bubbles): the ledger, the pending gas
// and the bubbles (saveBubbles). Settings come from the scene (WorldSettings); stats are per step.
void saveBubblePart(const BubblePart& bp, std::vector<uint8_t>* out) {
    out->clear();
    auto put = [out](const void* p, size_t n) {
        const uint8_t* b = static_cast<const uint8_t*>(p);
        out->insert(out->end(), b, b + n);
    };
    const uint32_t layout = 1;
    put(&layout, 4);
    for (double v : {bp.gasPopped, bp.gasToAir, bp.gasDissolved}) put(&v, 8);
    for (int64_t v : {bp.spawnedTotal, bp.poppedTotal}) put(&v, 8);
    const uint64_t n = bp.pending.size();
    put(&n, 8);
    for (const BubblePart::Pending& p : bp.pending) {
        const int32_t id = p.body;
        put(&id, 4);
        put(&p.moles, 8);
    }
    std::vector<uint8_t> sys;
    saveBubbles(bp.system, &sys);
    put(sys.data(), sys.size());
}

std::string loadBubblePart(const std::vector<uint8_t>& in, BubblePart* bp) {
    size_t at = 0;
    auto get = [&](void* dst, size_t n) {
        if (n > in.size() - at) return false;
        if (n > 0) std::memcpy(dst, in.data() + at, n);  // an empty vector's data() may be null
        at += n;
        return true;
    };
    uint32_t layout = 0;
    BubblePart r;
    uint64_t n = 0;
    if (!get(&layout, 4) || layout != 1) return "bubbles: unknown layout";
    if (!get(&r.gasPopped, 8) || !get(&r.gasToAir, 8) || !get(&r.gasDissolved, 8) || !get(&r.spawnedTotal, 8) ||
        !get(&r.poppedTotal, 8) || !get(&n, 8))
        return "bubbles: truncated ledger";
    for (double v : {r.gasPopped, r.gasToAir, r.gasDissolved})
        if (!(v >= 0.0 && v < 1e30)) return "bubbles: gas ledger value out of range";
    if (r.spawnedTotal < 0 || r.poppedTotal < 0 || r.poppedTotal > r.spawnedTotal)
        return "bubbles: bubble counts out of range";
    if (n > (in.size() - at) / 12) return "bubbles: " + std::to_string(n) + " pending entries do not fit";
    r.pending.resize(size_t(n));
    for (BubblePart::Pending& p : r.pending) {
        int32_t id = 0;
        if (!get(&id, 4) || !get(&p.moles, 8)) return "bubbles: truncated pending gas";
        if (!(p.moles >= 0.0) || !std::isfinite(p.moles)) return "bubbles: bad pending gas";
        p.body = id;
    }
    const std::vector<uint8_t> sys(in.begin() + std::ptrdiff_t(at), in.end());
    if (std::string err = loadBubbles(sys, &r.system); !err.empty()) return err;
    bp->gasPopped = r.gasPopped;
    bp->gasToAir = r.gasToAir;
    bp->gasDissolved = r.gasDissolved;
    bp->spawnedTotal = r.spawnedTotal;
    bp->poppedTotal = r.poppedTotal;
    bp->pending = std::move(r.pending);
    bp->system.position = std::move(r.system.position);
    bp->system.velocity = std::move(r.system.velocity);
    bp->system.moles = std::move(r.system.moles);
    bp->system.temperature = std::move(r.system.temperature);
    bp->system.radius = std::move(r.system.radius);
    bp->stats = BubbleStats{};
    bp->stats.count = int64_t(bp->system.size());
    return "";
}

}  // namespace corrode
