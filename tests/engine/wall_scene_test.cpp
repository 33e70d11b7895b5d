// The wall burnt through by the player (paper figure 7, issues 4 and 6), the bundled scene as
// `corrode run` runs it: the line of strong shots cuts the wall's top corner loose, the corner
// falls out as a body of its own and comes to rest on the ground; the static wall stays where it
// is, and the mass is accounted for throughout.
#include <gtest/gtest.h>

#include "engine/bundled_scene.h"

namespace corrode {
namespace {

TEST(WallScene, CornerCutLooseFallsOutAndComesToRest) {
    SceneDef def;
    World world;
    // At 64 cells instead of the preset's 96, to keep the sanitizer run short.
    ASSERT_EQ(buildBundledScene("wall", &def, &world, {"solids[0].resolution=64"}), "");
    ASSERT_EQ(world.bodies().size(), 1u);
    ASSERT_FALSE(world.bodies()[0].dynamic());
    const Vec3 wallAt = world.bodies()[0].rigid.pose.translation;
    const double mass0 = world.totals().solidMass;

    const double frameDt = 1.0 / def.fps;
    const int steps = stepsPerFrame(frameDt, def.timeStep);
    const float dt = float(frameDt / steps);
    int cutFrame = -1;
    float startY = 0.0f;
    const Body* chunk = nullptr;
    for (int frame = 1; frame <= 120; ++frame) {
        for (int s = 0; s < steps; ++s) world.step(dt);
        ASSERT_FALSE(world.flags().nonFinite) << "frame " << frame;
        // The World re-sums only the bricks the acid changed (MassCache): bitwise what summing
        // every brick gives.
        if (frame % 10 == 0)
            for (const Body& b : world.bodies()) {
                const MassProperties full =
                    computeMassProperties(b.levelSet, b.density, world.settings.volumeMethod);
                ASSERT_EQ(b.mass.mass, full.mass) << "frame " << frame << ", body " << b.id;
                ASSERT_EQ(b.mass.volume, full.volume);
                ASSERT_EQ(b.mass.centerOfMass, full.centerOfMass);
                ASSERT_EQ(b.mass.inertia, full.inertia);
            }
        chunk = nullptr;
        for (const Body& b : world.bodies())
            if (b.dynamic()) chunk = &b;
        if (chunk && cutFrame < 0) {
            cutFrame = frame;
            startY = chunk->rigid.worldCom().y;
        }
    }
    ASSERT_GT(cutFrame, 0) << "the corner never came loose";
    ASSERT_NE(chunk, nullptr) << "the corner dissolved";
    EXPECT_EQ(world.bodies().size(), 2u);
    // Cut above 0.7 m (the corner's lower end), now lying on the ground (y = 0): fell out.
    EXPECT_GT(startY, 0.7f);
    EXPECT_LT(chunk->rigid.worldCom().y, 0.15f);
    EXPECT_GT(chunk->mass.mass, 1.0) << "kg: a chunk, not a sliver";
    EXPECT_LT(glm::length(chunk->rigid.linearVelocity), 0.05f) << "at rest";
    EXPECT_EQ(world.bodies()[0].rigid.pose.translation, wallAt);
    // Mass: what the surfaces' motion took off the grids, and what dissolved, is what the solids
    // lost. The 100 mol shots react faster than the surface may move in a step (the sub-step
    // cap), so some reacted metal is owed to the geometry (the mass debt) and repaid as the
    // surface goes on moving. The wall sheds slivers all along; each split used to forgive the
    // wall's debt, which then grew to a fifth of the metal reacted (5.6 of 27 kg). The wall
    // keeps its debt through a split now: 0.36 of 23 kg.
    const WorldTotals t = world.totals();
    double measured = 0.0;  // kg in the bodies now, summed from their grids (eq 4), not the ledger
    for (const Body& b : world.bodies())
        measured += computeMassProperties(b.levelSet, b.density, world.settings.volumeMethod).mass;
    std::printf("[ wall ] mass0 %.6f kg, measured %.6f, dissolved %.6f, geometry removed %.6f, "
                "metal reacted %.6f, debt %.6f; residual %.3e kg\n",
                mass0, measured, t.dissolvedMass, t.geometryRemoved, t.metalRemoved, t.massDebt,
                measured + t.dissolvedMass + t.geometryRemoved - mass0);
    // The bound is a millionth of the mass that moved (observed: ~2e-9 kg of ~23 kg): a leak of
    // a gram fails it. The bodies' mass is re-measured from their grids, not read off the ledger.
    EXPECT_NEAR(measured + t.dissolvedMass + t.geometryRemoved, mass0, 1e-6 * t.geometryRemoved);
    EXPECT_NEAR(t.solidMass, measured, 1e-9 * mass0) << "the World's mass cache against the grids";
    EXPECT_LT(t.massDebt, 0.05 * t.metalRemoved);
}

}  // namespace
}  // namespace corrode
