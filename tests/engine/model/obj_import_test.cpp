#include <gtest/gtest.h>

#include <cmath>
#include <cstdio>
#include <filesystem>
#include <fstream>

#include "body/measures.h"
#include "core/parallel.h"
#include "mesh/primitive_mesh.h"
#include "mesh/tri_mesh.h"
#include "model/build.h"
#include "model/obj_import.h"
#include "model/sdf.h"

namespace corrode {
namespace {

using ThreadGuard = ScopedThreadCount;  // restores the thread count on exit

std::string asset(const char* name) { return std::string(CORRODE_ASSET_DIR) + "/meshes/" + name; }

// Writes `text` to a file in the test temp folder and returns its path.
std::string writeTemp(const char* name, const std::string& text) {
    const std::string path = (std::filesystem::path(::testing::TempDir()) / name).string();
    std::ofstream(path) << text;
    return path;
}

const char* kCubeVertices =
    "v -0.5 -0.5 -0.5\nv 0.5 -0.5 -0.5\nv 0.5 0.5 -0.5\nv -0.5 0.5 -0.5\n"
    "v -0.5 -0.5 0.5\nv 0.5 -0.5 0.5\nv 0.5 0.5 0.5\nv -0.5 0.5 0.5\n";

bool contains(const std::string& s, const std::string& part) { return s.find(part) != std::string::npos; }

TEST(ObjImport, CubeLoadsClosed) {
    ObjMesh mesh;
    const ObjResult r = loadObj(asset("cube.obj"), &mesh);
    ASSERT_TRUE(r.ok) << r.error;
    EXPECT_EQ(r.error, "");
    EXPECT_EQ(r.fileVertices, 8);
    EXPECT_EQ(r.weldedVertices, 8);
    EXPECT_EQ(r.triangles, 12);  // 6 quads, fan-triangulated
    EXPECT_EQ(r.misorientedEdges, 0);
    EXPECT_EQ(mesh.bounds.min, Vec3(-0.5f));
    EXPECT_EQ(mesh.bounds.max, Vec3(0.5f));
}

TEST(ObjImport, CubeFieldMatchesTheBoxDistance) {
    // The distance to a cube's triangles is the box SDF: inside, the nearest face; outside, the
    // nearest face, edge or corner. So the imported field equals the analytic one up to float
    // rounding (1e-5 m on values of ~0.1 m), for a grid aligned with the faces and for one
    // shifted by a fraction of a cell (rays then pass through the faces' diagonal edges at other
    // places, which the tie rule must count once).
    ObjMesh mesh;
    ASSERT_TRUE(loadObj(asset("cube.obj"), &mesh).ok);
    const Sdf ref = box(Vec3(0.5f));
    for (const Vec3 shift : {Vec3(0.0f), Vec3(0.37f, 0.21f, 0.13f)}) {
        GridShape gs = fitGridShape(mesh.bounds, 40, 4.0f);
        gs.origin += shift * gs.spacing;
        LevelSet ls;
        ObjResult r;
        meshToLevelSet(mesh, gs, 4.0f, &ls, &r);
        EXPECT_EQ(r.oddCrossingRows, 0);
        const float w = ls.bandWidth();
        float worst = 0.0f;
        for (int k = 0; k < gs.size.z; ++k)
            for (int j = 0; j < gs.size.y; ++j)
                for (int i = 0; i < gs.size.x; ++i) {
                    const float expect = std::clamp(ref.eval(gs.cellCenter(i, j, k)), -w, w);
                    worst = std::max(worst, std::abs(ls.phi.at(i, j, k) - expect));
                }
        EXPECT_LT(worst, 1e-5f) << "shift " << shift.x;

        // Volume: the sub-cell estimate is within 0.5 % of 1 m^3 (measures_test shows < 0.2 %
        // for boxes); the corners are where phi interpolates to zero (within half a cell: the
        // trilinear error of a distance field next to a corner).
        EXPECT_NEAR(computeVolume(ls, VolumeMethod::SubCell), 1.0, 0.005);
        for (int c = 0; c < 8; ++c) {
            const Vec3 corner((c & 1) ? 0.5f : -0.5f, (c & 2) ? 0.5f : -0.5f, (c & 4) ? 0.5f : -0.5f);
            EXPECT_NEAR(ls.phi.sample(corner), 0.0f, 0.5f * gs.spacing);
            EXPECT_GT(ls.phi.sample(corner * 1.2f), 0.0f);
            EXPECT_LT(ls.phi.sample(corner * 0.8f), 0.0f);
        }
    }
}

TEST(ObjImport, TorusMeshSignIsRobustOnEdgesAndVertices) {
    // A torus mesh (genus 1: rays cross it up to four times). On the odd-sized grid, rows of cell
    // centres run exactly through the plane y = 0 and the plane z = 0, where ring vertices and
    // edges lie: the crossing tie rule must count each of them once.
    const TriMesh tm = makeTorusMesh(0.5f, 0.2f, 48, 24);
    std::string text;
    char line[128];
    for (const Vec3& p : tm.positions) {
        std::snprintf(line, sizeof line, "v %.9g %.9g %.9g\n", p.x, p.y, p.z);
        text += line;
    }
    for (size_t t = 0; t < tm.triangleCount(); ++t) {
        std::snprintf(line, sizeof line, "f %u %u %u\n", tm.indices[3 * t] + 1,
                      tm.indices[3 * t + 1] + 1, tm.indices[3 * t + 2] + 1);
        text += line;
    }
    ObjMesh mesh;
    const ObjResult r = loadObj(writeTemp("torus.obj", text), &mesh);
    ASSERT_TRUE(r.ok) << r.error;
    EXPECT_EQ(r.misorientedEdges, 0);
    const double exact = computeEnclosedVolume(tm);  // the polyhedron's own volume
    for (int odd : {0, 1}) {
        const float h = 0.02f;
        const int n = 90 + odd, m = 40 + odd;  // odd sizes put a row of centres on 0
        const GridShape gs{Vec3i(n, m, n), -0.5f * h * Vec3(float(n), float(m), float(n)), h};
        LevelSet ls;
        ObjResult stats;
        meshToLevelSet(mesh, gs, 3.0f, &ls, &stats);
        EXPECT_EQ(stats.oddCrossingRows, 0) << odd;
        // The sub-cell volume of the polyhedron: its flat facets and shallow edges keep it within
        // 0.3 % at this resolution (tube radius 10 cells).
        EXPECT_NEAR(computeVolume(ls, VolumeMethod::SubCell), exact, 0.003 * exact) << odd;
        // Sign spot checks: tube centre inside, hole and far corner outside.
        EXPECT_LT(ls.phi.sample(Vec3(0.5f, 0.0f, 0.0f)), 0.0f);
        EXPECT_LT(ls.phi.sample(Vec3(0.0f, 0.0f, -0.5f)), 0.0f);
        EXPECT_GT(ls.phi.sample(Vec3(0.0f)), 0.0f);
    }
}

TEST(ObjImport, IdenticalForOneAndTwoThreads) {
    ThreadGuard guard;
    const GridShape gs{Vec3i(30, 28, 26), Vec3(-0.71f, -0.66f, -0.62f), 0.05f};
    LevelSet one, two;
    setThreadCount(1);
    ASSERT_TRUE(importObj(asset("cube.obj"), gs, 3.0f, &one).ok);
    setThreadCount(2);
    ASSERT_TRUE(importObj(asset("cube.obj"), gs, 3.0f, &two).ok);
    EXPECT_EQ(one.phi.data(), two.phi.data());
}

TEST(ObjImport, NegativeIndicesPolygonsAndSplitVertices) {
    // The same cube written with negative indices only (and Windows line ends), as one quad per face with duplicated
    // vertices per face (as exporters with per-face normals do): welding closes it.
    std::string text;
    const Vec3 v[8] = {{-.5f, -.5f, -.5f}, {.5f, -.5f, -.5f}, {.5f, .5f, -.5f}, {-.5f, .5f, -.5f},
                       {-.5f, -.5f, .5f},  {.5f, -.5f, .5f},  {.5f, .5f, .5f},  {-.5f, .5f, .5f}};
    const int faces[6][4] = {{0, 3, 2, 1}, {4, 5, 6, 7}, {0, 4, 7, 3},
                             {1, 2, 6, 5}, {0, 1, 5, 4}, {3, 7, 6, 2}};
    for (const auto& f : faces) {
        for (int c = 0; c < 4; ++c) {
            char line[96];
            std::snprintf(line, sizeof line, "v %g %g %g\n", v[f[c]].x, v[f[c]].y, v[f[c]].z);
            text += line;
        }
        text += "vn 0 0 1\r\nf -4//-1 -3//-1 -2//-1 -1//-1\r\n";
    }
    ObjMesh mesh;
    text = "\xEF\xBB\xBF# byte order mark and CRLF line ends are accepted\r\n" + text;
    const ObjResult r = loadObj(writeTemp("split_cube.obj", text), &mesh);
    ASSERT_TRUE(r.ok) << r.error;
    EXPECT_EQ(r.fileVertices, 24);
    EXPECT_EQ(r.weldedVertices, 8);
    EXPECT_EQ(r.triangles, 12);
}

TEST(ObjImport, MissingFileNamesThePath) {
    ObjMesh mesh;
    const std::string path = asset("no_such_mesh.obj");
    const ObjResult r = loadObj(path, &mesh);
    EXPECT_FALSE(r.ok);
    EXPECT_TRUE(contains(r.error, "cannot open OBJ file '" + path + "'")) << r.error;
    EXPECT_TRUE(contains(r.error, "no such file")) << r.error;
}

TEST(ObjImport, UnreadableFile) {
    // A directory opens but cannot be read.
    ObjMesh mesh;
    const std::string path = std::string(CORRODE_ASSET_DIR) + "/meshes";
    const ObjResult r = loadObj(path, &mesh);
    EXPECT_FALSE(r.ok);
    EXPECT_TRUE(contains(r.error, path)) << r.error;
    EXPECT_TRUE(contains(r.error, "cannot")) << r.error;
}

TEST(ObjImport, OpenMeshCountsBoundaryEdges) {
    ObjMesh mesh;
    const ObjResult r = loadObj(asset("open_cube.obj"), &mesh);
    EXPECT_FALSE(r.ok);
    EXPECT_TRUE(contains(r.error, "open_cube.obj: open mesh: 4 boundary edges")) << r.error;
    EXPECT_TRUE(mesh.triangles.empty());
}

TEST(ObjImport, MalformedLineGivesItsNumber) {
    ObjMesh mesh;
    const ObjResult r = loadObj(asset("malformed.obj"), &mesh);
    EXPECT_FALSE(r.ok);
    EXPECT_TRUE(contains(r.error, "malformed.obj:5: malformed vertex line")) << r.error;
    EXPECT_TRUE(contains(r.error, "oops")) << r.error;

    const ObjResult face = loadObj(writeTemp("bad_face.obj", std::string(kCubeVertices) + "f 1 2\n"), &mesh);
    EXPECT_TRUE(contains(face.error, "bad_face.obj:9: malformed face line")) << face.error;
    const ObjResult corner =
        loadObj(writeTemp("bad_corner.obj", std::string(kCubeVertices) + "\nf 1 x/2 3\n"), &mesh);
    EXPECT_TRUE(contains(corner.error, "bad_corner.obj:10: malformed face vertex 'x/2'")) << corner.error;
    const ObjResult unknown = loadObj(writeTemp("unknown.obj", "vx 1 2 3\n"), &mesh);
    EXPECT_TRUE(contains(unknown.error, "unknown.obj:1: malformed line: unknown statement 'vx'"))
        << unknown.error;
}

TEST(ObjImport, IndexOutOfRange) {
    ObjMesh mesh;
    const ObjResult r = loadObj(writeTemp("range.obj", std::string(kCubeVertices) + "f 1 2 3\nf 1 2 9\n"), &mesh);
    EXPECT_FALSE(r.ok);
    EXPECT_TRUE(contains(r.error, "range.obj:10: vertex index 9 out of range (file has 8 vertices)"))
        << r.error;
    const ObjResult neg = loadObj(writeTemp("range_neg.obj", "v 0 0 0\nv 1 0 0\nf -1 -2 -3\n"), &mesh);
    EXPECT_TRUE(contains(neg.error, "range_neg.obj:3: vertex index -3 out of range (2 vertices so far)"))
        << neg.error;
}

TEST(ObjImport, NonManifoldMesh) {
    // Two closed tetrahedra sharing the edge 1-2: that edge has four triangles, no edge is open.
    const std::string text =
        "v 0 0 0\nv 0 0 1\nv 1 0 0\nv 0 1 0\nv -1 0 0\nv 0 -1 0\n"
        "f 1 3 2\nf 1 2 4\nf 1 4 3\nf 2 3 4\n"
        "f 1 5 2\nf 1 2 6\nf 1 6 5\nf 2 5 6\n";
    ObjMesh mesh;
    const ObjResult r = loadObj(writeTemp("bowtie.obj", text), &mesh);
    EXPECT_FALSE(r.ok);
    EXPECT_TRUE(contains(r.error, "bowtie.obj: non-manifold mesh: 1 edge shared by more than two triangles"))
        << r.error;
}

TEST(ObjImport, ImportFailureLeavesLevelSetUntouched) {
    LevelSet ls(GridShape{Vec3i(4), Vec3(0.0f), 1.0f}, 2.0f);
    const ObjResult r = importObj(asset("open_cube.obj"), GridShape{Vec3i(8), Vec3(-1.0f), 0.25f}, 2.0f, &ls);
    EXPECT_FALSE(r.ok);
    EXPECT_EQ(ls.shape().size, Vec3i(4));
}

}  // namespace
}  // namespace corrode
