#include <gtest/gtest.h>

#include <cmath>

#include "mesh/primitive_mesh.h"

namespace corrode {
namespace {

TEST(PrimitiveMesh, SphereIsClosedOrientedGenusZero) {
    const TriMesh m = makeSphereMesh(1.0f, 64, 32);
    const MeshTopology t = computeTopology(m);
    EXPECT_TRUE(t.closedAndOriented());
    EXPECT_EQ(t.eulerCharacteristic(), 2);
    // Inscribed polyhedron: area and volume converge from below as O(h^2); 2% at 64x32.
    EXPECT_NEAR(computeArea(m), 4.0 * kPi, 0.02 * 4.0 * kPi);
    EXPECT_NEAR(computeEnclosedVolume(m), 4.0 / 3.0 * kPi, 0.02 * 4.0 / 3.0 * kPi);
}

TEST(PrimitiveMesh, TorusHasEulerCharacteristicZero) {
    const TriMesh m = makeTorusMesh(1.0f, 0.3f, 48, 24);
    const MeshTopology t = computeTopology(m);
    EXPECT_TRUE(t.closedAndOriented());
    EXPECT_EQ(t.eulerCharacteristic(), 0);
    const double exact = 2.0 * kPi * kPi * 1.0 * 0.3 * 0.3;
    EXPECT_NEAR(computeEnclosedVolume(m), exact, 0.02 * exact);
}

TEST(MeshTopology, DetectsHoleAndFlippedFace) {
    TriMesh m = makeSphereMesh(1.0f, 16, 8);
    TriMesh flipped = m;
    std::swap(flipped.indices[0], flipped.indices[1]);
    EXPECT_GT(computeTopology(flipped).misorientedEdges, 0);
    m.indices.resize(m.indices.size() - 3);
    EXPECT_GT(computeTopology(m).boundaryEdges, 0);
}

}  // namespace
}  // namespace corrode
