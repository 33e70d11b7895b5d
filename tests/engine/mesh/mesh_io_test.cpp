#include "mesh/mesh_io.h"

#include <gtest/gtest.h>

#include <cstdio>
#include <fstream>
#include <sstream>

#include "mesh/marching_cubes.h"
#include "mesh/primitive_mesh.h"
#include "mesh_test_fields.h"

namespace corrode {
namespace {

std::string tempPath(const std::string& name) { return ::testing::TempDir() + name; }

bool fileExists(const std::string& path) { return std::ifstream(path).good(); }

TriMesh sphereMesh() {
    const LevelSet ls = test::makeLevelSet(Vec3i(24), 0.1f, test::sphereSdf(Vec3(1.21f), 0.8f));
    TriMesh m;
    marchingCubes(ls.phi, &m);
    return m;
}

TEST(PlyIo, WriteReadRoundTripIsExact) {
    const TriMesh m = sphereMesh();
    ASSERT_GT(m.triangleCount(), 100u);
    const std::string path = tempPath("corrode_roundtrip.ply");
    ASSERT_EQ(writePly(m, path), "");
    EXPECT_FALSE(fileExists(path + ".tmp"));  // renamed into place
    TriMesh back;
    ASSERT_EQ(readPly(path, &back), "");
    // Binary float32 in and out: bit-exact.
    EXPECT_TRUE(back.positions == m.positions);
    EXPECT_TRUE(back.normals == m.normals);
    EXPECT_TRUE(back.indices == m.indices);
    EXPECT_TRUE(computeTopology(back).closedAndOriented());

    // Overwriting an existing file works too.
    const TriMesh box = makeBoxMesh(Vec3(1.0f, 2.0f, 3.0f));
    ASSERT_EQ(writePly(box, path), "");
    ASSERT_EQ(readPly(path, &back), "");
    EXPECT_TRUE(back.positions == box.positions);
    EXPECT_TRUE(back.indices == box.indices);
    std::remove(path.c_str());
}

TEST(PlyIo, HeaderDescribesLittleEndianFloatVerticesAndUcharUintFaces) {
    const TriMesh m = makeBoxMesh(Vec3(1.0f));
    const std::string path = tempPath("corrode_header.ply");
    ASSERT_EQ(writePly(m, path), "");
    std::ifstream in(path, std::ios::binary);
    std::string all((std::istreambuf_iterator<char>(in)), std::istreambuf_iterator<char>());
    const std::string expectedHeader =
        "ply\nformat binary_little_endian 1.0\ncomment written by Corrode\n"
        "element vertex 24\nproperty float x\nproperty float y\nproperty float z\n"
        "property float nx\nproperty float ny\nproperty float nz\nelement face 12\n"
        "property list uchar uint vertex_indices\nend_header\n";
    ASSERT_EQ(all.substr(0, expectedHeader.size()), expectedHeader);
    // 24 vertices * 6 floats + 12 faces * (1 + 3 * 4) bytes.
    EXPECT_EQ(all.size(), expectedHeader.size() + 24 * 24 + 12 * 13);
    std::remove(path.c_str());
}

TEST(PlyIo, UnwritablePathGivesErrorNamingIt) {
    const std::string path = "/nonexistent_corrode_dir/sub/mesh.ply";
    const std::string err = writePly(makeBoxMesh(Vec3(1.0f)), path);
    EXPECT_NE(err, "");
    EXPECT_NE(err.find(path), std::string::npos) << err;
    const std::string objErr = writeObj(makeBoxMesh(Vec3(1.0f)), "/nonexistent_corrode_dir/m.obj");
    EXPECT_NE(objErr.find("/nonexistent_corrode_dir/m.obj"), std::string::npos) << objErr;
}

TEST(PlyIo, ReadErrorsNameThePath) {
    TriMesh m;
    const std::string missing = tempPath("corrode_missing.ply");
    std::string err = readPly(missing, &m);
    EXPECT_NE(err.find(missing), std::string::npos) << err;

    const std::string junk = tempPath("corrode_junk.ply");
    { std::ofstream(junk) << "not a ply file\n"; }
    err = readPly(junk, &m);
    EXPECT_NE(err.find(junk), std::string::npos) << err;

    // Truncated data.
    const std::string cut = tempPath("corrode_cut.ply");
    ASSERT_EQ(writePly(makeBoxMesh(Vec3(1.0f)), cut), "");
    {
        std::ifstream in(cut, std::ios::binary);
        std::string all((std::istreambuf_iterator<char>(in)), std::istreambuf_iterator<char>());
        std::ofstream(cut, std::ios::binary) << all.substr(0, all.size() - 20);
    }
    err = readPly(cut, &m);
    EXPECT_NE(err.find("ends inside"), std::string::npos) << err;
    EXPECT_TRUE(m.positions.empty());
    std::remove(junk.c_str());
    std::remove(cut.c_str());
}

TEST(PlyIo, RejectsInvalidMeshes) {
    TriMesh m = makeBoxMesh(Vec3(1.0f));
    m.indices.push_back(1000);
    m.indices.push_back(0);
    m.indices.push_back(1);
    const std::string path = tempPath("corrode_bad.ply");
    const std::string err = writePly(m, path);
    EXPECT_NE(err.find("out of range"), std::string::npos) << err;
    EXPECT_FALSE(fileExists(path));
}

TEST(MeshIo, ObjHasOneLinePerVertexNormalAndFace) {
    const TriMesh m = makeBoxMesh(Vec3(0.5f));
    const std::string path = tempPath("corrode_box.obj");
    ASSERT_EQ(writeObj(m, path), "");
    std::ifstream in(path);
    std::string line;
    size_t v = 0, vn = 0, f = 0;
    std::vector<uint32_t> indices;
    while (std::getline(in, line)) {
        std::istringstream words(line);
        std::string key;
        words >> key;
        if (key == "v") ++v;
        if (key == "vn") ++vn;
        if (key == "f") {
            ++f;
            for (int k = 0; k < 3; ++k) {
                std::string corner;
                words >> corner;
                const size_t slash = corner.find("//");
                ASSERT_NE(slash, std::string::npos) << line;
                EXPECT_EQ(corner.substr(0, slash), corner.substr(slash + 2));
                indices.push_back(uint32_t(std::stoul(corner.substr(0, slash))) - 1);
            }
        }
    }
    EXPECT_EQ(v, m.positions.size());
    EXPECT_EQ(vn, m.normals.size());
    EXPECT_EQ(f, m.triangleCount());
    EXPECT_TRUE(indices == m.indices);
    std::remove(path.c_str());
}

}  // namespace
}  // namespace corrode
