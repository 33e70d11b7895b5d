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
//   BM_Split_Corrode/128            the World's way: the pieces go off to become bodies (they
//                                   keep their grids), and the parent body's grids are given to
//                                   the World's GridStoragePool once its pieces are built
//                                   (World::separate, recycleGrids): its five grids and those of
//                                   its corrosion scratch (chem/corrosion.h; sized by the
//                                   corrosion step that runs before the split in every step: four
//                                   grids once the acid has worked on the body, as it has on one
//                                   the acid ate through). So each split finds in the pool what
//                                   the previous split's parent gave back (here: nine grids of the
//                                   parent's size, written before, given to the pool between
//                                   iterations, untimed) and builds nine of its ten piece grids
//                                   on them; one is fresh storage.
//   BM_Split_Corrode_Uncorroded/128 the same after a parent the acid never touched (cut by a
//                                   tool): its corrosion scratch holds three grids, so eight are
//                                   given back and two of the pieces' grids are fresh
//   BM_Split_Corrode_EmptyPool/128  the first split in a World (nothing given back yet): all the
//                                   pieces' grids are fresh storage, and the first touch of their
//                                   pages is part of the cost
//   BM_Split_Corrode_Warm/128       the pieces' own grids kept between iterations (the Piece
//                                   scratch reused in place): the arithmetic alone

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
};

SplitCase makeSplitCase(int resolution) {
    SplitCase c;
    const float h = 2.0f / float(resolution);
    const GridShape g{Vec3i(resolution), Vec3(-1.0f), h};
    c.levelSet.reset(g, 4.0f);  // the World's default band (BodyDef::bandCells)
    fillFromSdf(
        [](const Vec3& p) {
            const Vec3 q = glm::abs(p) - Vec3(kHalf);
            const float box = glm::length(glm::max(q, Vec3(0.0f))) +
                              std::min(std::max(q.x, std::max(q.y, q.z)), 0.0f);
            return std::max(box, kSlotHalf - std::abs(p.x));  // the block minus the slot
        },
        &c.levelSet);
    c.density.reset(g, 1738.0f);
    ChemistrySettings chemistry;
    resetChemGrids(g, chemistry, /*withGas=*/true, &c.chem);
    for (float y : {-0.5f, 0.0f, 0.5f}) {
        depositAcid(Vec3(-kSlotHalf, y, 0.0f), 0.1f, 0.05, c.levelSet, &c.chem, nullptr);
        depositAcid(Vec3(kSlotHalf, y, 0.0f), 0.1f, 0.05, c.levelSet, &c.chem, nullptr);
    }
    return c;
}

// What World::separate does with the body's grids, pool as the World's.
void split(const SplitCase& c, GridStoragePool* pool, Components* comps, std::vector<Piece>* pieces,
           std::vector<MassProperties>* measures) {
    findComponents(c.levelSet, comps);
    const std::vector<const ScalarGrid*> fields = {&c.chem.acid, &c.chem.temperature, &c.chem.gas};
    PieceOptions options;
    options.pool = pool;
    options.measure = true;
    options.method = VolumeMethod::SubCell;
    extractPieces(c.levelSet, c.density, fields, *comps, pieces, options);
    measures->resize(pieces->size());
    const std::vector<int64_t> none;  // the caches were just filled: nothing to redo
    for (size_t p = 0; p < pieces->size(); ++p) {
        Piece& piece = (*pieces)[p];
        (*measures)[p] = updateMassProperties(piece.levelSet, piece.density, VolumeMethod::SubCell,
                                              &none, &piece.massCache);
    }
}

void reportPieces(benchmark::State& state, const std::vector<Piece>& pieces,
                  const std::vector<MassProperties>& measures) {
    state.counters["pieces"] = double(pieces.size());
    double cells = 0.0;
    for (const Piece& p : pieces) cells += double(p.levelSet.shape().cellCount());
    state.counters["piece_cells"] = cells;
    if (!measures.empty()) state.counters["mass_kg"] = measures[0].mass;
}

// The pieces go off to become bodies: their grids leave with them (freed here, not pooled).
void piecesBecomeBodies(std::vector<Piece>* pieces) {
    for (Piece& p : *pieces) p = Piece{};
}

