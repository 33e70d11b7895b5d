// Probes: a line through a known field gives the known values.
#include <gtest/gtest.h>

#include <cmath>

#include "scene/probe.h"

namespace corrode {
namespace {

bool contains(const std::string& s, const std::string& part) { return s.find(part) != std::string::npos; }

TEST(Probe, ParsesAndRejects) {
    ProbeSpec s;
    ASSERT_EQ(parseProbe("phi:-1,0.5,0:1,0.5,0:5", &s), "");
    EXPECT_EQ(s.field, ProbeField::Phi);
    EXPECT_EQ(s.count, 5);
    EXPECT_EQ(probePoint(s, 0), Vec3(-1, 0.5f, 0));
    EXPECT_EQ(probePoint(s, 4), Vec3(1, 0.5f, 0));
    EXPECT_EQ(probePoint(s, 2), Vec3(0, 0.5f, 0));
    ASSERT_EQ(parseProbe("density:0,0,0:0,0,0:1", &s), "");
    EXPECT_EQ(s.field, ProbeField::Density);
    ASSERT_EQ(parseProbe("temperature:0,0,0:0,1,0:3", &s), "");
    EXPECT_TRUE(contains(parseProbe("vorticity:0,0,0:1,1,1:4", &s), "unknown field 'vorticity'"));
    EXPECT_TRUE(contains(parseProbe("phi:0,0:1,1,1:4", &s), "bad start point"));
    EXPECT_TRUE(contains(parseProbe("phi:0,0,0:1,1,nan:4", &s), "bad end point"));
    EXPECT_TRUE(contains(parseProbe("phi:0,0,0:1,1,1:0", &s), "bad count"));
    EXPECT_TRUE(contains(parseProbe("phi:0,0,0:1,1,1", &s), "expected FIELD:x0,y0,z0:x1,y1,z1:N"));
}

// phi of a sphere along a line through its centre is |x - c| - r in the band and the band width
// beyond it; the sphere is moved and turned by its pose, so the probe goes through the transform.
TEST(Probe, PhiOfASphereAlongALine) {
    World world;
    BodyDef def;
    def.name = "ball";
    def.shape = sphere(0.4f);
    def.resolution = 48;
    def.pose.translation = Vec3(1.0f, 2.0f, -0.5f);
    def.pose.rotation = glm::angleAxis(0.7f, glm::normalize(Vec3(1, 2, 3)));
    def.density.base = 2500.0f;
    ASSERT_EQ(world.addBody(def), "");
    const Body& b = world.bodies()[0];
    const float h = b.levelSet.spacing(), band = b.levelSet.bandWidth();

    ProbeSpec spec;
    ASSERT_EQ(parseProbe("phi:0,2,-0.5:2,2,-0.5:161", &spec), "");
    std::vector<ProbeSample> samples;
    sampleProbe(spec, world, &samples);
    ASSERT_EQ(samples.size(), 161u);
    int inBand = 0;
    for (const ProbeSample& s : samples) {
        EXPECT_EQ(s.body, b.id);
        const float exact = std::abs(s.position.x - 1.0f) - 0.4f;
        if (std::abs(exact) < band - 1.5f * h) {
            // Trilinear interpolation of an exact distance: error O(h^2 / r), below 0.05 h here.
            EXPECT_NEAR(s.value, exact, 0.05f * h) << "x = " << s.position.x;
            ++inBand;
        } else if (std::abs(exact) > band + 1.5f * h) {
            EXPECT_FLOAT_EQ(std::abs(s.value), band) << "clamped beyond the band, x = " << s.position.x;
            EXPECT_EQ(s.value > 0, exact > 0);
        }
    }
    EXPECT_GT(inBand, 12);

    ASSERT_EQ(parseProbe("density:1,2,-0.5:1,2,-0.5:1", &spec), "");
    sampleProbe(spec, world, &samples);
    EXPECT_FLOAT_EQ(samples[0].value, 2500.0f);
}

// A point inside the second body is sampled there, not in the first.
TEST(Probe, PicksTheBodyHoldingThePoint) {
    World world;
    BodyDef a, b;
    a.shape = sphere(0.3f);
    a.resolution = 24;
    a.density.base = 1000.0f;
    b = a;
    b.pose.translation = Vec3(2, 0, 0);
    b.density.base = 3000.0f;
    ASSERT_EQ(world.addBody(a), "");
    ASSERT_EQ(world.addBody(b), "");
    ProbeSpec spec;
    ASSERT_EQ(parseProbe("density:0,0,0:2,0,0:3", &spec), "");
    std::vector<ProbeSample> s;
    sampleProbe(spec, world, &s);
    EXPECT_EQ(s[0].body, world.bodies()[0].id);
    EXPECT_FLOAT_EQ(s[0].value, 1000.0f);
    EXPECT_EQ(s[1].body, world.bodies()[0].id);  // in neither: the first body
    EXPECT_EQ(s[2].body, world.bodies()[1].id);
    EXPECT_FLOAT_EQ(s[2].value, 3000.0f);
}

}  // namespace
}  // namespace corrode
