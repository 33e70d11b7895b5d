// The acid presets do what their descriptions say: the plate pits (paper figure 6). (The wall's
// hole is checked by a render test, tests/render: light through it.)
#include <gtest/gtest.h>

#include <algorithm>
#include <cstdio>
#include <vector>

#include "scene/scene_load.h"
#include "scene/scene_json.h"
#include "scene/scene_registry.h"
#include "quick_tests.h"

namespace corrode {
namespace {

// World y of the top surface of `body` above (x, z): the first sign change of phi going down from
// `fromY`, interpolated linearly between samples h / 4 apart.
float topSurfaceY(const Body& body, float x, float z, float fromY, float toY) {
    const float step = 0.25f * body.levelSet.spacing();
    float prevY = fromY;
    float prev = body.levelSet.phi.sample(body.pose().toLocal(Vec3(x, fromY, z)));
    for (float y = fromY - step; y >= toY; y -= step) {
        const float v = body.levelSet.phi.sample(body.pose().toLocal(Vec3(x, y, z)));
        if (prev > 0.0f && v <= 0.0f) return prevY + (y - prevY) * prev / (prev - v);
        prev = v;
        prevY = y;
    }
    return toY;
}

float median(std::vector<float> v) {
    std::sort(v.begin(), v.end());
    return v[v.size() / 2];
}

// With a large B and little heat diffusion, the reaction runs away where the droplets first heat
// the film and stays slow elsewhere: pits at the droplets, a barely touched top between. The
// heat rides down with the film (carryAcidOnBricks takes it along with the acid), so a pit keeps
// sinking as long as the bath feeds it.
TEST(Presets, PlatePitsWhereTheDropletsLand) {
    SceneDef def;
    SceneLoadOptions load;
    load.overrides = {"solids[0].resolution=96"};  // the preset's 128 is slower than a test
    const bool quick = quickTestsSkipping("the pit bounds (measured at 96 cells): 48 cells, a finite state");
    if (quick) load.overrides = {"solids[0].resolution=48"};
    World world;
    ASSERT_EQ(loadNamedScene("plate", load, SceneBuildOptions{}, &def, &world), "");
    std::vector<Vec3> shotOrigins;  // where the scripted droplets start (right above their site)
    for (const AcidSourceDef& a : def.acid)
        if (a.kind == AcidSourceKind::Shot) shotOrigins.push_back(a.position);
    ASSERT_GE(shotOrigins.size(), 5u);
    const FrameSteps frame = frameSteps(def);
    const int steps = frame.steps;
    const float dt = frame.dt;
    for (int f = 0; f < def.frames; ++f)
        for (int s = 0; s < steps; ++s) world.step(dt);
    ASSERT_FALSE(world.flags().nonFinite);
    ASSERT_EQ(world.bodies().size(), 1u);
    const Body& plate = world.bodies().front();
    const float top0 = plate.pose().translation.y + 0.03f;  // the box's half height
    std::vector<float> pits, between;
    for (const Vec3& o : shotOrigins) pits.push_back(top0 - topSurfaceY(plate, o.x, o.z, 0.6f, 0.4f));
    for (float x = -0.5f; x <= 0.5f; x += 0.05f)
        for (float z = -0.32f; z <= 0.32f; z += 0.05f) {
            bool far = true;
            for (const Vec3& o : shotOrigins) far &= glm::length(glm::vec2(x - o.x, z - o.z)) > 0.1f;
            if (far) between.push_back(top0 - topSurfaceY(plate, x, z, 0.6f, 0.4f));
        }
    ASSERT_GT(between.size(), 20u);
    const float h = plate.levelSet.spacing();
    std::printf("pit depth median %.4f m, between median %.4f m (h %.4f m)\n", median(pits), median(between), h);
    if (quick) return;
    // Measured at 96 cells (h = 1.4 cm), 10 s: pits 22.8-27.2 mm deep (median 25.6 mm, 1.8 h),
    // the top between them 0.41 mm (0.03 h). Without the heat carried with the film the pits
    // stall below one cell (median 12.9 mm, the hot film cells drift out of the film and the new
    // ones next to the metal stay cold). The bounds leave some room either way.
    const float shallowest = *std::min_element(pits.begin(), pits.end());
    EXPECT_GT(shallowest, 1.0f * h) << "a droplet site did not pit";
    EXPECT_GT(median(pits), 1.4f * h) << "the pits stalled";
    EXPECT_LT(median(between), 0.1f * h) << "the plate corroded all over, not in pits";
    EXPECT_GT(median(pits), 30.0f * median(between)) << "pits not distinct from the top";
}

}  // namespace
}  // namespace corrode
