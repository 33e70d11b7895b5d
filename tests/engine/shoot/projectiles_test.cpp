#include <gtest/gtest.h>

#include <algorithm>
#include <cstdio>
#include <fstream>

#include "shoot/projectiles.h"
#include "shoot/replay.h"

namespace corrode {
namespace {

// A sphere of radius r as a signed distance on a cell-centred grid around the origin.
ScalarGrid sphereField(float r, int n, float h) {
    GridShape s{Vec3i(n), Vec3(-0.5f * n * h), h};
    ScalarGrid g(s);
    for (int k = 0; k < n; ++k)
        for (int j = 0; j < n; ++j)
            for (int i = 0; i < n; ++i) g.at(i, j, k) = glm::length(s.cellCenter(i, j, k)) - r;
    return g;
}

TEST(Projectiles, FreeFlightFollowsGravity) {
    ProjectileSystem sys;
    Shot s;
    s.origin = Vec3(0, 1, 0);
    s.direction = Vec3(1, 0, 0);
    s.params.speed = 2.0f;
    sys.fire(s);
    std::vector<ProjectileHit> hits;
    const float dt = 0.001f;
    for (int i = 0; i < 200; ++i) sys.step(dt, Vec3(0, -9.81f, 0), {}, {}, &hits);
    ASSERT_EQ(sys.projectiles().size(), 1u);
    const Vec3 p = sys.projectiles()[0].position;
    EXPECT_NEAR(p.x, 0.4f, 1e-4f);
    // y = 1 - g t^2 / 2; semi-implicit Euler adds g dt t / 2 = 0.001 m here.
    EXPECT_NEAR(p.y, 1.0f - 0.5f * 9.81f * 0.04f, 2e-3f);
}

TEST(Projectiles, HitsTheNearerBodyNotTheOneBehind) {
    const ScalarGrid ball = sphereField(0.2f, 32, 0.02f);
    ProjectileTarget front{&ball, {}}, back{&ball, {}};
    front.pose.translation = Vec3(0, 0, 0);
    back.pose.translation = Vec3(0, 0, -1.0f);
    // Listed back-first so that order cannot be what picks the winner.
    const std::vector<ProjectileTarget> targets = {back, front};
    ProjectileSystem sys;
    Shot s;
    s.origin = Vec3(0, 0, 2);
    s.direction = Vec3(0, 0, -1);
    s.params.speed = 30.0f;  // 0.5 m per step at 60 Hz: fast enough to tunnel without tracing
    s.params.radius = 0.02f;
    s.params.acid = 0.5f;
    sys.fire(s);
    std::vector<ProjectileHit> hits;
    for (int i = 0; i < 30 && hits.empty(); ++i) sys.step(1.0f / 60.0f, Vec3(0), {}, targets, &hits);
    ASSERT_EQ(hits.size(), 1u);
    EXPECT_EQ(hits[0].body, 1);  // the front sphere
    EXPECT_TRUE(sys.projectiles().empty());
    // On the front sphere's surface, facing the shooter (one cell of tolerance: trilinear phi).
    EXPECT_NEAR(glm::length(hits[0].localPoint), 0.2f, 0.02f);
    EXPECT_GT(hits[0].localPoint.z, 0.15f);
    EXPECT_FLOAT_EQ(hits[0].acid, 0.5f);
}

// Beyond a level set's narrow band phi is clamped, a bound and not a distance. A ball wider than
// the band must not take the clamped value for its distance (it would "hit" on entering the
// grid, far from the surface): it lands where its centre enters the band, on the surface.
TEST(Projectiles, BallWiderThanTheBandLandsOnTheSurface) {
    const float h = 0.02f, band = 3.0f * h;
    ScalarGrid field = sphereField(0.2f, 48, h);  // the grid reaches 0.28 m past the surface
    for (float& v : field.data()) v = std::clamp(v, -band, band);
    const ProjectileTarget target{&field, {}, band};
    ProjectileSystem sys;
    Shot s;
    s.origin = Vec3(0.03f, 0.02f, 2.0f);
    s.direction = Vec3(0, 0, -1);
    s.params.speed = 30.0f;
    s.params.radius = 2.5f * band;
    s.params.acid = 0.5f;
    sys.fire(s);
    std::vector<ProjectileHit> hits;
    for (int i = 0; i < 30 && hits.empty(); ++i) sys.step(1.0f / 60.0f, Vec3(0), {}, {target}, &hits);
    ASSERT_EQ(hits.size(), 1u);
    EXPECT_NEAR(glm::length(hits[0].localPoint), 0.2f, h);
    EXPECT_GT(hits[0].localPoint.z, 0.19f);
}

TEST(Projectiles, HitsThroughARotatedScaledTransform) {
    const ScalarGrid ball = sphereField(0.2f, 32, 0.02f);
    ProjectileTarget t{&ball, {}};
    t.pose.translation = Vec3(1, 0, 0);
    t.pose.rotation = glm::angleAxis(0.7f, glm::normalize(Vec3(1, 1, 0)));
    t.pose.scale = 2.0f;  // world radius 0.4
    EXPECT_LT(traceSphere(t, Vec3(1, 1, 0), Vec3(1, 0.5f, 0), 0.01f), 0.0f);  // stops short
    const float hit = traceSphere(t, Vec3(1, 1, 0), Vec3(1, 0, 0), 0.01f);
    ASSERT_GE(hit, 0.0f);
    EXPECT_NEAR(1.0f - hit, 0.41f, 0.03f);  // reaches y = 0.4 + ball radius
}

TEST(Replay, SavesAndLoadsShotsExactly) {
    Replay r;
    for (int i = 0; i < 3; ++i) {
        Shot s;
        s.time = 0.1 * i + 1.0 / 3.0;
        s.origin = Vec3(0.1f * i, 1.7f, 3.0f);
        s.direction = glm::normalize(Vec3(0.01f * i, -0.1f, -1.0f));
        s.params.acid = 0.013f + i;
        r.shots.push_back(s);
    }
    const std::string path = ::testing::TempDir() + "corrode_replay_test.txt";
    ASSERT_EQ(r.save(path), "");
    Replay back;
    ASSERT_EQ(back.load(path), "");
    ASSERT_EQ(back.shots.size(), 3u);
    for (size_t i = 0; i < 3; ++i) {
        EXPECT_EQ(back.shots[i].time, r.shots[i].time);
        EXPECT_EQ(back.shots[i].origin, r.shots[i].origin);
        EXPECT_EQ(back.shots[i].direction, r.shots[i].direction);
        EXPECT_EQ(back.shots[i].params.acid, r.shots[i].params.acid);
    }
    ReplayPlayer player;
    std::vector<Shot> due;
    player.due(back, 0.34, &due);
    EXPECT_EQ(due.size(), 1u);
    player.due(back, 10.0, &due);
    EXPECT_EQ(due.size(), 3u);
    EXPECT_TRUE(player.finished(back));
}

TEST(Replay, BadFilesGiveClearErrors) {
    Replay r;
    EXPECT_NE(r.load("/nonexistent/replay.txt").find("cannot open replay /nonexistent/replay.txt"), std::string::npos);
    const std::string path = ::testing::TempDir() + "corrode_bad_replay.txt";
    { std::ofstream(path) << "hello\n"; }
    EXPECT_NE(r.load(path).find("not a Corrode replay"), std::string::npos);
    { std::ofstream(path) << "corrode-replay 1\n0 0 0 0 0 0 -1 8 0.03\n"; }
    EXPECT_NE(r.load(path).find(":2: expected 10 numbers"), std::string::npos);
    { std::ofstream(path) << "corrode-replay 1\n0 0 0 0 0 0 -1 -8 0.03 0.1\n"; }
    EXPECT_NE(r.load(path).find("out of range"), std::string::npos);
}

}  // namespace
}  // namespace corrode
