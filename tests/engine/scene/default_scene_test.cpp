// The first thing a new user sees (issue 22): the default scene, as `corrode play` and
// `./scripts/demo.sh` show it, burns acid into metal and breaks a piece off within its first 90
// frames. Checked on a coarser grid than the file's 80 cells to keep the test short (the shots
// are in world coordinates; at 48, 56, 64 and 80 cells the corner comes off on frame 24-25).
#include <gtest/gtest.h>

#include "scene/scene_load.h"
#include "scene/scene_registry.h"

namespace corrode {
namespace {

TEST(DefaultScene, AcidCutsACornerOffWhichFallsWithinNinetyFrames) {
    SceneDef def;
    World world;
    SceneLoadOptions load;
    load.overrides = {"solids[0].resolution=48"};
    ASSERT_EQ(loadNamedScene(kDefaultSceneName, load, SceneBuildOptions{}, &def, &world), "");
    ASSERT_EQ(world.bodies().size(), 1u);
    ASSERT_FALSE(world.bodies()[0].dynamic());
    const double mass0 = world.totals().solidMass;
    const FrameSteps frame = frameSteps(def);
    int brokeAt = -1;
    for (int f = 0; f < 90; ++f) {
        for (int s = 0; s < frame.steps; ++s) world.step(frame.dt);
        ASSERT_FALSE(world.flags().nonFinite) << "frame " << f;
        if (brokeAt < 0 && world.bodies().size() > 1) brokeAt = f;
    }
    const WorldTotals t = world.totals();
    std::printf("acid fired %.0f mol, metal removed %.2f kg of %.2f; a piece broke off on frame %d\n", t.acidFired,
                t.metalRemoved, mass0, brokeAt);
    EXPECT_GT(t.metalRemoved, 0.1 * mass0) << "the acid burns visibly into the block";
    ASSERT_GE(brokeAt, 0) << "no piece broke off in 90 frames";
    EXPECT_LT(brokeAt, 45) << "the piece should come off early enough to be seen falling";
    ASSERT_EQ(world.bodies().size(), 2u);
    const Body& piece = world.bodies()[1];
    EXPECT_TRUE(piece.dynamic());
    EXPECT_GT(piece.mass.mass, 0.5) << "a chunk one can see (kg)";
    const Vec3 com = piece.rigid.worldCom();
    std::printf("the piece: %.2f kg, its centre at y = %.3f m by frame 89\n", piece.mass.mass, double(com.y));
    EXPECT_LT(com.y, 0.15f) << "it fell to the ground (the corner started above y = 0.4 m)";
}

}  // namespace
}  // namespace corrode
