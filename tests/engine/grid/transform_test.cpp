#include <gtest/gtest.h>

#include <cmath>

#include "grid/transform.h"

namespace corrode {
namespace {

// A unit cube [0,1]^3 turned 45 degrees about y, scaled by 2 and moved: its world box is known
// in closed form (x and z half-width 2 * sqrt(2) / 2 * ... about the turned centre).
TEST(Transform, BoxToWorldOfATurnedScaledCube) {
    Transform pose;
    pose.translation = Vec3(1.0f, -2.0f, 3.0f);
    pose.rotation = glm::angleAxis(float(M_PI / 4.0), Vec3(0.0f, 1.0f, 0.0f));
    pose.scale = 2.0f;
    Vec3 lo, hi;
    boxToWorld(Vec3(0.0f), Vec3(1.0f), pose, &lo, &hi);
    // Local corners (x, z) in {0,1}^2 turned by 45 degrees about y: x' = (x + z) / sqrt2,
    // z' = (z - x) / sqrt2, times 2: x' in [0, 2 sqrt2], z' in [-sqrt2, sqrt2]; y' in [0, 2].
    const float r2 = std::sqrt(2.0f);
    const Vec3 wantLo(1.0f, -2.0f, 3.0f - r2), wantHi(1.0f + 2.0f * r2, 0.0f, 3.0f + r2);
    for (int a = 0; a < 3; ++a) {
        EXPECT_NEAR(lo[a], wantLo[a], 1e-5f) << "axis " << a << ": lo " << lo[a] << ", want " << wantLo[a];
        EXPECT_NEAR(hi[a], wantHi[a], 1e-5f) << "axis " << a << ": hi " << hi[a] << ", want " << wantHi[a];
    }
    // Every point of the cube lands inside the box.
    for (float x : {0.0f, 0.3f, 1.0f})
        for (float y : {0.0f, 0.7f, 1.0f})
            for (float z : {0.0f, 0.5f, 1.0f}) {
                const Vec3 w = pose.toWorld(Vec3(x, y, z));
                for (int a = 0; a < 3; ++a) {
                    EXPECT_GE(w[a], lo[a] - 1e-6f);
                    EXPECT_LE(w[a], hi[a] + 1e-6f);
                }
            }
}

// Through a pose and back into the same frame: the box itself (to rounding).
TEST(Transform, BoxThroughPosesIntoItsOwnFrameIsTheBox) {
    Transform pose;
    pose.translation = Vec3(0.4f, 0.1f, -0.3f);
    pose.rotation = glm::normalize(Quat(0.9f, 0.1f, -0.3f, 0.2f));
    pose.scale = 0.5f;
    const Vec3 lo0(-0.2f, 0.1f, 0.0f), hi0(0.3f, 0.6f, 0.25f);
    Vec3 lo, hi;
    boxThroughPoses(lo0, hi0, pose, pose, &lo, &hi);
    for (int a = 0; a < 3; ++a) {
        EXPECT_NEAR(lo[a], lo0[a], 1e-5f) << "axis " << a;
        EXPECT_NEAR(hi[a], hi0[a], 1e-5f) << "axis " << a;
    }
    // Into the identity frame: the same box as boxToWorld, bit for bit.
    Vec3 wlo, whi, tlo, thi;
    boxToWorld(lo0, hi0, pose, &wlo, &whi);
    boxThroughPoses(lo0, hi0, pose, Transform{}, &tlo, &thi);
    for (int a = 0; a < 3; ++a) {
        EXPECT_EQ(wlo[a], tlo[a]);
        EXPECT_EQ(whi[a], thi[a]);
    }
}

}  // namespace
}  // namespace corrode
