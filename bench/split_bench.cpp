// Separation (paper section 4.3, issue 6): a 128^3 body cut in two becomes two pieces on grids of
// their own, the work World::separate does in the step that finds the cut:
//   find the connected components of the interior (findComponents), crop the level set, density,
//   acid, temperature and gas grids per piece and make each piece's per-brick mass sums as it is
//   cropped (extractPieces with PieceOptions::measure), then add them up into each piece's mass,
//   centre of mass and inertia (eqs 3-5, updateMassProperties on the piece's MassCache).
//
// The body is a block filling most of the grid ([-0.85, 0.85]^3 m in a [-1, 1]^3 m grid, h = 2 /
// resolution) with a slot |x| < 0.04 m cut through it: two pieces of about 60 x 113 x 113 cells.
// Its acid film carries a few acid balls' worth of acid so the acid grid is not all zeros.
//
//   BM_Split_Corrode/128            the World's way: the largest piece stays on the body's own
//                                   grids (keepPieceInPlace: the other piece's cells are made
//                                   outside there, its acid and gas taken off, the changed bricks'
//                                   mass sums redone), and only the other piece is cropped out,
//                                   onto the storage the World mapped when the body was added
//                                   (WorldSettings::reservePieceStorage: five grids of the body's
//                                   size in its GridStoragePool, made again between iterations,
//                                   untimed, as the pieces go off to become bodies)
//   BM_Split_Corrode_Chunk/128      the same with the cut at x = 0.6 m: a chunk of a fifth of the
//                                   block comes off, as a corner cut from the wall does
//   BM_Split_Corrode_EmptyPool/128  the same with nothing reserved: the cropped piece's grids are
//                                   fresh storage, and the first touch of their pages is part of
//                                   the cost
//   BM_Split_Corrode_Warm/128       the cropped piece's grids kept between iterations (the Piece
//                                   scratch reused in place): the arithmetic alone
//   BM_SplitStage_Corrode/128/n     one stage of the warm split: 0 findComponents, 1 extractPieces
//                                   (the smaller piece, with its mass sums), 2 keepPieceInPlace
//
// Every iteration starts from the uncut body's grids (copied back, untimed): the split edits them.
// The body's mass sums are valid on entry, as the World's are (it measures before it separates).

#include <benchmark/benchmark.h>

#include <algorithm>
#include <cmath>
#include <vector>

#include "body/components.h"
#include "body/measures.h"
#include "chem/chemistry.h"
#include "grid/storage_pool.h"
#include "levelset/level_set_fill.h"

