#include "rigid/rigid_shape.h"
#include "mesh/marching_cubes.h"

#include <gtest/gtest.h>

#include <cstring>

#include <algorithm>
#include <array>
#include <cmath>
#include <random>

#include "core/parallel.h"
#include "mesh/marching_cubes_table.h"
#include "mesh_test_fields.h"

namespace corrode {
namespace {

using test::makeLevelSet;

ScalarGrid constantGrid(int n, float value) {
    GridShape shape;
    shape.size = Vec3i(n);
    return ScalarGrid(shape, value);
}

void expectClosedManifold(const TriMesh& m, const char* what) {
    const MeshTopology t = computeTopology(m);
    EXPECT_EQ(t.boundaryEdges, 0) << what;
    EXPECT_EQ(t.nonManifoldEdges, 0) << what;
    EXPECT_EQ(t.misorientedEdges, 0) << what;
    EXPECT_EQ(test::countNonManifoldVertices(m), 0) << what;
    // A closed orientable surface has an even Euler characteristic, 2 (components - genus).
    EXPECT_EQ(t.eulerCharacteristic() % 2, 0) << what;
    EXPECT_EQ(m.normals.size(), m.positions.size()) << what;
}

void expectSameMesh(const TriMesh& a, const TriMesh& b) {
    ASSERT_EQ(a.positions.size(), b.positions.size());
    ASSERT_EQ(a.indices.size(), b.indices.size());
    EXPECT_TRUE(a.positions == b.positions);
    EXPECT_TRUE(a.normals == b.normals);
    EXPECT_TRUE(a.indices == b.indices);
}

// --- the case table ---------------------------------------------------------------------------

TEST(MarchingCubesTable, EntriesUseExactlyTheCrossedEdges) {
    const mc::CaseTable& table = mc::caseTable();
    EXPECT_EQ(table.ambiguousFaces[0], 0);
    EXPECT_EQ(table.ambiguousFaces[255], 0);
    // Checkerboard corners: every face ambiguous.
    EXPECT_EQ(table.ambiguousFaces[0x69], 0x3f);
    EXPECT_EQ(table.ambiguousFaces[0x96], 0x3f);
    for (int c = 0; c < 256; ++c) {
        int ambiguous = 0;
        for (int f = 0; f < 6; ++f) ambiguous += (table.ambiguousFaces[c] >> f) & 1;
        const uint32_t end = c < 255 ? table.offset[c + 1] : uint32_t(table.entries.size());
        ASSERT_EQ(end - table.offset[c], 1u << ambiguous) << "case " << c;
        int crossed = 0;
        for (int e = 0; e < 12; ++e)
            if (((c >> mc::edgeCorner(e, 0)) & 1) != ((c >> mc::edgeCorner(e, 1)) & 1))
                crossed |= 1 << e;
        for (uint32_t i = table.offset[c]; i < end; ++i) {
            const mc::CaseEntry& entry = table.entries[i];
            int used = 0;
            for (int s = 0; s < 3 * entry.triangleCount; ++s) {
                const int slot = entry.triangles[s];
                if (slot < mc::kCentroidSlot) used |= 1 << slot;
                else EXPECT_LT(slot - mc::kCentroidSlot, entry.centroidCount);
            }
            EXPECT_EQ(used, crossed) << "case " << c << " entry " << i;
        }
    }
}

TEST(MarchingCubesTable, FaceCornersAreCounterClockwiseFromOutside) {
    for (int f = 0; f < 6; ++f) {
        const int axis = f / 2;
        const float side = (f & 1) ? 1.0f : -1.0f;
        auto pos = [](int c) { return Vec3(float(c & 1), float((c >> 1) & 1), float((c >> 2) & 1)); };
        const Vec3 p0 = pos(mc::faceCorner(f, 0)), p1 = pos(mc::faceCorner(f, 1));
        const Vec3 p2 = pos(mc::faceCorner(f, 2));
        const Vec3 n = glm::cross(p1 - p0, p2 - p1);
        EXPECT_EQ(n[axis], side) << "face " << f;
    }
}

// --- tiny known cases -------------------------------------------------------------------------

TEST(MarchingCubes, UniformFieldsGiveNoTriangles) {
    TriMesh m;
    marchingCubes(constantGrid(10, -1.0f), &m);
    EXPECT_EQ(m.triangleCount(), 0u);
    EXPECT_EQ(m.positions.size(), 0u);
    marchingCubes(constantGrid(10, 1.0f), &m);
    EXPECT_EQ(m.triangleCount(), 0u);
    EXPECT_EQ(m.positions.size(), 0u);
}

TEST(MarchingCubes, DegenerateGridsDoNotBreak) {
    TriMesh m;
    marchingCubes(ScalarGrid(), &m);  // empty grid
    EXPECT_EQ(m.triangleCount(), 0u);
    marchingCubes(constantGrid(1, -1.0f), &m);  // one sample: no cube
    EXPECT_EQ(m.triangleCount(), 0u);
    // A single cube whose inside corner is on the border: one open triangle, no crash.
    ScalarGrid g = constantGrid(2, 1.0f);
    g.at(0, 0, 0) = -1.0f;
    marchingCubes(g, &m);
    EXPECT_EQ(m.triangleCount(), 1u);
    EXPECT_EQ(m.positions.size(), 3u);
}

TEST(MarchingCubes, SingleInsideCellGivesOctahedron) {
    ScalarGrid g = constantGrid(3, 1.0f);
    g.at(1, 1, 1) = -1.0f;
    TriMesh m;
    marchingCubes(g, &m);
    // Six crossed edges (centre to each face neighbour), one triangle in each of the 8 cubes.
    EXPECT_EQ(m.positions.size(), 6u);
    EXPECT_EQ(m.triangleCount(), 8u);
    const MeshTopology t = computeTopology(m);
    EXPECT_TRUE(t.closedAndOriented());
    EXPECT_EQ(t.eulerCharacteristic(), 2);
    // Values -1 and +1: crossings at edge midpoints, half a cell from the centre sample (1.5).
    const Vec3 centre(1.5f);
    for (size_t v = 0; v < m.positions.size(); ++v) {
        EXPECT_NEAR(glm::length(m.positions[v] - centre), 0.5f, 1e-6f);  // float rounding
        EXPECT_GT(glm::dot(m.normals[v], m.positions[v] - centre), 0.0f);
    }
    // Octahedron with vertices 0.5 from its centre: volume 4/3 * 0.5^3.
    EXPECT_NEAR(computeEnclosedVolume(m), 4.0 / 3.0 * 0.125, 1e-6);  // float rounding
}

TEST(MarchingCubes, HollowBlockHasInwardFacingCavity) {
    // A 3^3 block of inside samples with its centre sample outside: an outer shell plus an
    // inverted octahedron around the cavity. Two spheres: Euler characteristic 4.
    ScalarGrid g = constantGrid(5, 1.0f);
    for (int k = 1; k <= 3; ++k)
        for (int j = 1; j <= 3; ++j)
            for (int i = 1; i <= 3; ++i) g.at(i, j, k) = -1.0f;
    g.at(2, 2, 2) = 1.0f;
    TriMesh m;
    marchingCubes(g, &m);
    expectClosedManifold(m, "hollow block");
    EXPECT_EQ(computeTopology(m).eulerCharacteristic(), 4);
    TriMesh solid;
    g.at(2, 2, 2) = -1.0f;
    marchingCubes(g, &solid);
    // The cavity is the octahedron of volume 1/6 cell, subtracted from the solid block.
    EXPECT_NEAR(computeEnclosedVolume(solid) - computeEnclosedVolume(m), 1.0 / 6.0, 1e-5);
}

// --- analytic shapes --------------------------------------------------------------------------

TEST(MarchingCubes, SphereIsClosedWithAnalyticAreaAndVolume) {
    const float h = 0.05f;  // non-unit spacing, so metres and cells are not confused
    const float r = 20.0f * h;
    const Vec3 c = Vec3(24.3f, 23.8f, 24.1f) * h;  // off the sample lattice
    const LevelSet ls = makeLevelSet(Vec3i(48), h, test::sphereSdf(c, r));
    TriMesh m;
    marchingCubes(ls.phi, &m);
    const MeshTopology t = computeTopology(m);
    EXPECT_TRUE(t.closedAndOriented());
    EXPECT_EQ(t.eulerCharacteristic(), 2);
    EXPECT_EQ(test::countNonManifoldVertices(m), 0);
    // Brief's bound of 1%. The flat facets of an exact SDF's zero set deviate from the sphere by
    // O(h^2 / r), i.e. (1/20)^2-order relative errors; measured -0.08% (area), -0.15% (volume).
    const double area = 4.0 * kPi * r * r, volume = 4.0 / 3.0 * kPi * r * r * r;
    EXPECT_NEAR(computeArea(m), area, 0.01 * area);
    EXPECT_NEAR(computeEnclosedVolume(m), volume, 0.01 * volume);
    for (const Vec3& p : m.positions) {
        // Linear interpolation of a sphere SDF along an edge of length h misses the surface by
        // at most about h^2 / (8 r) = h / 160; 0.02 h leaves room for float rounding.
        ASSERT_NEAR(glm::length(p - c), r, 0.02f * h);
    }
}

TEST(MarchingCubes, EachCrossedEdgeGivesOneSharedVertex) {
    // Vertices live on grid edges and are shared by the (up to four) cubes around each edge: the
    // vertex count equals the number of sample pairs with opposite signs, and no two vertices
    // coincide. (A smooth sphere has no loop needing a centroid vertex.)
    const LevelSet ls = makeLevelSet(Vec3i(40), 1.0f, test::sphereSdf(Vec3(19.6f, 20.3f, 20.1f), 15.0f));
    int64_t crossed = 0;
    const Vec3i n = ls.phi.size();
    for (int k = 0; k < n.z; ++k)
        for (int j = 0; j < n.y; ++j)
            for (int i = 0; i < n.x; ++i) {
                const bool in = ls.phi.at(i, j, k) < 0.0f;
                if (i + 1 < n.x) crossed += in != (ls.phi.at(i + 1, j, k) < 0.0f);
                if (j + 1 < n.y) crossed += in != (ls.phi.at(i, j + 1, k) < 0.0f);
                if (k + 1 < n.z) crossed += in != (ls.phi.at(i, j, k + 1) < 0.0f);
            }
    TriMesh m;
    marchingCubes(ls.phi, &m);
    EXPECT_EQ(int64_t(m.positions.size()), crossed);
    std::vector<std::array<float, 3>> sorted;
    for (const Vec3& p : m.positions) sorted.push_back({p.x, p.y, p.z});
    std::sort(sorted.begin(), sorted.end());
    EXPECT_EQ(std::adjacent_find(sorted.begin(), sorted.end()), sorted.end());
    // Every vertex is used.
    std::vector<int> uses(m.positions.size(), 0);
    for (uint32_t i : m.indices) ++uses[i];
    EXPECT_EQ(std::count(uses.begin(), uses.end(), 0), 0);
}

TEST(MarchingCubes, SphereNormalsAreUnitAndOutward) {
    const float h = 1.0f, r = 20.0f;
    const Vec3 c(24.3f, 23.8f, 24.1f);
    const LevelSet ls = makeLevelSet(Vec3i(48), h, test::sphereSdf(c, r));
    TriMesh m;
    marchingCubes(ls.phi, &m);
    ASSERT_EQ(m.normals.size(), m.positions.size());
    ASSERT_GT(m.positions.size(), 1000u);
    for (size_t v = 0; v < m.positions.size(); ++v) {
        const Vec3 n = m.normals[v];
        EXPECT_NEAR(glm::length(n), 1.0f, 1e-5f);  // float normalisation
        // Central differences of a sphere SDF point along the radius up to O((h/r)^2); the lerp
        // between the edge's two samples stays between directions h/r = 0.05 rad apart. So the
        // cosine is above cos(0.05) = 0.9988; 0.995 adds margin.
        EXPECT_GT(glm::dot(n, glm::normalize(m.positions[v] - c)), 0.995f);
    }
    // Triangles are counter-clockwise from outside: geometric normals agree with the vertices'.
    for (size_t f = 0; f < m.indices.size(); f += 3) {
        const Vec3 a = m.positions[m.indices[f]], b = m.positions[m.indices[f + 1]];
        const Vec3 d = m.positions[m.indices[f + 2]];
        const Vec3 fn = glm::cross(b - a, d - a);
        if (glm::length(fn) < 1e-6f) continue;  // skip slivers with no reliable direction
        EXPECT_GT(glm::dot(fn, m.normals[m.indices[f]]), 0.0f);
    }
}

TEST(MarchingCubes, TorusHasGenusOne) {
    const Vec3 c(24.2f, 23.9f, 24.4f);
    const LevelSet ls = makeLevelSet(Vec3i(48), 1.0f, test::torusSdf(c, 14.0f, 5.0f));
    TriMesh m;
    marchingCubes(ls.phi, &m);
    const MeshTopology t = computeTopology(m);
    EXPECT_TRUE(t.closedAndOriented());
    EXPECT_EQ(t.eulerCharacteristic(), 0);
    // Pappus: 2 pi^2 R r^2. Same O((h/r)^2) facet error as the sphere, with r = 5 cells: 2%
    // (measured -0.8%).
    const double exact = 2.0 * kPi * kPi * 14.0 * 25.0;
    EXPECT_NEAR(computeEnclosedVolume(m), exact, 0.02 * exact);
}

TEST(MarchingCubes, BoxIsClosedWithNearExactVolume) {
    // Box faces halfway between sample planes; its 12 edges and 8 corners are chamfered by the
    // linear interpolation, which removes at most about h^2 / 2 of cross-section per unit edge
    // length: 4 * (20 + 16 + 12) * 0.5 = 96 cells^3 of 20 * 16 * 12 = 3840, i.e. 2.5%; bound 3%
    // (measured -0.6%).
    const Vec3 half(10.0f, 8.0f, 6.0f);
    const LevelSet ls = makeLevelSet(Vec3i(32), 1.0f, test::boxSdf(Vec3(16.0f), half));
    TriMesh m;
    marchingCubes(ls.phi, &m);
    const MeshTopology t = computeTopology(m);
    EXPECT_TRUE(t.closedAndOriented());
    EXPECT_EQ(t.eulerCharacteristic(), 2);
    const double exact = 8.0 * half.x * half.y * half.z;
    EXPECT_NEAR(computeEnclosedVolume(m), exact, 0.03 * exact);
    EXPECT_LT(computeEnclosedVolume(m), exact);  // chamfers only remove volume
}

TEST(MarchingCubes, GridSizesThatAreNotBrickMultiples) {
    // 17 = 2 bricks + 1 sample: the last brick row owns samples but no cubes.
    for (int n : {9, 12, 17, 21}) {
        const float r = 0.5f * float(n) - 2.5f;
        const Vec3 c(0.5f * float(n) + 0.1f);
        const LevelSet ls = makeLevelSet(Vec3i(n, n + 3, n + 5), 1.0f, test::sphereSdf(c, r));
        TriMesh m;
        marchingCubes(ls.phi, &m);
        expectClosedManifold(m, "odd grid");
        EXPECT_EQ(computeTopology(m).eulerCharacteristic(), 2) << n;
        EXPECT_GT(computeEnclosedVolume(m), 0.0) << n;
    }
}

// --- arbitrary fields: no ambiguity cracks ----------------------------------------------------

TEST(MarchingCubes, EveryCubeCaseClosesInsideAnOutsideBorder) {
    // The cube between samples 1 and 2 of a 4^3 grid takes each of the 256 sign patterns with
    // random magnitudes (so both asymptotic-decider outcomes occur); its neighbours see the same
    // faces next to the outside border.
    std::mt19937 rng(7);
    std::uniform_real_distribution<float> mag(0.05f, 1.0f);
    for (int c = 0; c < 256; ++c)
        for (int trial = 0; trial < 8; ++trial) {
            ScalarGrid g = constantGrid(4, 1.0f);
            for (int corner = 0; corner < 8; ++corner) {
                const bool inside = (c >> corner) & 1;
                g.at(1 + (corner & 1), 1 + ((corner >> 1) & 1), 1 + ((corner >> 2) & 1)) =
                    inside ? -mag(rng) : mag(rng);
            }
            TriMesh m;
            marchingCubes(g, &m);
            const MeshTopology t = computeTopology(m);
            ASSERT_TRUE(t.closedAndOriented()) << "case " << c << " trial " << trial;
            ASSERT_EQ(test::countNonManifoldVertices(m), 0) << "case " << c;
            EXPECT_EQ(m.triangleCount() == 0, c == 0) << "case " << c;
            if (c != 0) {
                EXPECT_GT(computeEnclosedVolume(m), 0.0) << "case " << c;
            }
        }
}

TEST(MarchingCubes, RandomSineFieldsGiveClosedManifolds) {
    for (unsigned seed = 1; seed <= 6; ++seed) {
        const ScalarGrid g = test::noiseField(33, seed, 8, 0.6f);
        TriMesh m;
        marchingCubes(g, &m);
        EXPECT_GT(m.triangleCount(), 100u) << "seed " << seed;
        expectClosedManifold(m, "sines");
    }
}

TEST(MarchingCubes, WhiteNoiseFieldsGiveClosedManifolds) {
    // Independent random values per sample: most cubes are ambiguous somewhere.
    for (unsigned seed = 1; seed <= 4; ++seed) {
        std::mt19937 rng(seed);
        std::uniform_real_distribution<float> u(-1.0f, 1.0f);
        ScalarGrid g = constantGrid(20, 1.0f);
        for (int k = 1; k < 19; ++k)
            for (int j = 1; j < 19; ++j)
                for (int i = 1; i < 19; ++i) g.at(i, j, k) = u(rng);
        TriMesh m;
        marchingCubes(g, &m);
        EXPECT_GT(m.triangleCount(), 1000u);
        expectClosedManifold(m, "white noise");
    }
}

// --- incremental re-meshing -------------------------------------------------------------------

TEST(MarchingCubesBricks, FirstUpdateMeshesEverythingAndClearsDirty) {
    LevelSet ls = makeLevelSet(Vec3i(48), 1.0f, test::sphereSdf(Vec3(24.2f), 14.0f));
    BrickMesher mesher;
    mesher.update(&ls);
    EXPECT_EQ(mesher.remeshedBrickCount(), ls.bricks.brickCount());  // LevelSet starts all Dirty
    EXPECT_EQ(ls.bricks.count(BrickMask::Dirty), 0);
    TriMesh full;
    marchingCubes(ls.phi, &full);
    expectSameMesh(mesher.mesh(), full);
    EXPECT_EQ(mesher.stats().triangles, int64_t(full.triangleCount()));
    EXPECT_GT(mesher.stats().surfaceBricks, 0);
    // Nothing dirty: nothing re-meshed, same mesh.
    mesher.update(&ls);
    EXPECT_EQ(mesher.remeshedBrickCount(), 0);
    expectSameMesh(mesher.mesh(), full);
}

TEST(MarchingCubesBricks, ChangingOneBrickRemeshesOnlyItsNeighbourhood) {
    LevelSet ls = makeLevelSet(Vec3i(48), 1.0f, test::sphereSdf(Vec3(24.2f), 14.0f));
    BrickMesher mesher;
    mesher.update(&ls);

    // Carve a dent into the brick holding the sphere's +x pole (cell 38, 24, 24).
    const Vec3i brick(38 / kBrickSize, 24 / kBrickSize, 24 / kBrickSize);
    const int64_t b = ls.bricks.brickIndex(brick.x, brick.y, brick.z);
    Vec3i lo, hi;
    ls.bricks.cellRange(b, &lo, &hi);
    for (int k = lo.z; k < hi.z; ++k)
        for (int j = lo.y; j < hi.y; ++j)
            for (int i = lo.x; i < hi.x; ++i)
                ls.phi.at(i, j, k) += 1.5f * std::exp(-0.1f * float((j - 28) * (j - 28) + (k - 28) * (k - 28)));
    ls.bricks.set(b, BrickMask::Dirty);
    ls.updateActiveBricks();  // LevelSet contract: Active flags follow phi
    mesher.update(&ls);

    // The brick and its 26 neighbours (all inside the 6^3-brick grid).
    EXPECT_EQ(mesher.remeshedBrickCount(), 27);
    EXPECT_EQ(ls.bricks.count(BrickMask::Dirty), 0);
    TriMesh full;
    marchingCubes(ls.phi, &full);
    expectSameMesh(mesher.mesh(), full);
    EXPECT_TRUE(computeTopology(mesher.mesh()).closedAndOriented());

    // Same through the explicit-list entry point, for a corner brick (8 neighbours incl. itself).
    ls.phi.at(0, 0, 0) = 2.0f;
    mesher.update(ls.phi, {0});
    EXPECT_EQ(mesher.remeshedBrickCount(), 8);
    marchingCubes(ls.phi, &full);
    expectSameMesh(mesher.mesh(), full);
}

TEST(MarchingCubesBricks, ManyRandomEditsMatchFullRemesh) {
    // Random local edits of a noise field, each marking the touched bricks: the incremental mesh
    // always equals a from-scratch mesh, bit for bit. The noise is no distance field, so bricks
    // are never skipped by their Active flags here.
    LevelSet ls;
    GridShape shape;
    shape.size = Vec3i(33);
    ls.reset(shape);
    ls.phi = test::noiseField(33, 11, 8, 0.5f);
    BrickMesherSettings settings;
    settings.skipInactiveBricks = false;
    BrickMesher mesher(settings);
    mesher.update(&ls);
    std::mt19937 rng(3);
    std::uniform_int_distribution<int> cell(1, 31);
    std::uniform_real_distribution<float> dv(-0.8f, 0.8f);
    for (int step = 0; step < 20; ++step) {
        const Vec3i c(cell(rng), cell(rng), cell(rng));
        for (int k = c.z - 1; k <= c.z + 1; ++k)
            for (int j = c.y - 1; j <= c.y + 1; ++j)
                for (int i = c.x - 1; i <= c.x + 1; ++i)
                    if (i > 0 && j > 0 && k > 0 && i < 32 && j < 32 && k < 32)
                        ls.phi.at(i, j, k) += dv(rng);
        ls.bricks.markDirtyCells(c - 1, c + 1);
        mesher.update(&ls);
        EXPECT_LT(mesher.remeshedBrickCount(), ls.bricks.brickCount());
        TriMesh full;
        marchingCubes(ls.phi, &full);
        expectSameMesh(mesher.mesh(), full);
        EXPECT_TRUE(computeTopology(mesher.mesh()).closedAndOriented()) << "step " << step;
        // The mesher's box from its chunks' boxes is the box of the whole mesh, bit for bit.
        Vec3 lo, hi, plainLo, plainHi;
        mesher.bounds(&lo, &hi);
        computeBounds(mesher.mesh().positions, &plainLo, &plainHi);
        EXPECT_EQ(std::memcmp(&lo, &plainLo, sizeof(Vec3)), 0) << "step " << step;
        EXPECT_EQ(std::memcmp(&hi, &plainHi, sizeof(Vec3)), 0) << "step " << step;
    }
    // An empty mesh: (0, 0, 0) twice, as computeBounds gives.
    ls.phi.fill(1.0f);
    ls.bricks.markDirtyCells(Vec3i(0), Vec3i(32));
    mesher.update(&ls);
    ASSERT_TRUE(mesher.mesh().positions.empty());
    Vec3 lo(1.0f), hi(1.0f);
    mesher.bounds(&lo, &hi);
    EXPECT_EQ(lo, Vec3(0.0f));
    EXPECT_EQ(hi, Vec3(0.0f));
}

TEST(MarchingCubesBricks, SkippingInactiveBricksMatchesReadingThem) {
    // A sphere SDF with current Active flags: bricks away from the band are skipped unread, and
    // the mesh equals one that reads every sample. Then dents, each followed by the Active update
    // the LevelSet contract asks for.
    LevelSet ls = makeLevelSet(Vec3i(64), 1.0f, test::sphereSdf(Vec3(31.7f, 32.2f, 32.1f), 21.0f));
    BrickMesher mesher;
    mesher.update(&ls);
    EXPECT_GT(mesher.stats().skippedBricks, ls.bricks.brickCount() / 4);
    TriMesh full;
    marchingCubes(ls.phi, &full);
    expectSameMesh(mesher.mesh(), full);
    std::mt19937 rng(5);
    std::uniform_int_distribution<int> cell(8, 55);
    for (int step = 0; step < 10; ++step) {
        const Vec3i c(cell(rng), cell(rng), cell(rng));
        for (int k = c.z - 3; k <= c.z + 3; ++k)
            for (int j = c.y - 3; j <= c.y + 3; ++j)
                for (int i = c.x - 3; i <= c.x + 3; ++i)
                    ls.phi.at(i, j, k) = std::min(ls.phi.at(i, j, k) + 1.5f, ls.bandWidth());
        ls.bricks.markDirtyCells(c - 3, c + 3);
        ls.updateActiveBricks();
        mesher.update(&ls);
        marchingCubes(ls.phi, &full);
        expectSameMesh(mesher.mesh(), full);
    }
}

TEST(MarchingCubesBricks, OnlyChunksReadingChangedCellsNearTheSurfaceAreRebuilt) {
    // update(LevelSet*) after the first re-meshes only the chunks that read a changed cell whose
    // sign flipped or that is, or neighbours, an end of a crossed edge. Edits far inside or
    // outside, near the surface, flipping signs, on a brick's faces and on the grid's border of
    // a grid that is not a whole number of bricks (each marking its bricks Dirty): the mesh is
    // always bitwise a whole re-mesh, and the far edits re-mesh nothing.
    LevelSet ls = makeLevelSet(Vec3i(45, 38, 41), 1.0f, test::sphereSdf(Vec3(22.3f, 19.1f, 20.6f), 13.0f));
    BrickMesher mesher;
    mesher.update(&ls);
    auto edit = [&](const Vec3i& c, int r, float dv) {
        const Vec3i n = ls.phi.size();
        const Vec3i lo = glm::max(c - r, Vec3i(0)), hi = glm::min(c + r, n - 1);
        for (int k = lo.z; k <= hi.z; ++k)
            for (int j = lo.y; j <= hi.y; ++j)
                for (int i = lo.x; i <= hi.x; ++i) ls.phi.at(i, j, k) += dv;
        ls.bricks.markDirtyCells(lo, hi);
        ls.updateActiveBricks();
        mesher.update(&ls);
        TriMesh full;
        marchingCubes(ls.phi, &full);
        expectSameMesh(mesher.mesh(), full);
        return mesher.remeshedBrickCount();
    };
    // Far inside (the centre) and far outside (a corner, on the border): nothing to re-mesh,
    // the second time a brick changes as the first (the first Dirty update of a brick re-meshes
    // its 3x3x3 block: nothing was seen of it yet).
    edit(Vec3i(22, 19, 20), 2, -0.25f);
    EXPECT_EQ(edit(Vec3i(22, 19, 20), 2, -0.25f), 0);
    edit(Vec3i(1, 1, 1), 1, 0.5f);
    EXPECT_EQ(edit(Vec3i(1, 1, 1), 1, 0.5f), 0);
    // A Dirty brick whose cells did not change.
    ls.bricks.set(ls.bricks.brickIndex(2, 2, 2), BrickMask::Dirty);
    mesher.update(&ls);
    EXPECT_EQ(mesher.remeshedBrickCount(), 0);
    // Near the surface: small shifts, sign flips, on brick faces (cells 7/8, 15/16 ...) and at
    // the grid's far end (partial bricks).
    std::mt19937 rng(11);
    std::uniform_real_distribution<float> dv(-1.2f, 1.2f);
    int64_t total = 0, partial = 0;
    const Vec3i spots[] = {Vec3i(35, 19, 20), Vec3i(22, 32, 20), Vec3i(22, 19, 8), Vec3i(9, 19, 20),
                           Vec3i(31, 23, 24), Vec3i(16, 24, 15), Vec3i(23, 7, 20), Vec3i(40, 19, 20)};
    for (int round = 0; round < 3; ++round)
        for (const Vec3i& c : spots) {
            for (int r : {0, 1}) {
                const int64_t n = edit(c, r, dv(rng));
                total += n;
                partial += n < 27;
            }
        }
    // Single cells near the surface that keep their sign: most are no end of a crossed edge but
    // neighbour one (their value enters a normal's central difference), some neither.
    std::uniform_int_distribution<int> ci(0, 44), cj(0, 37), ck(0, 40);
    int singles = 0;
    while (singles < 150) {
        const Vec3i c(ci(rng), cj(rng), ck(rng));
        const float v = ls.phi.at(c.x, c.y, c.z);
        if (!(std::abs(v) > 0.3f && std::abs(v) < 3.0f)) continue;
        edit(c, 0, v > 0.0f ? 0.07f : -0.07f);
        ++singles;
    }
    // Edits of one cell away from a brick's faces re-mesh less than the 3x3x3 block.
    std::printf("near-surface edits: %lld chunks re-meshed in %d updates, %lld of them fewer than 27\n",
                (long long)total, 3 * 8 * 2, (long long)partial);
    EXPECT_GT(partial, 0);
    EXPECT_TRUE(computeTopology(mesher.mesh()).closedAndOriented());
}

TEST(MarchingCubesBricks, NewGridShapeRemeshesEverything) {
    LevelSet a = makeLevelSet(Vec3i(24), 1.0f, test::sphereSdf(Vec3(12.1f), 7.0f));
    LevelSet b = makeLevelSet(Vec3i(40), 0.5f, test::sphereSdf(Vec3(10.1f), 6.0f));
    BrickMesher mesher;
    mesher.update(&a);
    b.bricks.clearAll(BrickMask::Dirty);  // even with no flags, a new shape re-meshes it all
    mesher.update(&b);
    EXPECT_EQ(mesher.remeshedBrickCount(), b.bricks.brickCount());
    TriMesh full;
    marchingCubes(b.phi, &full);
    expectSameMesh(mesher.mesh(), full);
}

TEST(MarchingCubesBricks, OneAndTwoThreadsGiveIdenticalMeshes) {
    const int saved = threadCount();
    const LevelSet sphere = makeLevelSet(Vec3i(48), 1.0f, test::sphereSdf(Vec3(24.2f), 20.0f));
    const ScalarGrid noise = test::noiseField(40, 5, 8, 0.6f);
    TriMesh s1, s2, n1, n2;
    setThreadCount(1);
    marchingCubes(sphere.phi, &s1);
    marchingCubes(noise, &n1);
    setThreadCount(2);
    marchingCubes(sphere.phi, &s2);
    marchingCubes(noise, &n2);
    setThreadCount(saved);
    expectSameMesh(s1, s2);
    expectSameMesh(n1, n2);
}

}  // namespace
}  // namespace corrode
