// World::step's surface stages (issue 22): erosion and the acid are two speed sources on one
// body; per step they write F on the interface cells, the surface moves ONCE with their sum
// (chem/corrosion.h moveSharedSurface), and the one measured mass change is split between the
// two ledgers by the sources' shares. The acid's mass normalisation and mass debt belong to the
// acid's share alone: what erosion takes off a body is booked as eroded (into the liquid's
// sediment), never as geometry the acid removed, and is not rescaled to the acid's reacted mass.
#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <cstdio>

#include "core/parallel.h"
#include "world.h"

namespace corrode {
namespace {

// The one move's split over 60 steps (kg): see ErosionAndAcidOnOneBodyEachBookTheirOwnMass.
constexpr double kAcidGeometry = 0.00606282;  // 0.00605291 before the film heat model (issue 23)
constexpr double kEroded = 0.525218;  // 0.521694 before the session-19 fluid changes (the wave's flow)

// A bar half in a wave that erodes it, hit by an acid ball from above.
void buildBarInAWave(World* world) {
    World& w = *world;
    w.settings.rigid.ground = false;
    BodyDef bar;
    bar.name = "bar";
    bar.shape = box(Vec3(0.05f, 0.05f, 0.12f));
    bar.pose.translation = Vec3(0.55f, 0.1f, 0.15f);
    bar.resolution = 32;
    bar.density.base = 1600.0f;
    bar.erodible = true;  // and the default material reacts with the acid
    bar.erosion.k = 0.002f;
    bar.erosion.criticalShearStress = 0.5f;
    BodyId id = -1;
    ASSERT_EQ(w.addBody(bar, &id), "");
    FluidConfig c;
    c.resolution = Vec3i(24, 12, 9);
    c.spacing = 0.8f / 24.0f;
    FluidSettings s;
    s.faces[3].kind = FluidBoundary::Kind::Open;  // air above
    std::vector<Sdf> liquid{translate(box(Vec3(0.12f, 0.15f, 0.15f)), Vec3(0.12f, 0.2f, 0.15f))};
    ASSERT_EQ(w.configureFluid(c, s, liquid, true), "");
}

void fireAcidBall(World* w) {
    Shot shot;
    shot.origin = Vec3(0.55f, 0.5f, 0.15f);
    shot.direction = Vec3(0.0f, -1.0f, 0.0f);
    shot.params.speed = 4.0f;
    shot.params.radius = 0.02f;
    shot.params.acid = 0.5f;
    w->fire(shot);
}

TEST(WorldStages, ErosionAndAcidOnOneBodyEachBookTheirOwnMass) {
    World w;
    buildBarInAWave(&w);
    const double mass0 = w.totals().solidMass;
    fireAcidBall(&w);
    for (int i = 0; i < 60; ++i) w.step(1.0f / 60.0f);
    const WorldTotals t = w.totals();
    // The solids' mass moved by what the two sources booked: the acid's measured geometry, the
    // erosion's measured loss (less deposits), and pieces that dissolved.
    const double lost = mass0 - t.solidMass;
    const double booked = t.geometryRemoved + t.erodedMass - t.depositedMass + t.dissolvedMass;
    std::printf("lost %.6g kg: acid geometry %.6g (reacted %.6g, debt %.3g), eroded %.6g, deposited %.3g, "
                "dissolved %.3g; booked %.6g\n",
                lost, t.geometryRemoved, t.metalRemoved, t.massDebt, t.erodedMass, t.depositedMass, t.dissolvedMass,
                booked);
    ASSERT_GT(t.metalRemoved, 1e-4) << "the acid should react";
    ASSERT_GT(t.erodedMass, 1e-4) << "the wave should erode the bar";
    EXPECT_NEAR(lost, booked, 1e-4 * lost);
    // The acid's geometry is the acid's alone: at most what it reacted (its debt is >= 0 up to the
    // float rounding of the measurement), far below reacted + eroded.
    EXPECT_LE(t.geometryRemoved, t.metalRemoved * (1.0 + 1e-4) + 1e-9)
        << "erosion's mass must not be booked as acid geometry";
    EXPECT_GT(t.massDebt, -1e-4 * t.metalRemoved) << "erosion must not repay the acid's debt";
    // The split of the one move (results are the same for any thread count). With two moves a
    // step (main at c3420d9) it was: lost 0.529281 = acid 0.0060528 + eroded 0.523228.
    EXPECT_NEAR(t.geometryRemoved, kAcidGeometry, 1e-3 * kAcidGeometry);
    // The eroded mass follows the wave's flow, which fluid changes and the float path (Release's
    // fused kernels against the sanitizer build's) move by a little: 3%.
    EXPECT_NEAR(t.erodedMass, kEroded, 3e-2 * kEroded);
    // The same bits on one thread.
    const int threads = threadCount();
    setThreadCount(1);
    World w1;
    buildBarInAWave(&w1);
    fireAcidBall(&w1);
    for (int i = 0; i < 60; ++i) w1.step(1.0f / 60.0f);
    setThreadCount(threads);
    const WorldTotals t1 = w1.totals();
    EXPECT_EQ(t1.geometryRemoved, t.geometryRemoved) << "1 thread against " << threads;
    EXPECT_EQ(t1.erodedMass, t.erodedMass) << "1 thread against " << threads;
    EXPECT_EQ(t1.solidMass, t.solidMass) << "1 thread against " << threads;
}

// A body with both sources moves once a step: one advection and at most one redistancing,
// however many sources wrote F (two moves a step before issue 22's last item).
TEST(WorldStages, ABodyWithBothSourcesMovesOnceAStep) {
    World w;
    buildBarInAWave(&w);
    fireAcidBall(&w);
    int bothSteps = 0, maxMoves = 0, maxRedistancings = 0;
    WorldTotals last = w.totals();
    for (int i = 0; i < 40; ++i) {
        w.step(1.0f / 60.0f);
        const WorldTotals t = w.totals();
        const bool acidMoved = t.geometryRemoved != last.geometryRemoved;
        const bool eroded = t.erodedMass != last.erodedMass;
        bothSteps += acidMoved && eroded;
        maxMoves = std::max(maxMoves, w.flags().surfaceMoves);
        maxRedistancings = std::max(maxRedistancings, w.flags().redistancings);
        // Each step's booked change is the bar's measured one (the ledgers close per step).
        const double lost = last.solidMass - t.solidMass;
        const double booked = (t.geometryRemoved - last.geometryRemoved) + (t.erodedMass - last.erodedMass) -
                              (t.depositedMass - last.depositedMass) + (t.dissolvedMass - last.dissolvedMass);
        EXPECT_NEAR(lost, booked, 1e-6 * last.solidMass) << "step " << i;
        last = t;
    }
    std::printf("steps where both sources moved the bar: %d of 40; surface moves per step at most %d, "
                "redistancings at most %d\n",
                bothSteps, maxMoves, maxRedistancings);
    ASSERT_GT(bothSteps, 3) << "the scene should have the acid and erosion moving one body in one step";
    EXPECT_EQ(maxMoves, 1) << "one body, one surface move a step";
    EXPECT_LE(maxRedistancings, 1);
}

}  // namespace
}  // namespace corrode
