#include <gtest/gtest.h>

#include <cmath>

#include "levelset/level_set_fill.h"
#include "level_set_test_util.h"

namespace corrode {
namespace {

using namespace testutil;

TEST(LevelSetFill, ClampsToTheBandAndMarksActiveBricks) {
    const int n = 32;
    const float h = 0.05f;
    const Vec3 c(0.8f, 0.8f, 0.8f);
    LevelSet ls = makeSphere(n, h, c, 0.4f, 3.0f);
    const float w = ls.bandWidth();
    EXPECT_FLOAT_EQ(w, 3.0f * h);
    for (int k = 0; k < n; ++k)
        for (int j = 0; j < n; ++j)
            for (int i = 0; i < n; ++i) {
                const float exact = glm::length(ls.shape().cellCenter(i, j, k) - c) - 0.4f;
                ASSERT_FLOAT_EQ(ls.phi.at(i, j, k), std::clamp(exact, -w, w));
            }
    LevelSet ref = ls;
    ref.updateActiveBricks();
    EXPECT_EQ(brickFlags(ls.bricks), brickFlags(ref.bricks));
    EXPECT_GT(ls.bricks.count(BrickMask::Active), 0);
    EXPECT_LT(ls.bricks.count(BrickMask::Active), ls.bricks.brickCount());  // the far corners
    EXPECT_EQ(ls.bricks.count(BrickMask::Dirty), ls.bricks.brickCount());
}

}  // namespace
}  // namespace corrode
