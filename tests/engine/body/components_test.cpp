#include <gtest/gtest.h>

#include <algorithm>
#include <array>
#include <cmath>
#include <random>

#include "body/components.h"
#include "body/measures.h"
#include "core/parallel.h"
#include "grid/storage_pool.h"
#include "model/build.h"
#include "model/density.h"
#include "model/sdf.h"

namespace corrode {
namespace {

using ThreadGuard = ScopedThreadCount;  // restores the thread count on exit

constexpr float kBand = 4.0f;

LevelSet makeLevelSet(const Sdf& s, int res) {
    LevelSet ls;
    buildLevelSet(s, fitGridShape(s.bounds(), res, kBand), kBand, &ls);
    return ls;
}

int countComponents(const Sdf& s, int res) {
    Components c;
    findComponents(makeLevelSet(s, res), &c);
    return c.count;
}

// Dumbbell along x: spheres of radius 0.3 at x = +-0.6, joined by a bar of radius 0.06.
Sdf dumbbell() {
    const Sdf balls = unite(translate(sphere(0.3f), Vec3(-0.6f, 0.0f, 0.0f)),
                            translate(sphere(0.3f), Vec3(0.6f, 0.0f, 0.0f)));
    const Sdf bar = rotate(cylinder(0.06f, 0.6f), glm::angleAxis(float(kPi / 2), Vec3(0, 0, 1)));
    return unite(balls, bar);
}

// Reference labelling: flood fill from each unlabelled inside cell in memory order, so numbers
// follow the first cell of each component, like findComponents.
std::vector<int32_t> floodLabels(const ScalarGrid& phi, int* count) {
    const Vec3i n = phi.size();
    std::vector<int32_t> lab(size_t(phi.cellCount()), -1);
    std::vector<Vec3i> stack;
    *count = 0;
    for (int k = 0; k < n.z; ++k)
        for (int j = 0; j < n.y; ++j)
            for (int i = 0; i < n.x; ++i) {
                if (!(phi.at(i, j, k) < 0.0f) || lab[size_t(phi.index(i, j, k))] >= 0) continue;
                const int id = (*count)++;
                stack.assign(1, Vec3i(i, j, k));
                lab[size_t(phi.index(i, j, k))] = id;
                while (!stack.empty()) {
                    const Vec3i c = stack.back();
                    stack.pop_back();
                    const Vec3i nb[6] = {c + Vec3i(1, 0, 0), c - Vec3i(1, 0, 0), c + Vec3i(0, 1, 0),
                                         c - Vec3i(0, 1, 0), c + Vec3i(0, 0, 1), c - Vec3i(0, 0, 1)};
                    for (const Vec3i& q : nb) {
                        if (!phi.shape().contains(q.x, q.y, q.z)) continue;
                        const size_t qi = size_t(phi.index(q.x, q.y, q.z));
                        if (phi[int64_t(qi)] < 0.0f && lab[qi] < 0) {
                            lab[qi] = id;
                            stack.push_back(q);
                        }
                    }
                }
            }
    return lab;
}

TEST(Components, KnownShapes) {
    const Sdf a = translate(sphere(0.3f), Vec3(-0.5f, 0.0f, 0.0f));
    const Sdf b = translate(sphere(0.3f), Vec3(0.5f, 0.1f, 0.0f));
    EXPECT_EQ(countComponents(a, 32), 1);
    EXPECT_EQ(countComponents(unite(a, b), 48), 2);  // two spheres apart
    EXPECT_EQ(countComponents(dumbbell(), 64), 1);   // bar of radius 0.06 = 2.9 cells
    EXPECT_EQ(countComponents(torus(0.5f, 0.12f), 48), 1);  // a ring crossing many z slabs
    // The dumbbell with the bar removed (cut by a slab through its middle).
    const Sdf cut = subtract(dumbbell(), box(Vec3(0.05f, 0.5f, 0.5f)));
    EXPECT_EQ(countComponents(cut, 64), 2);
}

TEST(Components, CountsBoxesAndLabels) {
    const Sdf two = unite(translate(box(Vec3(0.2f)), Vec3(-0.4f, 0.0f, 0.0f)),
                          translate(sphere(0.25f), Vec3(0.4f, 0.0f, 0.0f)));
    const LevelSet ls = makeLevelSet(two, 40);
    Components c;
    findComponents(ls, &c);
    ASSERT_EQ(c.count, 2);
    // Component 0 holds the first inside cell in memory order (x fastest, y, then z).
    int64_t inside = 0;
    for (int64_t n = 0; n < ls.phi.cellCount(); ++n) {
        const bool in = ls.phi[n] < 0.0f;
        EXPECT_EQ(c.labels[n] >= 0, in);
        inside += in;
    }
    EXPECT_EQ(c.cellCounts[0] + c.cellCounts[1], inside);
    // Boxes are tight: every labelled cell inside its box, each box face touched.
    for (int id = 0; id < 2; ++id) {
        Vec3i lo(1 << 30), hi(-1);
        int64_t cells = 0;
        for (int k = 0; k < ls.shape().size.z; ++k)
            for (int j = 0; j < ls.shape().size.y; ++j)
                for (int i = 0; i < ls.shape().size.x; ++i)
                    if (c.labels.at(i, j, k) == id) {
                        lo = glm::min(lo, Vec3i(i, j, k));
                        hi = glm::max(hi, Vec3i(i, j, k));
                        ++cells;
                    }
        EXPECT_EQ(cells, c.cellCounts[size_t(id)]);
        EXPECT_EQ(lo, c.boxMin[size_t(id)]);
        EXPECT_EQ(hi, c.boxMax[size_t(id)]);
    }
}

TEST(Components, DiagonalNeighboursAreSeparate) {
    // 6-connectivity: cells touching only along an edge or a corner are different pieces.
    LevelSet ls(GridShape{Vec3i(8), Vec3(0.0f), 1.0f}, 2.0f);
    ls.phi.at(2, 2, 2) = -0.5f;
    ls.phi.at(3, 3, 2) = -0.5f;  // edge neighbour
    ls.phi.at(4, 4, 3) = -0.5f;  // corner neighbour of (3,3,2)
    ls.phi.at(5, 4, 3) = -0.5f;  // face neighbour of (4,4,3)
    Components c;
    findComponents(ls, &c);
    EXPECT_EQ(c.count, 3);
    EXPECT_EQ(c.labels.at(4, 4, 3), c.labels.at(5, 4, 3));
    EXPECT_EQ(c.cellCounts[2], 2);
}

TEST(Components, MatchesFloodFillOnRandomFields) {
    ThreadGuard guard;
    std::mt19937 rng(11);
    for (int trial = 0; trial < 6; ++trial) {
        // Random signs with 30-55 % inside: many components with long, winding shapes that cross
        // the union-find slab seams; two sizes that do and do not divide into whole slabs.
        // Rows of 24, 17 and 130 cells: runs are read 64 cells at a time, so some rows cross
        // those word boundaries.
        const Vec3i n = trial % 3 == 2 ? Vec3i(130, 9, 10) : trial % 2 ? Vec3i(24, 20, 33) : Vec3i(17, 23, 16);
        LevelSet ls(GridShape{n, Vec3(0.0f), 1.0f}, 2.0f);
        std::uniform_real_distribution<float> u(0.0f, 1.0f);
        const float p = 0.3f + 0.05f * trial;
        for (float& v : ls.phi.data()) v = u(rng) < p ? -1.0f : 1.0f;
        int refCount = 0;
        const std::vector<int32_t> ref = floodLabels(ls.phi, &refCount);
        for (int threads : {1, 2}) {
            setThreadCount(threads);
            Components c;
            findComponents(ls, &c);
            ASSERT_EQ(c.count, refCount) << trial;
            EXPECT_EQ(c.labels.data(), ref) << trial;
        }
    }
}

// stillConnected (the World's per-step check that nothing broke off) may only say "one piece"
// when findComponents finds one (or none): a plate carved at random in a few bricks (dents,
// holes, cuts across it, rings around a corner), each carving checked from the connected plate.
TEST(Components, StillConnectedNeverMissesABreak) {
    std::mt19937 rng(23);
    const Vec3i n(40, 36, 28);
    ConnectivityScratch scratch;
    int proven = 0, broken = 0, missed = 0, trials = 0;
    for (int trial = 0; trial < 300; ++trial) {
        LevelSet ls(GridShape{n, Vec3(0.0f), 1.0f}, 2.0f);
        const Vec3i lo(12, 2, 2), hi(21, 34, 26);  // the plate's inside cells [lo, hi)
        for (int k = 0; k < n.z; ++k)
            for (int j = 0; j < n.y; ++j)
                for (int i = 0; i < n.x; ++i) {
                    const bool in = i >= lo.x && i < hi.x && j >= lo.y && j < hi.y && k >= lo.z && k < hi.z;
                    ls.phi.at(i, j, k) = in ? -1.0f : 1.0f;
                }
        std::vector<int64_t> changed;
        auto carve = [&](int i, int j, int k) {
            if (i < 0 || j < 0 || k < 0 || i >= n.x || j >= n.y || k >= n.z) return;
            ls.phi.at(i, j, k) = 1.0f;
            changed.push_back(ls.bricks.brickIndex(i / kBrickSize, j / kBrickSize, k / kBrickSize));
        };
        std::uniform_int_distribution<int> pick(0, 3);
        const int kind = pick(rng);
        std::uniform_int_distribution<int> ux(lo.x, hi.x - 1), uy(lo.y, hi.y - 1), uz(lo.z, hi.z - 1);
        if (kind == 0) {  // random cells of one or two bricks' worth
            const int bricks = 1 + trial % 2;
            std::uniform_real_distribution<float> u(0.0f, 1.0f);
            const float p = 0.2f + 0.7f * u(rng);
            for (int b = 0; b < bricks; ++b) {
                const Vec3i c(ux(rng), uy(rng), uz(rng));
                for (int k = c.z - 4; k < c.z + 4; ++k)
                    for (int j = c.y - 4; j < c.y + 4; ++j)
                        for (int i = c.x - 4; i < c.x + 4; ++i)
                            if (u(rng) < p) carve(i, j, k);
            }
        } else if (kind == 1) {  // a cut across the plate at y (whole or all but one column)
            const int y = uy(rng);
            const bool whole = trial % 3 != 0;
            for (int k = lo.z; k < hi.z; ++k)
                for (int i = lo.x; i < hi.x; ++i)
                    if (whole || k != lo.z + 3 || i != lo.x + 2) carve(i, y, k);
        } else if (kind == 2) {  // a ring around the corner (lo.y, lo.z), closed or not
            const int r = 2 + trial % 9;
            const bool closed = trial % 4 != 1;
            for (int i = lo.x; i < hi.x; ++i) {
                for (int t = 0; t <= r; ++t) {
                    if (closed || t != r / 2) carve(i, lo.y + r, lo.z + t);
                    carve(i, lo.y + t, lo.z + r);
                }
            }
        } else {  // a hole through the plate (x), the cut's and a dent's middle ground
            const Vec3i c(0, uy(rng), uz(rng));
            const int r = 1 + trial % 3;
            for (int k = c.z - r; k <= c.z + r; ++k)
                for (int j = c.y - r; j <= c.y + r; ++j)
                    for (int i = lo.x; i < hi.x; ++i) carve(i, j, k);
        }
        ++trials;
        const bool says = stillConnected(ls, changed, &scratch);
        Components c;
        findComponents(ls, &c);
        proven += says;
        broken += c.count > 1;
        missed += says && c.count > 1;
        if (says) {
            EXPECT_LE(c.count, 1) << "trial " << trial << " kind " << kind;
        }
    }
    std::printf("[ stillConnected ] %d carvings: %d broke the plate, %d proven whole, %d breaks missed (want 0)\n",
                trials, broken, proven, missed);
    EXPECT_EQ(missed, 0);
    EXPECT_GT(proven, trials / 4);  // the check is worth having: most dents are proven
    EXPECT_GT(broken, 20);          // and the carvings do break it
}

// Runs that start or end on either side of the 64-cell words the rows are read in, and at the
// row's ends, and NaN (outside, as phi < 0 is false for it).
TEST(Components, RunsAcrossWordBoundaries) {
    const int nx = 130;
    LevelSet ls(GridShape{Vec3i(nx, 1, 1), Vec3(0.0f), 1.0f}, 2.0f);
    const std::vector<std::pair<int, int>> runs = {{0, 1}, {3, 63}, {64, 64 + 1}, {66, 128}, {129, 130}};
    for (const auto& r : runs)
        for (int i = r.first; i < r.second; ++i) ls.phi.at(i, 0, 0) = -0.5f;
    ls.phi.at(1, 0, 0) = std::nanf("");
    Components c;
    findComponents(ls, &c);
    ASSERT_EQ(c.count, int(runs.size()));
    for (size_t n = 0; n < runs.size(); ++n) {
        EXPECT_EQ(c.boxMin[n].x, runs[n].first) << n;
        EXPECT_EQ(c.boxMax[n].x, runs[n].second - 1) << n;
        EXPECT_EQ(c.cellCounts[n], runs[n].second - runs[n].first) << n;
    }
}

struct SplitBody {
    LevelSet ls;
    ScalarGrid rho, temperature;
};

// A block of layered, noisy material cut through by a slab `gapCells` wide.
SplitBody makeSplitBlock(int res, float gapCells) {
    SplitBody b;
    const Sdf block = box(Vec3(0.6f, 0.25f, 0.3f));
    const GridShape gs = fitGridShape(block.bounds(), res, kBand);
    const Sdf cut = subtract(block, translate(box(Vec3(0.5f * gapCells * gs.spacing, 1.0f, 1.0f)),
                                              Vec3(0.1f, 0.0f, 0.0f)));
    buildLevelSet(cut, gs, kBand, &b.ls);
    DensityDef d;
    d.kind = DensityKind::Noise;
    d.base = 2500.0f;
    d.amplitude = 1000.0f;
    d.featureSize = 0.15f;
    fillDensity(d, gs, &b.rho);
    fillDensity([](const Vec3& p) { return 300.0f + 10.0f * p.x + p.y; }, gs, &b.temperature);
    return b;
}

// Sum of masses and mass-weighted centres over pieces, in the body's local frame.
void checkPiecesConserveMass(const SplitBody& b, const Components& c, const std::vector<Piece>& pieces) {
    for (VolumeMethod m : {VolumeMethod::CellCount, VolumeMethod::SubCell}) {
        const MassProperties whole = computeMassProperties(b.ls, b.rho, m);
        double mass = 0.0;
        Vec3d moment(0.0);
        for (const Piece& p : pieces) {
            const MassProperties mp = computeMassProperties(p.levelSet, p.density, m);
            mass += mp.mass;
            moment += mp.mass * mp.centerOfMass;
        }
        // Same cells, same weights, same densities, summed in another order: double rounding
        // (~1e-15) on float inputs; 1e-9 relative.
        EXPECT_NEAR(mass, whole.mass, 1e-9 * whole.mass) << int(m);
        // The pieces' centres of mass are in the same frame as the body's, so the mass-weighted
        // mean is the body's centre of mass (1e-7 m on a 1 m body: float cell centres).
        EXPECT_LT(glm::length(moment / mass - whole.centerOfMass), 1e-6) << int(m);
    }
    (void)c;
}

TEST(Pieces, SplitBlockCarriesDensityAndStaysInPlace) {
    const SplitBody b = makeSplitBlock(64, 6.0f);
    Components c;
    findComponents(b.ls, &c);
    ASSERT_EQ(c.count, 2);
    std::vector<Piece> pieces;
    extractPieces(b.ls, b.rho, {&b.temperature}, c, &pieces);
    ASSERT_EQ(pieces.size(), 2u);
    const int pad = paddingCells(kBand);
    const GridShape& src = b.ls.shape();
    for (int id = 0; id < 2; ++id) {
        const Piece& p = pieces[size_t(id)];
        const GridShape& gs = p.levelSet.shape();
        EXPECT_EQ(p.component, id);
        EXPECT_EQ(p.cellOffset, c.boxMin[size_t(id)] - pad);
        EXPECT_EQ(gs.size, c.boxMax[size_t(id)] - c.boxMin[size_t(id)] + 1 + 2 * pad);
        EXPECT_EQ(gs.spacing, src.spacing);
        EXPECT_EQ(p.levelSet.bandCells, b.ls.bandCells);
        ASSERT_EQ(p.fields.size(), 1u);
        int64_t own = 0;
        for (int k = 0; k < gs.size.z; ++k)
            for (int j = 0; j < gs.size.y; ++j)
                for (int i = 0; i < gs.size.x; ++i) {
                    const Vec3i s = Vec3i(i, j, k) + p.cellOffset;
                    // Same place in the body's frame (float rounding of origin + n h: 1e-6 m).
                    ASSERT_LT(glm::length(gs.cellCenter(i, j, k) - src.cellCenter(s.x, s.y, s.z)), 1e-6f);
                    const float v = p.levelSet.phi.at(i, j, k);
                    if (!src.contains(s.x, s.y, s.z)) {
                        EXPECT_GT(v, 0.0f);
                        continue;
                    }
                    const int32_t l = c.labels.at(s.x, s.y, s.z);
                    EXPECT_EQ(v < 0.0f, l == id);  // only its own cells are inside
                    if (l == id) {
                        ++own;
                        EXPECT_EQ(v, b.ls.phi.at(s.x, s.y, s.z));
                    }
                    EXPECT_EQ(p.density.at(i, j, k), b.rho.at(s.x, s.y, s.z));
                    EXPECT_EQ(p.fields[0].at(i, j, k), b.temperature.at(s.x, s.y, s.z));
                }
        EXPECT_EQ(own, c.cellCounts[size_t(id)]);
        // Bricks follow the new field.
        LevelSet check = p.levelSet;
        check.updateActiveBricks();
        for (int64_t br = 0; br < check.bricks.brickCount(); ++br)
            EXPECT_EQ(check.bricks.active(br), p.levelSet.bricks.active(br));
    }
    checkPiecesConserveMass(b, c, pieces);
}

// The World moves each piece's grids into a new body and keeps the Piece vector as scratch. The
// next split of the same shape must not take the moved-from grids for storage of the right
// shape (a crash in the pillars scene, when a body split on two steps in a row).
TEST(Pieces, ScratchWhoseGridsWereMovedOutIsRebuilt) {
    const SplitBody b = makeSplitBlock(32, 3.0f);
    Components c;
    findComponents(b.ls, &c);
    ASSERT_EQ(c.count, 2);
    std::vector<Piece> pieces;
    extractPieces(b.ls, b.rho, {&b.temperature}, c, &pieces);
    const std::vector<Piece> first = pieces;
    std::vector<LevelSet> bodies;
    for (Piece& p : pieces) {
        bodies.push_back(std::move(p.levelSet));
        ScalarGrid density = std::move(p.density);
        ScalarGrid temperature = std::move(p.fields[0]);
        EXPECT_EQ(p.levelSet.phi.cellCount(), 0);  // moved-from grids are empty, shape and all
        EXPECT_EQ(p.density.shape().size, Vec3i(0));
        EXPECT_EQ(density.shape(), first[size_t(p.component)].density.shape());
    }
    extractPieces(b.ls, b.rho, {&b.temperature}, c, &pieces);
    ASSERT_EQ(pieces.size(), first.size());
    for (size_t p = 0; p < pieces.size(); ++p) {
        EXPECT_EQ(pieces[p].levelSet.phi.data(), first[p].levelSet.phi.data());
        EXPECT_EQ(pieces[p].density.data(), first[p].density.data());
        EXPECT_EQ(pieces[p].fields[0].data(), first[p].fields[0].data());
        EXPECT_EQ(bodies[p].phi.data(), first[p].levelSet.phi.data());  // the moved grids intact
    }
}

TEST(Pieces, NarrowGapMassIsCountedOnce) {
    // A one-cell-and-a-bit gap: outside cells in the gap are near both pieces; each is given to
    // one piece, so sub-cell masses still add up.
    const SplitBody b = makeSplitBlock(48, 1.3f);
    Components c;
    findComponents(b.ls, &c);
    ASSERT_EQ(c.count, 2);
    std::vector<Piece> pieces;
    extractPieces(b.ls, b.rho, {}, c, &pieces);
    checkPiecesConserveMass(b, c, pieces);
}

TEST(Pieces, SeparateSpheresKeepTheirCentres) {
    const Vec3 ca(-0.45f, 0.05f, 0.0f), cb(0.4f, -0.05f, 0.1f);
    SplitBody b;
    const Sdf s = unite(translate(sphere(0.3f), ca), translate(sphere(0.25f), cb));
    buildLevelSet(s, fitGridShape(s.bounds(), 64, kBand), kBand, &b.ls);
    DensityDef d;
    fillDensity(d, b.ls.shape(), &b.rho);
    Components c;
    findComponents(b.ls, &c);
    ASSERT_EQ(c.count, 2);
    std::vector<Piece> pieces;
    extractPieces(b.ls, b.rho, {}, c, &pieces);
    // Component 0 is the one met first in memory order (lowest z first): sphere a reaches
    // lower z (0.0 - 0.3 < 0.1 - 0.25).
    const MassProperties pa = computeMassProperties(pieces[0].levelSet, pieces[0].density, VolumeMethod::SubCell);
    const MassProperties pb = computeMassProperties(pieces[1].levelSet, pieces[1].density, VolumeMethod::SubCell);
    // Each centre of mass is its sphere's centre in the body's frame; symmetric errors cancel
    // to far below a cell (0.02 h).
    const double h = b.ls.spacing();
    EXPECT_LT(glm::length(pa.centerOfMass - Vec3d(ca)), 0.02 * h);
    EXPECT_LT(glm::length(pb.centerOfMass - Vec3d(cb)), 0.02 * h);
    checkPiecesConserveMass(b, c, pieces);
}

TEST(Pieces, ComponentTouchingTheGridBorderGetsFullPadding) {
    // Inside cells reach the body's border; the piece grid extends past it with outside cells.
    LevelSet ls(GridShape{Vec3i(12, 10, 9), Vec3(0.0f), 0.1f}, 2.0f);
    for (int k = 0; k < 4; ++k)
        for (int j = 0; j < 3; ++j)
            for (int i = 0; i < 5; ++i) ls.phi.at(i, j, k) = -0.05f;
    ScalarGrid rho(ls.shape(), 1500.0f);
    Components c;
    findComponents(ls, &c);
    ASSERT_EQ(c.count, 1);
    std::vector<Piece> pieces;
    extractPieces(ls, rho, {}, c, &pieces);
    ASSERT_EQ(pieces.size(), 1u);
    const Piece& p = pieces[0];
    EXPECT_EQ(p.cellOffset, Vec3i(-3));  // padding ceil(2) + 1
    EXPECT_EQ(p.levelSet.shape().size, Vec3i(5, 3, 4) + 6);
    EXPECT_EQ(p.levelSet.phi.at(0, 0, 0), p.levelSet.bandWidth());
    EXPECT_EQ(p.density.at(0, 0, 0), 1500.0f);
    EXPECT_EQ(p.levelSet.phi.at(3, 3, 3), -0.05f);
    // Rows past the body's border are measured too (the piece's sums made while cropping).
    PieceOptions options;
    options.measure = true;
    extractPieces(ls, rho, {}, c, &pieces, options);
    const std::vector<int64_t> none;
    const MassProperties cropped = updateMassProperties(pieces[0].levelSet, pieces[0].density,
                                                        VolumeMethod::SubCell, &none, &pieces[0].massCache);
    const MassProperties full = computeMassProperties(pieces[0].levelSet, pieces[0].density, VolumeMethod::SubCell);
    EXPECT_EQ(cropped.mass, full.mass);
    EXPECT_EQ(cropped.centerOfMass, full.centerOfMass);
    EXPECT_GT(full.mass, 0.0);
}

TEST(Pieces, IdenticalForOneAndTwoThreads) {
    ThreadGuard guard;
    const SplitBody b = makeSplitBlock(40, 2.0f);
    Components c1, c2;
    std::vector<Piece> p1, p2;
    setThreadCount(1);
    findComponents(b.ls, &c1);
    extractPieces(b.ls, b.rho, {&b.temperature}, c1, &p1);
    setThreadCount(2);
    findComponents(b.ls, &c2);
    extractPieces(b.ls, b.rho, {&b.temperature}, c2, &p2);
    ASSERT_EQ(c1.count, c2.count);
    EXPECT_EQ(c1.labels.data(), c2.labels.data());
    ASSERT_EQ(p1.size(), p2.size());
    for (size_t i = 0; i < p1.size(); ++i) {
        EXPECT_EQ(p1[i].levelSet.phi.data(), p2[i].levelSet.phi.data());
        EXPECT_EQ(p1[i].density.data(), p2[i].density.data());
        EXPECT_EQ(p1[i].fields[0].data(), p2[i].fields[0].data());
    }
}

// Brute-force owner of an outside cell: the nearest inside cell within Chebyshev radius 2, by the
// key (squared distance, |dz|, |dy|, dz, dy, dx).
int32_t referenceOwner(const LabelGrid& labels, int i, int j, int k) {
    std::array<int, 6> best{};
    int32_t owner = -1;
    for (int dz = -2; dz <= 2; ++dz)
        for (int dy = -2; dy <= 2; ++dy)
            for (int dx = -2; dx <= 2; ++dx) {
                if (!labels.shape().contains(i + dx, j + dy, k + dz)) continue;
                const int32_t l = labels.at(i + dx, j + dy, k + dz);
                if (l < 0) continue;
                const std::array<int, 6> key = {dx * dx + dy * dy + dz * dz, std::abs(dz), std::abs(dy),
                                                dz, dy, dx};
                if (owner < 0 || key < best) {
                    best = key;
                    owner = l;
                }
            }
    return owner;
}

// Random fields with hundreds of small components, most outside cells near several: every cell of
// every piece is what the rules of extractPieces give with the brute-force owner.
TEST(Pieces, ContestedCellsGoToTheNearestComponent) {
    std::mt19937 rng(11);
    std::uniform_real_distribution<float> u(-1.0f, 1.0f);
    for (int trial = 0; trial < 6; ++trial) {
        const float h = 0.1f;
        LevelSet ls(GridShape{Vec3i(20 + trial, 18, 16), Vec3(0.0f), h}, 2.0f);
        for (float& v : ls.phi.data()) v = (u(rng) + 0.45f) * 2.0f * h;
        ScalarGrid rho(ls.shape(), 1000.0f);
        Components c;
        findComponents(ls, &c);
        ASSERT_GT(c.count, 20) << trial;
        std::vector<Piece> pieces;
        extractPieces(ls, rho, {}, c, &pieces);
        const float w = ls.bandWidth(), eps = kOccupancyWidthCells * h;
        int64_t raised = 0;
        for (const Piece& p : pieces) {
            const Vec3i n = p.levelSet.shape().size;
            for (int k = 0; k < n.z; ++k)
                for (int j = 0; j < n.y; ++j)
                    for (int i = 0; i < n.x; ++i) {
                        const Vec3i s = Vec3i(i, j, k) + p.cellOffset;
                        if (!ls.shape().contains(s.x, s.y, s.z)) continue;
                        const int32_t l = c.labels.at(s.x, s.y, s.z);
                        float expect = ls.phi.at(s.x, s.y, s.z);
                        if (l >= 0 && l != p.component) {
                            expect = w;
                        } else if (l < 0 && expect < eps) {
                            const int32_t owner = referenceOwner(c.labels, s.x, s.y, s.z);
                            if (owner >= 0 && owner != p.component) {
                                expect = std::max(expect, eps);
                                ++raised;
                            }
                        }
                        ASSERT_EQ(p.levelSet.phi.at(i, j, k), expect) << trial << " piece " << p.component;
                    }
        }
        EXPECT_GT(raised, 100) << trial;
    }
}

// Pieces built on recycled storage (the World's GridStoragePool) are the same, bit for bit, as
// pieces on fresh storage: every value of every grid is written, whatever the storage held.
TEST(Pieces, PooledStorageIsFullyOverwritten) {
    const SplitBody b = makeSplitBlock(160, 3.0f);  // grids of 3.4 MB: large enough to pool
    Components c;
    findComponents(b.ls, &c);
    ASSERT_EQ(c.count, 2);
    std::vector<Piece> fresh;
    extractPieces(b.ls, b.rho, {&b.temperature}, c, &fresh);

    GridStoragePool pool;
    std::vector<const float*> given;
    for (int n = 0; n < 6; ++n) {  // two pieces' phi, density and temperature, full of NaN
        std::vector<float> junk(size_t(b.ls.phi.cellCount()), std::nanf(""));
        given.push_back(junk.data());
        pool.give(std::move(junk));
    }
    ASSERT_EQ(pool.bufferCount(), 6u);
    std::vector<Piece> pooled;
    PieceOptions options;
    options.pool = &pool;
    extractPieces(b.ls, b.rho, {&b.temperature}, c, &pooled, options);
    EXPECT_EQ(pool.bufferCount(), 0u);
    ASSERT_EQ(pooled.size(), fresh.size());
    for (size_t p = 0; p < pooled.size(); ++p) {
        for (const ScalarGrid* g : {&pooled[p].levelSet.phi, &pooled[p].density, &pooled[p].fields[0]})
            EXPECT_NE(std::find(given.begin(), given.end(), g->data().data()), given.end());
        EXPECT_EQ(pooled[p].levelSet.shape(), fresh[p].levelSet.shape());
        EXPECT_EQ(pooled[p].levelSet.phi.data(), fresh[p].levelSet.phi.data());
        EXPECT_EQ(pooled[p].density.data(), fresh[p].density.data());
        EXPECT_EQ(pooled[p].fields[0].data(), fresh[p].fields[0].data());
        for (int64_t br = 0; br < fresh[p].levelSet.bricks.brickCount(); ++br)
            EXPECT_EQ(pooled[p].levelSet.bricks.flags(br), fresh[p].levelSet.bricks.flags(br));
    }
}

void expectSameMeasures(const MassProperties& a, const MassProperties& b) {
    EXPECT_EQ(a.volume, b.volume);
    EXPECT_EQ(a.mass, b.mass);
    EXPECT_EQ(a.insideCells, b.insideCells);
    for (int i = 0; i < 3; ++i) {
        EXPECT_EQ(a.centerOfMass[i], b.centerOfMass[i]);
        for (int j = 0; j < 3; ++j) EXPECT_EQ(a.inertia[i][j], b.inertia[i][j]);
    }
}

// The per-brick sums made while cropping (PieceOptions::measure) are the ones
// updateMassProperties makes: the pieces' measures from them are bitwise computeMassProperties',
// for either method and any thread count, and a later update of a few bricks stays exact.
TEST(Pieces, MeasuredWhileCroppedIsBitwiseComputeMassProperties) {
    ThreadGuard guard;
    const SplitBody b = makeSplitBlock(48, 2.0f);
    for (VolumeMethod m : {VolumeMethod::CellCount, VolumeMethod::SubCell})
        for (int threads : {1, 2}) {
            setThreadCount(threads);
            Components c;
            findComponents(b.ls, &c);
            ASSERT_EQ(c.count, 2);
            std::vector<Piece> pieces;
            PieceOptions options;
            options.measure = true;
            options.method = m;
            extractPieces(b.ls, b.rho, {&b.temperature}, c, &pieces, options);
            const std::vector<int64_t> none;
            for (Piece& p : pieces) {
                ASSERT_TRUE(p.massCache.valid);
                const MassProperties full = computeMassProperties(p.levelSet, p.density, m);
                expectSameMeasures(updateMassProperties(p.levelSet, p.density, m, &none, &p.massCache), full);
                // A brick eaten away afterwards: updating just that brick is still exact.
                const int64_t brick = p.levelSet.bricks.list(BrickMask::Active).front();
                Vec3i lo, hi;
                p.levelSet.bricks.cellRange(brick, &lo, &hi);
                for (int k = lo.z; k < hi.z; ++k)
                    for (int j = lo.y; j < hi.y; ++j)
                        for (int i = lo.x; i < hi.x; ++i)
                            p.levelSet.phi.at(i, j, k) += 0.3f * p.levelSet.spacing();
                const std::vector<int64_t> changed = {brick};
                expectSameMeasures(updateMassProperties(p.levelSet, p.density, m, &changed, &p.massCache),
                                   computeMassProperties(p.levelSet, p.density, m));
            }
        }
}

// A moving body cut in two: the pieces (measured while cropped, eq 6 velocities) carry the body's
// mass, linear momentum and angular momentum about its centre of mass.
TEST(Pieces, PiecesConserveMassMomentumAndAngularMomentum) {
    const SplitBody b = makeSplitBlock(64, 2.5f);
    Components c;
    findComponents(b.ls, &c);
    ASSERT_EQ(c.count, 2);
    std::vector<Piece> pieces;
    PieceOptions options;
    options.measure = true;
    extractPieces(b.ls, b.rho, {&b.temperature}, c, &pieces, options);
    const MassProperties whole = computeMassProperties(b.ls, b.rho, VolumeMethod::SubCell);
    const Vec3d v0(0.3, -1.2, 0.5), omega(2.0, -0.7, 1.1);  // m/s, rad/s (local frame)

    double mass = 0.0;
    Vec3d momentum(0.0), angular(0.0);
    const std::vector<int64_t> none;
    for (Piece& p : pieces) {
        const MassProperties mp =
            updateMassProperties(p.levelSet, p.density, VolumeMethod::SubCell, &none, &p.massCache);
        const Vec3d v(splitVelocity(Vec3(v0), Vec3(omega), Vec3(whole.centerOfMass), Vec3(mp.centerOfMass)));
        const Vec3d d = mp.centerOfMass - whole.centerOfMass;
        mass += mp.mass;
        momentum += mp.mass * v;
        angular += mp.inertia * omega + mp.mass * glm::cross(d, v);  // spin + orbit about the body's centre
    }
    const Vec3d wholeAngular = whole.inertia * omega;
    EXPECT_NEAR(mass, whole.mass, 1e-9 * whole.mass);
    // Float velocities (eq 6 in single precision): 1e-6 relative.
    EXPECT_LT(glm::length(momentum - whole.mass * v0), 1e-6 * whole.mass * glm::length(v0));
    EXPECT_LT(glm::length(angular - wholeAngular), 1e-5 * glm::length(wholeAngular));
}

// What keepPieceInPlace must leave in cell n of the body's phi for component `keep` (the rules
// of extractPieces, with the brute-force owner).
float expectedKeptPhi(const LevelSet& ls, const Components& c, int keep, int i, int j, int k) {
    const float w = ls.bandWidth(), eps = kOccupancyWidthCells * ls.spacing();
    // A brick wholly past the kept piece's padded box (where its cropped grid would end), within
    // reach of another piece (2 cells of its box): outside.
    const int pad = paddingCells(ls.bandCells);
    const Vec3i lo = Vec3i(i, j, k) / kBrickSize * kBrickSize;
    const Vec3i hi = glm::min(lo + kBrickSize, ls.shape().size) - 1;
    auto apart = [&](const Vec3i& a, const Vec3i& b) {  // the brick and the box [a, b] are apart
        return glm::any(glm::lessThan(hi, a)) || glm::any(glm::greaterThan(lo, b));
    };
    bool reached = false;
    for (int o = 0; o < c.count; ++o)
        if (o != keep) reached |= !apart(c.boxMin[size_t(o)] - 2, c.boxMax[size_t(o)] + 2);
    if (reached && apart(c.boxMin[size_t(keep)] - pad, c.boxMax[size_t(keep)] + pad))
        return std::max(ls.phi.at(i, j, k), w);
    const int32_t l = c.labels.at(i, j, k);
    const float v = ls.phi.at(i, j, k);
    if (l >= 0) return l == keep ? v : w;
    if (v < eps) {
        const int32_t owner = referenceOwner(c.labels, i, j, k);
        if (owner >= 0 && owner != keep) return std::max(v, eps);
    }
    return v;
}

// The largest piece stays on the body's grids: every cell follows extractPieces' rules, the
// flags follow the new field (Active exactly where band cells are, Dirty where phi changed), and
// the measures made from the updated sums are bitwise computeMassProperties' of the result. With
// the cropped pieces, the body's mass is kept. Hundreds of tiny components (contested cells
// everywhere, every brick in reach) and a cut block (bricks with no band cell, cleared whole).
TEST(Pieces, KeptPieceInPlaceFollowsTheRulesOfACroppedPiece) {
    ThreadGuard guard;
    std::mt19937 rng(5);
    std::uniform_real_distribution<float> u(-1.0f, 1.0f);
    std::vector<SplitBody> bodies;
    for (int trial = 0; trial < 2; ++trial) {
        SplitBody b;
        const float h = 0.1f;
        b.ls = LevelSet(GridShape{Vec3i(21 + trial, 18, 17), Vec3(0.0f), h}, 2.0f);
        for (float& v : b.ls.phi.data()) v = std::clamp((u(rng) + 0.45f) * 2.0f * h, -2.0f * h, 2.0f * h);
        b.ls.updateActiveBricks();
        b.rho = ScalarGrid(b.ls.shape(), 1000.0f);
        bodies.push_back(std::move(b));
    }
    bodies.push_back(makeSplitBlock(64, 3.0f));
    for (size_t t = 0; t < bodies.size(); ++t)
        for (VolumeMethod m : {VolumeMethod::CellCount, VolumeMethod::SubCell})
            for (int threads : {1, 2}) {
                setThreadCount(threads);
                const SplitBody& b = bodies[t];
                Components c;
                findComponents(b.ls, &c);
                ASSERT_GE(c.count, 2) << t;
                int keep = 0;
                for (int n = 1; n < c.count; ++n)
                    if (c.cellCounts[size_t(n)] > c.cellCounts[size_t(keep)]) keep = n;
                std::vector<Piece> pieces;
                PieceOptions options;
                options.measure = true;
                options.method = m;
                options.keep = keep;
                extractPieces(b.ls, b.rho, {}, c, &pieces, options);
                EXPECT_EQ(pieces[size_t(keep)].levelSet.phi.cellCount(), 0);  // not built
                LevelSet kept = b.ls;
                kept.bricks.clearAll(BrickMask::Dirty);
                MassCache cache;
                updateMassProperties(kept, b.rho, m, nullptr, &cache);  // the body's sums
                const MassProperties mp = keepPieceInPlace(c, keep, b.rho, {}, m, &kept, &cache);
                expectSameMeasures(mp, computeMassProperties(kept, b.rho, m));
                const Vec3i n = b.ls.shape().size;
                int64_t changed = 0;
                for (int k = 0; k < n.z; ++k)
                    for (int j = 0; j < n.y; ++j)
                        for (int i = 0; i < n.x; ++i) {
                            const float e = expectedKeptPhi(b.ls, c, keep, i, j, k);
                            ASSERT_EQ(kept.phi.at(i, j, k), e) << t << " " << i << " " << j << " " << k;
                            if (e != b.ls.phi.at(i, j, k)) {
                                ++changed;
                                EXPECT_TRUE(kept.bricks.dirty(kept.bricks.brickIndex(
                                    i / kBrickSize, j / kBrickSize, k / kBrickSize)));
                            }
                        }
                EXPECT_GT(changed, 0) << t;
                LevelSet flags = kept;
                flags.updateActiveBricks();
                for (int64_t br = 0; br < kept.bricks.brickCount(); ++br)
                    ASSERT_EQ(kept.bricks.active(br), flags.bricks.active(br)) << t << " brick " << br;
                // Mass: the kept piece and the cropped ones add up to the body.
                double mass = mp.mass;
                for (int p = 0; p < c.count; ++p)
                    if (p != keep) mass += computeMassProperties(pieces[size_t(p)].levelSet,
                                                                 pieces[size_t(p)].density, m).mass;
                const double whole = computeMassProperties(b.ls, b.rho, m).mass;
                EXPECT_NEAR(mass, whole, 1e-9 * whole) << t;
            }
}

// Acid and gas are amounts: split between the pieces, never duplicated, with or without a kept
// piece. Acid sits in the film around every piece, in the gap between them too, where each
// piece's padded grid sees the other's film.
TEST(Pieces, AmountsAreSplitNotDuplicated) {
    SplitBody b = makeSplitBlock(64, 5.0f);
    b.ls.updateActiveBricks();
    const float h = b.ls.spacing();
    ScalarGrid acid(b.ls.shape(), 0.0f);
    std::mt19937 rng(3);
    std::uniform_real_distribution<float> u(0.5f, 2.0f);
    for (int64_t n = 0; n < acid.cellCount(); ++n) {
        const float v = b.ls.phi[n];
        if (v > 0.0f && v <= 1.5f * h) acid[n] = u(rng);  // the film (chem/chemistry.h)
    }
    const double h3 = double(h) * h * h;
    auto moles = [&](const ScalarGrid& g) {
        double sum = 0.0;
        for (float a : g.data()) sum += double(a) * h3;
        return sum;
    };
    const double before = moles(acid);
    Components c;
    findComponents(b.ls, &c);
    ASSERT_EQ(c.count, 2);
    for (int keep : {-1, 0, 1}) {
        std::vector<Piece> pieces;
        PieceOptions options;
        options.keep = keep;
        options.amountFields = 0b10u;  // the second field: temperature is copied, acid split
        extractPieces(b.ls, b.rho, {&b.temperature, &acid}, c, &pieces, options);
        ScalarGrid keptAcid = acid;
        double after = 0.0;
        if (keep >= 0) {
            LevelSet kept = b.ls;
            MassCache cache;
            keepPieceInPlace(c, keep, b.rho, {&keptAcid}, VolumeMethod::SubCell, &kept, &cache);
            after += moles(keptAcid);
        }
        // Every film cell's acid is in exactly one piece, unchanged.
        std::vector<int> holders(size_t(acid.cellCount()), 0);
        for (int p = 0; p < c.count; ++p) {
            if (p == keep) continue;
            const Piece& piece = pieces[size_t(p)];
            after += moles(piece.fields[1]);
            const Vec3i n = piece.levelSet.shape().size;
            for (int k = 0; k < n.z; ++k)
                for (int j = 0; j < n.y; ++j)
                    for (int i = 0; i < n.x; ++i) {
                        const Vec3i s = Vec3i(i, j, k) + piece.cellOffset;
                        const float a = piece.fields[1].at(i, j, k);
                        EXPECT_EQ(piece.fields[0].at(i, j, k),
                                  b.temperature.clamped(s.x, s.y, s.z));  // copied, clamped
                        if (a == 0.0f) continue;
                        ASSERT_TRUE(b.ls.shape().contains(s.x, s.y, s.z));
                        ASSERT_EQ(a, acid.at(s.x, s.y, s.z));
                        ++holders[size_t(acid.index(s.x, s.y, s.z))];
                    }
        }
        for (int64_t n = 0; n < acid.cellCount(); ++n) {
            if (acid[n] == 0.0f) continue;
            if (keep >= 0 && keptAcid[n] != 0.0f) {
                ASSERT_EQ(keptAcid[n], acid[n]);
                ++holders[size_t(n)];
            }
            ASSERT_EQ(holders[size_t(n)], 1) << "keep " << keep << " cell " << n;
        }
        EXPECT_NEAR(after, before, 1e-9 * before) << keep;
        // Both faces of the gap had acid: the pieces each took some.
        for (int p = 0; p < c.count; ++p) {
            if (p == keep) continue;
            EXPECT_GT(moles(pieces[size_t(p)].fields[1]), 0.2 * before) << keep;
        }
    }
}

TEST(Pieces, SplitVelocityIsEq6) {
    const Vec3 v = splitVelocity(Vec3(1.0f, 0.0f, 0.0f), Vec3(0.0f, 0.0f, 2.0f), Vec3(0.0f),
                                 Vec3(0.5f, 0.0f, 0.0f));
    // omega x d = (0,0,2) x (0.5,0,0) = (0, 1, 0)
    EXPECT_FLOAT_EQ(v.x, 1.0f);
    EXPECT_FLOAT_EQ(v.y, 1.0f);
    EXPECT_FLOAT_EQ(v.z, 0.0f);
}

}  // namespace
}  // namespace corrode