// Splits with the pool holding, before each split, `given` grids the size of the body's
// (storage written before, as a body's grids are).
void splitAfterParentGaveBack(benchmark::State& state, int given) {
    const SplitCase c = makeSplitCase(int(state.range(0)));
    GridStoragePool pool;
    Components comps;  // the World keeps its component scratch across splits
    std::vector<Piece> pieces;
    std::vector<MassProperties> measures;
    split(c, &pool, &comps, &pieces, &measures);  // warms the component scratch
    for (auto _ : state) {
        state.PauseTiming();
        piecesBecomeBodies(&pieces);
        pool.clear();
        for (int g = 0; g < given; ++g) {
            ScalarGrid parentGrid = c.levelSet.phi;  // a copy: storage of its own, written
            pool.give(&parentGrid);
        }
        state.ResumeTiming();
        split(c, &pool, &comps, &pieces, &measures);
        if (pieces.size() != 2) state.SkipWithError("expected two pieces");
    }
    reportPieces(state, pieces, measures);
}

// The previous parent gave back its five grids and its corrosion scratch's four.
void BM_Split_Corrode(benchmark::State& state) { splitAfterParentGaveBack(state, 9); }
// The previous parent gave back its five grids and three of scratch (no acid had touched it).
void BM_Split_Corrode_Uncorroded(benchmark::State& state) { splitAfterParentGaveBack(state, 8); }

void BM_Split_Corrode_EmptyPool(benchmark::State& state) {
    const SplitCase c = makeSplitCase(int(state.range(0)));
    GridStoragePool pool;
    Components comps;
    std::vector<Piece> pieces;
    std::vector<MassProperties> measures;
    split(c, &pool, &comps, &pieces, &measures);
    for (auto _ : state) {
        state.PauseTiming();
        piecesBecomeBodies(&pieces);
        pool.clear();
        state.ResumeTiming();
        split(c, &pool, &comps, &pieces, &measures);
        if (pieces.size() != 2) state.SkipWithError("expected two pieces");
    }
    reportPieces(state, pieces, measures);
}

void BM_Split_Corrode_Warm(benchmark::State& state) {
    const SplitCase c = makeSplitCase(int(state.range(0)));
    GridStoragePool pool;
    Components comps;
    std::vector<Piece> pieces;
    std::vector<MassProperties> measures;
    split(c, &pool, &comps, &pieces, &measures);
    for (auto _ : state) {
        split(c, &pool, &comps, &pieces, &measures);
        if (pieces.size() != 2) state.SkipWithError("expected two pieces");
    }
    reportPieces(state, pieces, measures);
}

// The stages of the warm split, one at a time: 0 findComponents, 1 extractPieces (with the
// per-brick mass sums), 2 the two pieces' mass properties from those sums.
void BM_SplitStage_Corrode(benchmark::State& state) {
    const SplitCase c = makeSplitCase(int(state.range(0)));
    const int stage = int(state.range(1));
    GridStoragePool pool;
    Components comps;
    std::vector<Piece> pieces;
    std::vector<MassProperties> measures;
    split(c, &pool, &comps, &pieces, &measures);
    const std::vector<const ScalarGrid*> fields = {&c.chem.acid, &c.chem.temperature, &c.chem.gas};
    PieceOptions options;
    options.measure = true;
    const std::vector<int64_t> none;
    for (auto _ : state) {
        if (stage == 0) findComponents(c.levelSet, &comps);
        if (stage == 1) extractPieces(c.levelSet, c.density, fields, comps, &pieces, options);
        if (stage == 2)
            for (size_t p = 0; p < pieces.size(); ++p)
                measures[p] = updateMassProperties(pieces[p].levelSet, pieces[p].density,
                                                   VolumeMethod::SubCell, &none, &pieces[p].massCache);
    }
    state.SetLabel(stage == 0 ? "components" : stage == 1 ? "extract+brick sums" : "measures");
}

// With --benchmark_repetitions, "min" reports the fastest repetition next to the median: on a
// machine shared with other jobs the least disturbed figure.
double fastest(const std::vector<double>& v) { return *std::min_element(v.begin(), v.end()); }

BENCHMARK(BM_Split_Corrode)
    ->Arg(128)->Unit(benchmark::kMillisecond)->UseRealTime()->ComputeStatistics("min", fastest);
BENCHMARK(BM_Split_Corrode_Uncorroded)
    ->Arg(128)->Unit(benchmark::kMillisecond)->UseRealTime()->ComputeStatistics("min", fastest);
BENCHMARK(BM_Split_Corrode_EmptyPool)
    ->Arg(128)->Unit(benchmark::kMillisecond)->UseRealTime()->ComputeStatistics("min", fastest);
BENCHMARK(BM_Split_Corrode_Warm)
    ->Arg(128)->Unit(benchmark::kMillisecond)->UseRealTime()->ComputeStatistics("min", fastest);
BENCHMARK(BM_SplitStage_Corrode)
    ->Args({128, 0})->Args({128, 1})->Args({128, 2})
    ->Unit(benchmark::kMillisecond)->UseRealTime()->ComputeStatistics("min", fastest);

}  // namespace
