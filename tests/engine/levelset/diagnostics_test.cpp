#include <gtest/gtest.h>

#include <cmath>
#include <limits>

#include "levelset/diagnostics.h"
#include "levelset/reinit.h"
#include "level_set_test_util.h"

namespace corrode {
namespace {

using namespace testutil;

constexpr int kN = 32;
constexpr float kH = 1.0f / kN;
const Vec3 kCentre(0.5f + 0.1f * kH, 0.5f - 0.2f * kH, 0.5f + 0.3f * kH);

LevelSet sphere(float band = 4.0f) { return makeSphere(kN, kH, kCentre, 9.0f * kH, band); }

TEST(Diag, HealthyFieldsPass) {
    LevelSet ls = sphere();
    EXPECT_EQ(checkLevelSet(ls), "");  // the analytic distance, clamped
    reinitialize(&ls);
    EXPECT_EQ(checkLevelSet(ls), "");
    LevelSet plate(cubeShape(kN, kH));
    fillFromSdf([](const Vec3& p) { return std::abs(p.y - 0.51f) - kH; }, &plate);
    reinitialize(&plate);
    EXPECT_EQ(checkLevelSet(plate), "");  // 2-cell plate: its medial plane is no problem
}

TEST(Diag, ReportsNonFiniteWithCell) {
    LevelSet ls = sphere();
    ls.phi.at(3, 4, 5) = std::numeric_limits<float>::quiet_NaN();
    ls.phi.at(6, 4, 5) = std::numeric_limits<float>::infinity();
    const std::string msg = checkLevelSet(ls);
    EXPECT_NE(msg.find("non-finite"), std::string::npos) << msg;
    EXPECT_NE(msg.find("2 cells"), std::string::npos) << msg;
    EXPECT_NE(msg.find("(3, 4, 5)"), std::string::npos) << msg;
}

TEST(Diag, ReportsScaledFieldAsNotADistance) {
    LevelSet ls = sphere();
    // phi * 3, still clamped to the band: |grad phi| = 3 everywhere in the band.
    for (float& v : ls.phi.data()) v = std::clamp(3.0f * v, -ls.bandWidth(), ls.bandWidth());
    const std::string msg = checkLevelSet(ls);
    EXPECT_NE(msg.find("not a signed distance"), std::string::npos) << msg;
    EXPECT_NE(msg.find("|grad phi|"), std::string::npos) << msg;
    // Unclamped, the values also exceed the band.
    LevelSet raw = sphere();
    for (float& v : raw.phi.data()) v *= 3.0f;
    EXPECT_NE(checkLevelSet(raw).find("wrong clamping"), std::string::npos);
}

TEST(Diag, ReportsThinBand) {
    LevelSet ls = sphere(1.0f);  // one cell each side
    const std::string msg = checkLevelSet(ls);
    EXPECT_NE(msg.find("band too thin"), std::string::npos) << msg;
}

TEST(Diag, ReportsBandCellsOutsideActiveBricks) {
    LevelSet ls = sphere();
    ls.bricks.clearAll(BrickMask::Active);
    EXPECT_NE(checkLevelSet(ls).find("stale Active"), std::string::npos);
}

TEST(Diag, ReportsSurfaceWithoutBand) {
    LevelSet ls = sphere();
    // Collapse the band: every value becomes +-w, so sign changes sit between clamped cells.
    for (float& v : ls.phi.data()) v = v < 0.0f ? -ls.bandWidth() : ls.bandWidth();
    EXPECT_NE(checkLevelSet(ls).find("no band around the surface"), std::string::npos);
}

}  // namespace
}  // namespace corrode
