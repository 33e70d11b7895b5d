// Output files of `corrode run`: VDB volumes read back with the same values and transforms,
// world-space PLY meshes that are closed and oriented, stats lines with every key.
#include <gtest/gtest.h>

#include <nlohmann/json.hpp>

#include <cmath>
#include <filesystem>

#include "io/mesh_export.h"
#include "io/stats_json.h"
#include "io/vdb_io.h"
#include "mesh/mesh_io.h"
#include "mesh/tri_mesh.h"

namespace corrode {
namespace {

namespace fs = std::filesystem;
std::string tempPath(const std::string& name) { return (fs::path(::testing::TempDir()) / name).string(); }

// A posed rounded box with a layered density: nothing symmetric to hide a wrong transform.
World makeWorld() {
    World world;
    BodyDef def;
    def.name = "slab";
    def.shape = roundBox(Vec3(0.4f, 0.25f, 0.15f), 0.05f);
    def.resolution = 32;
    def.pose.translation = Vec3(0.5f, 1.0f, -2.0f);
    def.pose.rotation = glm::angleAxis(0.9f, glm::normalize(Vec3(1, -2, 0.5f)));
    def.density.kind = DensityKind::Layers;
    def.density.layerValues = {1200.0f, 2400.0f, 3600.0f};
    def.density.thickness = 0.07f;
    def.dynamic = true;
    EXPECT_EQ(world.addBody(def), "");
    return world;
}

TEST(VdbIo, WrittenGridsReadBackWithTheSameValuesAndTransform) {
    const World world = makeWorld();
    const Body& b = world.bodies()[0];
    const std::string path = tempPath("world.vdb");
    ASSERT_EQ(writeWorldVdb(world, path), "");
    EXPECT_FALSE(fs::exists(path + ".tmp"));

    const GridShape& s = b.levelSet.shape();
    std::vector<Vec3i> coords;
    for (int k = 0; k < s.size.z; ++k)
        for (int j = 0; j < s.size.y; ++j)
            for (int i = 0; i < s.size.x; ++i) coords.emplace_back(i, j, k);
    std::vector<float> phi, rho;
    std::vector<Vec3d> where;
    VdbGridInfo info;
    ASSERT_EQ(readVdbGrid(path, vdbGridName("phi", b), coords, &phi, &where, &info), "");
    EXPECT_EQ(info.gridClass, "level set");
    EXPECT_FLOAT_EQ(info.background, b.levelSet.bandWidth());
    EXPECT_NEAR(info.voxelSize, s.spacing, 1e-9);
    EXPECT_GT(info.activeVoxels, 0);
    const float band = b.levelSet.bandWidth();
    int64_t active = 0;
    for (size_t n = 0; n < coords.size(); ++n) {
        const Vec3i c = coords[n];
        const float v = b.levelSet.phi.at(c.x, c.y, c.z);
        if (std::abs(v) < band) {
            EXPECT_EQ(phi[n], v) << "band value at " << c.x << "," << c.y << "," << c.z;  // bit for bit
            ++active;
        } else {
            EXPECT_EQ(phi[n], v < 0 ? -band : band) << "sign beyond the band (signed flood fill)";
        }
        // Index (i, j, k) lands on the cell centre in the world (float pose, double VDB map).
        const Vec3 w = b.pose().toWorld(s.cellCenter(c.x, c.y, c.z));
        EXPECT_NEAR(where[n].x, w.x, 1e-5);
        EXPECT_NEAR(where[n].y, w.y, 1e-5);
        EXPECT_NEAR(where[n].z, w.z, 1e-5);
    }
    EXPECT_EQ(info.activeVoxels, active);

    ASSERT_EQ(readVdbGrid(path, vdbGridName("density", b), coords, &rho, nullptr, &info), "");
    for (size_t n = 0; n < coords.size(); ++n) {
        const Vec3i c = coords[n];
        const float v = b.levelSet.phi.at(c.x, c.y, c.z);
        EXPECT_EQ(rho[n], v < band ? b.density.at(c.x, c.y, c.z) : 0.0f);
    }
    std::vector<float> none;
    EXPECT_NE(readVdbGrid(path, "phi_nobody", coords, &none, nullptr, nullptr), "");
}

TEST(MeshExport, PlyMeshesAreClosedOrientedAndInTheWorld) {
    const World world = makeWorld();
    const Body& b = world.bodies()[0];
    for (MeshFormat f : {MeshFormat::Ply, MeshFormat::Obj}) {
        const std::string path = tempPath(f == MeshFormat::Ply ? "slab.ply" : "slab.obj");
        ASSERT_EQ(writeBodyMesh(b, f, path), "");
        EXPECT_GT(fs::file_size(path), 0u);
    }
    TriMesh back;
    ASSERT_EQ(readPly(tempPath("slab.ply"), &back), "");
    ASSERT_EQ(back.positions.size(), b.mesh().positions.size());
    const MeshTopology t = computeTopology(back);
    EXPECT_TRUE(t.closedAndOriented()) << t.boundaryEdges << " boundary, " << t.nonManifoldEdges << " non-manifold, "
                                       << t.misorientedEdges << " misoriented edges";
    EXPECT_EQ(t.eulerCharacteristic(), 2);  // a box: genus 0
    for (size_t i = 0; i < back.positions.size(); ++i) {
        const Vec3 w = b.pose().toWorld(b.mesh().positions[i]);
        EXPECT_NEAR(glm::length(back.positions[i] - w), 0.0f, 1e-6f);
    }
    // Outward orientation survives the rotation: positive enclosed volume near the measured one
    // (the mesh and the sub-cell measure agree to about a percent at 32 cells).
    EXPECT_NEAR(computeEnclosedVolume(back), b.mass.volume, 0.02 * b.mass.volume);
}

TEST(StatsJson, OneLinePerFrameWithEveryKey) {
    World world = makeWorld();
    world.step(1.0f / 60.0f);
    FrameRecord r;
    r.frame = 3;
    r.add(world.profile(), world.flags());
    const std::string line = frameStatsLine(world, r);
    EXPECT_EQ(line.find('\n'), std::string::npos);
    EXPECT_EQ(statsLineFrame(line), 3);
    EXPECT_EQ(statsLineFrame("{\"frame\": 4, \"time\""), -1);  // a torn line
    const nlohmann::json j = nlohmann::json::parse(line);
    for (const char* k : {"frame", "time", "steps", "bodies", "totals", "triangles", "flags", "timings_ms"})
        EXPECT_TRUE(j.contains(k)) << k;
    const nlohmann::json& body = j["bodies"][0];
    for (const char* k : {"id", "name", "volume", "mass", "com", "velocity", "angular_velocity"})
        EXPECT_TRUE(body.contains(k)) << k;
    for (const char* k : {"solid_volume", "solid_mass", "acid", "heat", "dissolved_mass"}) EXPECT_TRUE(j["totals"].contains(k)) << k;
    for (const char* k : {"substep_cap_hit", "non_finite"}) EXPECT_TRUE(j["flags"].contains(k)) << k;
    EXPECT_EQ(j["steps"], 1);
    EXPECT_FLOAT_EQ(body["com"][1].get<float>(), world.bodies()[0].rigid.worldCom().y);
    // The timings come last, so tools can cut them off to compare runs.
    EXPECT_EQ(line.rfind(",\"timings_ms\":{"), line.find(",\"timings_ms\":{"));
    EXPECT_EQ(line.back(), '}');
    EXPECT_EQ(line.substr(line.size() - 2), "}}");
}

}  // namespace
}  // namespace corrode
