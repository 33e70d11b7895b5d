// Baths and pours (chem/acid_sources.h) through World::step: a bath holds the film it covers at
// its concentration and corrodes only the submerged part; a pour delivers exactly rate *
// duration, counted in the ledgers.
#include <gtest/gtest.h>

#include <cmath>

#include "scene/scene_load.h"
#include "scene/scene_json.h"
#include "world.h"

namespace corrode {
namespace {

constexpr float kDt = 1.0f / 60.0f;

// A static 0.4 m cube spanning y in [0.3, 0.7], no gravity, no ground.
World cubeWorld(float arrheniusA, float acidDiffusion, BodyId* id) {
    World w;
    w.gravity = Vec3(0.0f);
    w.settings.rigid.ground = false;
    w.settings.chemistry.acidDiffusion = acidDiffusion;
    BodyDef d;
    d.name = "cube";
    d.shape = box(Vec3(0.2f));
    d.pose.translation = Vec3(0.0f, 0.5f, 0.0f);
    d.resolution = 32;
    d.density.base = 1738.0f;
    d.material.arrheniusA = arrheniusA;
    EXPECT_EQ(w.addBody(d, id), "");
    return w;
}

double ledgerSum(const World& w, double ChemTally::*field) {
    double s = 0.0;
    for (const Body& b : w.bodies()) s += b.ledger.total.*field;
    return s;
}

// Volume (sub-cell occupancy) of the cells whose centre is above / below y (world).
void splitVolume(const Body& b, float y, double* above, double* below) {
    const GridShape& g = b.levelSet.shape();
    const float h = g.spacing;
    *above = *below = 0.0;
    for (int k = 0; k < g.size.z; ++k)
        for (int j = 0; j < g.size.y; ++j)
            for (int i = 0; i < g.size.x; ++i) {
                const double v = double(cellOccupancy(b.levelSet.phi.at(i, j, k), h)) * h * h * h;
                (b.pose().toWorld(g.cellCenter(i, j, k)).y > y ? *above : *below) += v;
            }
}

TEST(AcidSources, BathHoldsTheCoveredFilmAtItsConcentration) {
    BodyId id = -1;
    World w = cubeWorld(/*A=*/0.0f, /*diffusion=*/0.0f, &id);  // no reaction, no spreading
    AcidBath bath;
    bath.level = 0.45f;
    bath.concentration = 500.0f;
    bath.temperature = 300.0f;
    w.settings.sources.baths.push_back(bath);
    for (int s = 0; s < 3; ++s) w.step(kDt);
    const Body& b = *w.findBody(id);
    const GridShape& g = b.levelSet.shape();
    const float h = g.spacing;
    // The bath's film, concentration x filmThickness mol/m^2, spread over the grid's 1.5 h film.
    const float held = bath.concentration * w.settings.chemistry.filmThickness / (kAcidShellCells * h);
    int covered = 0, dry = 0;
    for (int k = 0; k < g.size.z; ++k)
        for (int j = 0; j < g.size.y; ++j)
            for (int i = 0; i < g.size.x; ++i) {
                const float a = b.chem.acid.at(i, j, k);
                if (!isAcidShell(b.levelSet.phi.at(i, j, k), h)) {
                    EXPECT_EQ(a, 0.0f);
                    continue;
                }
                if (b.pose().toWorld(g.cellCenter(i, j, k)).y <= bath.level) {
                    EXPECT_EQ(a, held);
                    // Held at the start of the step, then one step of heat diffusion along the
                    // film and cooling (at heat_loss_rate + the metal's conduction, 1.5 /s:
                    // 0.17 K of the 6.85 K above ambient).
                    EXPECT_NEAR(b.chem.temperature.at(i, j, k), bath.temperature, 0.3f);
                    ++covered;
                } else {
                    EXPECT_EQ(a, 0.0f);
                    ++dry;
                }
            }
    EXPECT_GT(covered, 100);
    EXPECT_GT(dry, 100);
    // The ledger counts the bath's acid once (later steps found the film already full).
    const double onGrid = computeMoles(b.chem.acid);
    EXPECT_NEAR(onGrid, covered * double(held) * h * h * h, 1e-6 * onGrid);
    EXPECT_NEAR(ledgerSum(w, &ChemTally::acidFromBath), onGrid, 1e-6 * onGrid);
    EXPECT_NEAR(w.totals().acidFromBaths, onGrid, 1e-6 * onGrid);
    EXPECT_EQ(w.findBody(id)->mass.volume, b.mass.volume);
}

TEST(AcidSources, BathCorrodesOnlyTheSubmergedPart) {
    BodyId id = -1;
    World w = cubeWorld(/*A=*/1000.0f, /*diffusion=*/0.0f, &id);
    AcidBath bath;
    bath.level = 0.45f;  // the lower 0.15 m of the 0.4 m cube
    w.settings.sources.baths.push_back(bath);
    const float h = w.findBody(id)->levelSet.spacing();
    // Cells more than 3 cells above the waterline are out of reach of the film and of the
    // speed's extension along the normals (the band's stencil).
    const float dryAbove = bath.level + 3.0f * h;
    double above0, below0;
    splitVolume(*w.findBody(id), dryAbove, &above0, &below0);
    for (int s = 0; s < 30; ++s) w.step(kDt);
    double above1, below1;
    splitVolume(*w.findBody(id), dryAbove, &above1, &below1);
    const WorldTotals t = w.totals();
    EXPECT_GT(t.acidConsumed, 0.0);
    // The submerged part lost metal: the bath never runs dry, so it keeps eating at its rate.
    // (At 1 mol/L and the default 1 cm film the bath eats ~0.15 mm/s: 0.075 mm over 0.4 m^2
    // in these 0.5 s, 0.09 %.)
    EXPECT_LT(below1, below0 * 0.9995) << below0 << " -> " << below1;
    // ... and what it lost is the metal the reaction removed (mass correction, corrosion.h).
    EXPECT_NEAR(below0 - below1, t.metalRemoved / 1738.0, 0.05 * (below0 - below1));
    // The dry part did not corrode (redistancing moves flat faces by far less than 1e-5).
    EXPECT_NEAR(above1, above0, 1e-5 * above0);
    // Acid balance: what the bath supplied = what is on the film + what reacted.
    EXPECT_NEAR(t.acidFromBaths, t.acid + t.acidConsumed, 1e-5 * t.acidFromBaths);
}

TEST(AcidSources, PourDeliversRateTimesDurationCountedInTheLedger) {
    BodyId id = -1;
    World w = cubeWorld(/*A=*/0.0f, /*diffusion=*/1e-4f, &id);  // no reaction: acid stays
    AcidPour pour;
    pour.position = Vec3(0.05f, 1.5f, -0.03f);
    pour.direction = Vec3(0.0f, -1.0f, 0.0f);
    pour.radius = 0.04f;
    pour.rate = 2.0f;
    pour.start = 0.105;  // neither end on a step boundary (steps of 1/60 s)
    pour.end = 0.37;
    w.settings.sources.pours.push_back(pour);
    for (int s = 0; s < 6; ++s) w.step(kDt);  // to t = 0.1: not started
    EXPECT_EQ(w.totals().acidPoured, 0.0);
    EXPECT_EQ(computeMoles(w.findBody(id)->chem.acid), 0.0);
    for (int s = 0; s < 34; ++s) w.step(kDt);  // to t = 0.667: finished
    const double expected = double(pour.rate) * (pour.end - pour.start);
    const WorldTotals t = w.totals();
    EXPECT_NEAR(t.acidPoured, expected, 1e-12 * expected);  // sums of step overlaps, in double
    EXPECT_EQ(t.acidSpilled, 0.0);
    // depositAcid adds to float cells: exact up to float rounding (~1e-7 relative per deposit).
    EXPECT_NEAR(ledgerSum(w, &ChemTally::acidDeposited), expected, 1e-5 * expected);
    EXPECT_NEAR(t.acidDeposited, expected, 1e-5 * expected);
    const Body& b = *w.findBody(id);
    // On the film, or reacted (with A = 0 only the kAcidCutoff tail at the spreading front).
    EXPECT_NEAR(computeMoles(b.chem.acid) + t.acidConsumed, expected, 1e-5 * expected);
    EXPECT_LT(t.acidConsumed, 1e-3 * expected);
    // It landed under the spout, on the top face.
    const GridShape& g = b.levelSet.shape();
    Vec3d centroid(0.0);
    double sum = 0.0;
    for (int k = 0; k < g.size.z; ++k)
        for (int j = 0; j < g.size.y; ++j)
            for (int i = 0; i < g.size.x; ++i) {
                const double a = b.chem.acid.at(i, j, k);
                centroid += a * Vec3d(b.pose().toWorld(g.cellCenter(i, j, k)));
                sum += a;
            }
    centroid /= sum;
    EXPECT_NEAR(centroid.x, 0.05, 0.02);
    EXPECT_NEAR(centroid.z, -0.03, 0.02);
    EXPECT_NEAR(centroid.y, 0.7 + kAcidShellCells * 0.5 * g.spacing, g.spacing);
    // One more pour step after the end adds nothing.
    w.step(kDt);
    EXPECT_EQ(w.totals().acidPoured, t.acidPoured);
}

TEST(AcidSources, PourThatMissesEverySolidIsSpilled) {
    BodyId id = -1;
    World w = cubeWorld(1000.0f, 1e-4f, &id);
    AcidPour pour;
    pour.position = Vec3(1.0f, 1.5f, 0.0f);  // beside the cube, pouring straight down
    pour.rate = 3.0f;
    pour.end = 0.25;
    w.settings.sources.pours.push_back(pour);
    for (int s = 0; s < 20; ++s) w.step(kDt);
    const WorldTotals t = w.totals();
    EXPECT_NEAR(t.acidPoured, 0.75, 1e-12);
    EXPECT_EQ(t.acidSpilled, t.acidPoured);
    EXPECT_EQ(t.acid, 0.0);
    EXPECT_EQ(t.acidDeposited, 0.0);
}

// Scene keys reach the World (applySceneSettings), with the documented defaults.
TEST(AcidSources, SceneBathsAndPoursBecomeWorldSources) {
    const std::string text = R"({
      "solids": [ { "shape": { "type": "sphere", "radius": 0.3 }, "resolution": 24 } ],
      "acid": [
        { "type": "bath", "level": 0.2, "concentration": 800 },
        { "type": "pour", "position": [0, 2, 0], "rate": 3, "start": 0.5, "end": 1.5, "direction": [0, -2, 0] },
        { "type": "shot", "time": 0.1, "position": [0, 1, 2] },
        { "type": "bath" }
      ] })";
    SceneDef def;
    ASSERT_EQ(parseSceneText(text, "test.json", "", "test", SceneLoadOptions{}, &def), "");
    World w;
    ASSERT_EQ(loadScene(def, &w), "");
    const AcidSources& src = w.settings.sources;
    ASSERT_EQ(src.baths.size(), 2u);
    EXPECT_EQ(src.baths[0].level, 0.2f);
    EXPECT_EQ(src.baths[0].concentration, 800.0f);
    EXPECT_EQ(src.baths[1].level, 0.0f);
    EXPECT_EQ(src.baths[1].concentration, 1000.0f);
    EXPECT_EQ(src.baths[1].temperature, 293.15f);
    ASSERT_EQ(src.pours.size(), 1u);
    EXPECT_EQ(src.pours[0].rate, 3.0f);
    EXPECT_EQ(src.pours[0].start, 0.5);
    EXPECT_EQ(src.pours[0].end, 1.5);
    EXPECT_EQ(src.pours[0].direction, Vec3(0, -1, 0));  // normalised on load
    EXPECT_EQ(src.pours[0].radius, 0.05f);
    EXPECT_EQ(validateAcidSources(src), "");
}

TEST(AcidSources, ValidationNamesTheSource) {
    AcidSources s;
    s.pours.push_back(AcidPour{});
    EXPECT_EQ(validateAcidSources(s), "");
    s.pours[0].rate = -1.0f;
    EXPECT_NE(validateAcidSources(s).find("pour 0: rate"), std::string::npos);
    s.pours.clear();
    s.baths.push_back(AcidBath{});
    s.baths[0].concentration = 0.0f;
    EXPECT_NE(validateAcidSources(s).find("bath 0: concentration"), std::string::npos);
    AcidPour p;
    p.rate = 4.0f;
    p.start = 1.0;
    p.end = 2.0;
    EXPECT_NEAR(pourMoles(p, 0.9, 0.2), 4.0 * 0.1, 1e-12);
    EXPECT_NEAR(pourMoles(p, 1.2, 0.1), 4.0 * 0.1, 1e-12);
    EXPECT_NEAR(pourMoles(p, 1.95, 0.1), 4.0 * 0.05, 1e-12);
    EXPECT_EQ(pourMoles(p, 2.0, 0.1), 0.0);
    EXPECT_EQ(pourMoles(p, 0.5, 0.5), 0.0);
}

}  // namespace
}  // namespace corrode
