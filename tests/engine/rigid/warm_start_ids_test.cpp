// The rigid solver's warm start across a change of the body list (issue 22): the World removes a
// dissolved body by compacting its list, so every body after it moves down one index. The
// contact forces cached from the last step must follow the bodies (by id), not the indices,
// or a body inherits the forces of the one that used to sit at its index.
#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>

#include "world.h"

namespace corrode {
namespace {

BodyDef restingBox(const std::string& name, float x, float density) {
    BodyDef d;
    d.name = name;
    d.shape = box(Vec3(0.1f));
    d.pose.translation = Vec3(x, 0.102f, 0.0f);  // 2 mm above the ground: settles in a few steps
    d.resolution = 24;
    d.density.base = density;
    d.dynamic = true;
    return d;
}

void restingSettings(World* w) {
    w->settings.rigid.allowSleep = false;  // keep the contacts (and their cached forces) alive
}

float maxDifference(const RigidBody& a, const RigidBody& b) {
    float d = 0.0f;
    for (int k = 0; k < 3; ++k) {
        d = std::max(d, std::abs(a.pose.translation[k] - b.pose.translation[k]));
        d = std::max(d, std::abs(a.linearVelocity[k] - b.linearVelocity[k]));
        d = std::max(d, std::abs(a.angularVelocity[k] - b.angularVelocity[k]));
    }
    for (int k = 0; k < 4; ++k) d = std::max(d, std::abs(a.pose.rotation[k] - b.pose.rotation[k]));
    return d;
}

// Three boxes rest on the ground a metre apart (no contact between them): a heavy one first,
// then two light ones. The heavy one is emptied (as acid would eat it) and dissolves, so the
// light ones move down one index. They never touched it, so from then on they must move exactly
// as in a world where the heavy box never existed. Keyed by index, the first light box would
// inherit the heavy box's ground forces (eight times its own) on the step of the removal.
TEST(RigidWarmStart, CachedForcesFollowTheBodiesWhenADissolvedBodyIsRemoved) {
    const int settle = 20, after = 10;
    const float dt = 1.0f / 60.0f;
    World with, without;
    restingSettings(&with);
    restingSettings(&without);
    BodyId heavy = -1;
    ASSERT_EQ(with.addBody(restingBox("heavy", -1.0f, 8000.0f), &heavy), "");
    ASSERT_EQ(with.addBody(restingBox("light1", 0.0f, 1000.0f)), "");
    ASSERT_EQ(with.addBody(restingBox("light2", 1.0f, 1000.0f)), "");
    ASSERT_EQ(without.addBody(restingBox("light1", 0.0f, 1000.0f)), "");
    ASSERT_EQ(without.addBody(restingBox("light2", 1.0f, 1000.0f)), "");
    for (int s = 0; s < settle; ++s) {
        with.step(dt);
        without.step(dt);
    }
    // Before the removal the light boxes already move exactly alike in both worlds.
    for (size_t i = 0; i < 2; ++i)
        ASSERT_EQ(maxDifference(with.bodies()[i + 1].rigid, without.bodies()[i].rigid), 0.0f) << "body " << i;

    Body* h = with.findBody(heavy);
    ASSERT_NE(h, nullptr);
    std::fill(h->levelSet.phi.data().begin(), h->levelSet.phi.data().end(), h->levelSet.bandWidth());
    with.markShapeChanged(heavy);
    float worst = 0.0f;
    for (int s = 0; s < 1 + after; ++s) {
        with.step(dt);
        without.step(dt);
        ASSERT_EQ(with.bodies().size(), 2u) << "the emptied box dissolves on the first step";
        for (size_t i = 0; i < 2; ++i) {
            const float d = maxDifference(with.bodies()[i].rigid, without.bodies()[i].rigid);
            worst = std::max(worst, d);
            EXPECT_EQ(d, 0.0f) << "step " << s << " after the removal, " << with.bodies()[i].name
                               << ": largest difference in pose or velocity (m, m/s, rad/s) " << d;
        }
    }
    std::printf("largest difference of the light boxes from the world without the heavy one: %g (expected 0)\n",
                double(worst));
}

}  // namespace
}  // namespace corrode