namespace {

using namespace corrode;

constexpr float kHalf = 0.85f;      // m, half extent of the block
constexpr float kSlotHalf = 0.04f;  // m, half width of the cut

struct SplitCase {
    LevelSet levelSet;
    ScalarGrid density;
    ChemGrids chem;
    MassCache massCache;  // the body's per-brick mass sums, valid for its grids
};

SplitCase makeSplitCase(int resolution, float slotAt = 0.0f) {
    SplitCase c;
    const float h = 2.0f / float(resolution);
    const GridShape g{Vec3i(resolution), Vec3(-1.0f), h};
    c.levelSet.reset(g, 4.0f);  // the World's default band (BodyDef::bandCells)
    fillFromSdf(
        [slotAt](const Vec3& p) {
            const Vec3 q = glm::abs(p) - Vec3(kHalf);
            const float box = glm::length(glm::max(q, Vec3(0.0f))) +
                              std::min(std::max(q.x, std::max(q.y, q.z)), 0.0f);
            return std::max(box, kSlotHalf - std::abs(p.x - slotAt));  // the block minus the slot
        },
        &c.levelSet);
    c.levelSet.bricks.clearAll(BrickMask::Dirty);
    c.density.reset(g, 1738.0f);
    ChemistrySettings chemistry;
    resetChemGrids(g, chemistry, /*withGas=*/true, &c.chem);
    for (float y : {-0.5f, 0.0f, 0.5f}) {
        depositAcid(Vec3(slotAt - kSlotHalf, y, 0.0f), 0.1f, 0.05, c.levelSet, &c.chem, nullptr);
        depositAcid(Vec3(slotAt + kSlotHalf, y, 0.0f), 0.1f, 0.05, c.levelSet, &c.chem, nullptr);
    }
    updateMassProperties(c.levelSet, c.density, VolumeMethod::SubCell, nullptr, &c.massCache);
    return c;
}

// What World::separate does with the body's grids (the body is left as its largest piece).
void split(SplitCase* body, GridStoragePool* pool, Components* comps, std::vector<Piece>* pieces,
           std::vector<MassProperties>* measures) {
    findComponents(body->levelSet, comps);
    int keep = 0;
    for (int n = 1; n < comps->count; ++n)
        if (comps->cellCounts[size_t(n)] > comps->cellCounts[size_t(keep)]) keep = n;
    const std::vector<const ScalarGrid*> fields = {&body->chem.acid, &body->chem.temperature, &body->chem.gas};
    PieceOptions options;
    options.pool = pool;
    options.measure = true;
    options.method = VolumeMethod::SubCell;
    options.keep = keep;
    options.amountFields = 0b101u;  // acid and gas
    extractPieces(body->levelSet, body->density, fields, *comps, pieces, options);
    measures->resize(pieces->size());
    const std::vector<int64_t> none;  // the caches were just filled: nothing to redo
    for (size_t p = 0; p < pieces->size(); ++p) {
        if (int(p) == keep) continue;
        Piece& piece = (*pieces)[p];
        (*measures)[p] = updateMassProperties(piece.levelSet, piece.density, VolumeMethod::SubCell,
                                              &none, &piece.massCache);
    }
    (*measures)[size_t(keep)] =
        keepPieceInPlace(*comps, keep, body->density, {&body->chem.acid, &body->chem.gas},
                         VolumeMethod::SubCell, &body->levelSet, &body->massCache);
}

void reportPieces(benchmark::State& state, const std::vector<Piece>& pieces,
                  const std::vector<MassProperties>& measures) {
    state.counters["pieces"] = double(pieces.size());
    double cells = 0.0;  // cells copied into cropped grids
    for (const Piece& p : pieces) cells += double(p.levelSet.shape().cellCount());
    state.counters["cropped_cells"] = cells;
    double mass = 0.0;
    for (const MassProperties& m : measures) mass += m.mass;
    state.counters["mass_kg"] = mass;
}

// The pieces go off to become bodies: their grids leave with them (freed here, not pooled).
void piecesBecomeBodies(std::vector<Piece>* pieces) {
    for (Piece& p : *pieces) p = Piece{};
}

// The grids of the uncut body, copied back into the body's own storage (no new pages).
void restore(const SplitCase& c, SplitCase* body) {
    body->levelSet.phi.data() = c.levelSet.phi.data();
    body->levelSet.bricks = c.levelSet.bricks;
    body->chem.acid.data() = c.chem.acid.data();
    body->chem.gas.data() = c.chem.gas.data();
    body->massCache.bricks = c.massCache.bricks;
}

void splitCold(benchmark::State& state, bool reserve, float slotAt = 0.0f) {
    const SplitCase c = makeSplitCase(int(state.range(0)), slotAt);
    SplitCase body = c;
    GridStoragePool pool;
    Components comps;  // the World keeps its component scratch across splits
    std::vector<Piece> pieces;
    std::vector<MassProperties> measures;
    split(&body, &pool, &comps, &pieces, &measures);  // warms the component scratch
    for (auto _ : state) {
        state.PauseTiming();
        piecesBecomeBodies(&pieces);
        pool.clear();
        if (reserve) pool.reserve(size_t(c.levelSet.phi.cellCount()), 5);  // World::addBody's
        restore(c, &body);
        state.ResumeTiming();
        split(&body, &pool, &comps, &pieces, &measures);
        if (pieces.size() != 2) state.SkipWithError("expected two pieces");
    }
    reportPieces(state, pieces, measures);
}

void BM_Split_Corrode(benchmark::State& state) { splitCold(state, true); }
void BM_Split_Corrode_EmptyPool(benchmark::State& state) { splitCold(state, false); }
// The cut at x = 0.6 m: a chunk of a fifth of the block comes off (as from the wall).
void BM_Split_Corrode_Chunk(benchmark::State& state) { splitCold(state, true, 0.6f); }

void BM_Split_Corrode_Warm(benchmark::State& state) {
    const SplitCase c = makeSplitCase(int(state.range(0)));
    SplitCase body = c;
    GridStoragePool pool;
    Components comps;
    std::vector<Piece> pieces;
    std::vector<MassProperties> measures;
    split(&body, &pool, &comps, &pieces, &measures);
    for (auto _ : state) {
        state.PauseTiming();
        restore(c, &body);
        state.ResumeTiming();
        split(&body, &pool, &comps, &pieces, &measures);
        if (pieces.size() != 2) state.SkipWithError("expected two pieces");
    }
    reportPieces(state, pieces, measures);
}

void BM_SplitStage_Corrode(benchmark::State& state) {
    const SplitCase c = makeSplitCase(int(state.range(0)));
    const int stage = int(state.range(1));
    SplitCase body = c;
    GridStoragePool pool;
    Components comps;
    std::vector<Piece> pieces;
    std::vector<MassProperties> measures;
    split(&body, &pool, &comps, &pieces, &measures);
    restore(c, &body);
    int keep = 0;
    for (int n = 1; n < comps.count; ++n)
        if (comps.cellCounts[size_t(n)] > comps.cellCounts[size_t(keep)]) keep = n;
    const std::vector<const ScalarGrid*> fields = {&c.chem.acid, &c.chem.temperature, &c.chem.gas};
    PieceOptions options;
    options.measure = true;
    options.keep = keep;
    options.amountFields = 0b101u;
    for (auto _ : state) {
        if (stage == 0) findComponents(c.levelSet, &comps);
        if (stage == 1) extractPieces(c.levelSet, c.density, fields, comps, &pieces, options);
        if (stage == 2) {
            state.PauseTiming();
            restore(c, &body);
            state.ResumeTiming();
            benchmark::DoNotOptimize(keepPieceInPlace(comps, keep, body.density,
                                                      {&body.chem.acid, &body.chem.gas},
                                                      VolumeMethod::SubCell, &body.levelSet,
                                                      &body.massCache));
        }
    }
    state.SetLabel(stage == 0 ? "components" : stage == 1 ? "crop the smaller piece" : "keep the larger in place");
}

// With --benchmark_repetitions, "min" reports the fastest repetition next to the median: on a
// machine shared with other jobs the least disturbed figure.
double fastest(const std::vector<double>& v) { return *std::min_element(v.begin(), v.end()); }

BENCHMARK(BM_Split_Corrode)
    ->Arg(128)->Unit(benchmark::kMillisecond)->UseRealTime()->ComputeStatistics("min", fastest);
BENCHMARK(BM_Split_Corrode_Chunk)
    ->Arg(128)->Unit(benchmark::kMillisecond)->UseRealTime()->ComputeStatistics("min", fastest);
BENCHMARK(BM_Split_Corrode_EmptyPool)
    ->Arg(128)->Unit(benchmark::kMillisecond)->UseRealTime()->ComputeStatistics("min", fastest);
BENCHMARK(BM_Split_Corrode_Warm)
    ->Arg(128)->Unit(benchmark::kMillisecond)->UseRealTime()->ComputeStatistics("min", fastest);
BENCHMARK(BM_SplitStage_Corrode)
    ->Args({128, 0})->Args({128, 1})->Args({128, 2})
    ->Unit(benchmark::kMillisecond)->UseRealTime()->ComputeStatistics("min", fastest);

}  // namespace
