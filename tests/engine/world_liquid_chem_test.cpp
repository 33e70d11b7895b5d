// Acid and heat in the liquid (engine/world_liquid_chem.cpp, WorldSettings::acidInLiquid): the
// exchange at the interface conserves acid, the reaction rate converges with the fluid's and the
// solid's grids and the step, the heat released is the heat in the liquid's temperature change,
// the acid ledger across films and liquid closes, and with the fluid off nothing changes.
#include <gtest/gtest.h>

#include <cmath>
#include <cstdio>

#include "engine/bundled_scene.h"
#include "scene/scene_json.h"
#include "world.h"

namespace corrode {
namespace {

struct TankOptions {
    int fluidCells = 16;         // along x and z (0.4 m); y 0.4 m too
    int solidResolution = 32;    // the cube's grid
    float arrheniusA = 2e4f;     // 1/s (k = 21.6 /s at 293.15 K with B = 2000)
    float reactionHeat = 0.0f;   // J/mol
    float filmThickness = 2e-5f; // m: a thin film keeps the liquid's depletion small
    float acidPerSolid = 2.0f, gasPerSolid = 1.0f;
    float concentration = 1000.0f;  // mol/m^3 in the tank
    bool openTop = false;
    std::vector<FluidEmitter> emitters;  // fluid frame (the world's: pose identity)
};

// A static 0.16 m magnesium cube centred at (0.2, 0.18, 0.2), under acid liquid up to y = 0.32
// in a 0.4 m box (walls all round; air above the liquid). No gravity on the bodies' side matters:
// the cube is static.
void buildTank(const TankOptions& o, World* w) {
    w->settings.rigid.ground = false;
    w->settings.acidInLiquid = true;
    w->settings.chemistry.filmThickness = o.filmThickness;
    BodyDef d;
    d.name = "cube";
    d.shape = box(Vec3(0.08f));
    d.pose.translation = Vec3(0.2f, 0.18f, 0.2f);
    d.resolution = o.solidResolution;
    d.density.base = 1738.0f;
    d.material.arrheniusA = o.arrheniusA;
    d.material.reactionHeat = o.reactionHeat;
    d.material.acidPerSolid = o.acidPerSolid;
    d.material.gasPerSolid = o.gasPerSolid;
    ASSERT_EQ(w->addBody(d), "");
    AcidBath bath;
    bath.level = 0.32f;
    bath.concentration = o.concentration;
    w->settings.sources.baths.push_back(bath);
    FluidConfig c;
    c.resolution = Vec3i(o.fluidCells);
    c.spacing = 0.4f / float(o.fluidCells);
    FluidSettings s;
    if (o.openTop) s.faces[3].kind = FluidBoundary::Kind::Open;
    s.surface.particles = false;
    s.emitters = o.emitters;
    std::vector<Sdf> liquid;
    liquid.push_back(translate(box(Vec3(0.2f, 0.16f, 0.2f)), Vec3(0.2f, 0.16f, 0.2f)));
    ASSERT_EQ(w->configureFluid(c, s, liquid, true), "");
}

TEST(LiquidChem, TheExchangeConservesAcid) {
    World w;
    TankOptions o;
    o.arrheniusA = 2e5f;  // strong, so each step moves a visible amount
    o.filmThickness = 1e-3f;
    buildTank(o, &w);
    // Film acid on the cube's top (it dissolves into the liquid over it in the first step).
    Body& b = w.bodies()[0];
    ASSERT_GT(depositAcid(Vec3(0.0f, 0.08f, 0.0f), 0.03f, 0.5, b.levelSet, &b.chem, &b.ledger), 0.49);
    double worst = 0.0;
    for (int i = 0; i < 20; ++i) {
        const WorldTotals t0 = w.totals();
        w.step(1.0f / 60.0f);
        const WorldTotals t1 = w.totals();
        // Closed box: the transport keeps the total (rescaled); the exchange moves film acid into
        // the liquid and the reaction consumes from it, all booked.
        const double before = t0.acidInLiquid + t0.acid;
        const double after = t1.acidInLiquid + t1.acid + (t1.acidConsumed - t0.acidConsumed);
        worst = std::max(worst, std::abs(after - before) / before);
    }
    const WorldTotals t = w.totals();
    std::printf("exchange: film acid dissolved %.6f mol, consumed from the liquid %.6f mol (ledger %.6f), worst "
                "relative imbalance per step %.2e (want < 1e-6)\n",
                t.acidFilmsDissolved, t.acidFromLiquid, w.fluid().liquidAcid.consumed, worst);
    EXPECT_GT(t.acidFilmsDissolved, 0.49);
    EXPECT_GT(t.acidFromLiquid, 1e-3);
    EXPECT_NEAR(t.acidFromLiquid, w.fluid().liquidAcid.consumed, 1e-9 * t.acidFromLiquid + 1e-12);
    EXPECT_LT(worst, 1e-6);
}

// Metal removed in `seconds` against the per-area rate k C delta A (A: the cube's 6 faces).
double metalRemoved(const TankOptions& o, float dt, float seconds, double* analytic) {
    World w;
    buildTank(o, &w);
    const int steps = int(std::lround(seconds / dt));
    for (int i = 0; i < steps; ++i) w.step(dt);
    const double k = double(o.arrheniusA) * std::exp(-2000.0 / 293.15);
    *analytic = k * o.concentration * o.filmThickness * 6.0 * 0.16 * 0.16 * seconds;
    double m = 0.0;
    for (const Body& b : w.bodies()) m += b.ledger.total.metalRemoved;
    return m;
}

TEST(LiquidChem, TheReactionRateConvergesWithGridsAndStep) {
    struct Row {
        int fluid, solid;
        float dt;
    };
    const Row rows[] = {{16, 32, 1.0f / 60}, {32, 32, 1.0f / 60}, {16, 64, 1.0f / 60}, {16, 32, 1.0f / 120}};
    std::printf("| fluid cells | solid resolution | dt (s) | metal removed (mol) | / k C delta A t |\n");
    std::printf("|---|---|---|---|---|\n");
    double first = 0.0;
    for (const Row& r : rows) {
        TankOptions o;
        o.fluidCells = r.fluid;
        o.solidResolution = r.solid;
        double analytic = 0.0;
        const double m = metalRemoved(o, r.dt, 0.3f, &analytic);
        std::printf("| %d | %d | 1/%d | %.5f | %.4f |\n", r.fluid, r.solid, int(std::lround(1.0 / r.dt)), m,
                    m / analytic);
        if (first == 0.0) first = m;
        // The liquid next to the cube depletes a little over 0.3 s (k delta / h_f ~ 2 % at 16
        // cells), the cube's edges count a little area: within 5 % of the analytic rate, and
        // within 3 % of the first row.
        EXPECT_NEAR(m / analytic, 1.0, 0.05);
        EXPECT_NEAR(m / first, 1.0, 0.03);
    }
}

TEST(LiquidChem, TheReactionHeatIsTheLiquidsTemperatureChange) {
    World w;
    TankOptions o;
    o.arrheniusA = 2e5f;
    o.filmThickness = 1e-3f;
    o.reactionHeat = 4.6e5f;
    buildTank(o, &w);
    auto liquidHeat = [&]() {
        const FluidState& fs = w.fluid().state;
        const double v = std::pow(double(fs.cells.spacing), 3.0);
        double e = 0.0;
        for (float t : fs.temperature.data()) e += double(t) - 293.15;
        return e * v * w.settings.chemistry.liquidHeatCapacity;  // rho c_p V dT, J
    };
    for (int i = 0; i < 30; ++i) w.step(1.0f / 60.0f);
    const double released = w.totals().heat;
    const double inLiquid = liquidHeat();
    std::printf("heat: released %.1f J, in the liquid (rho c_p V dT) %.1f J, ratio %.5f (want 1 within 1 %%)\n",
                released, inLiquid, inLiquid / released);
    EXPECT_GT(released, 100.0);
    EXPECT_NEAR(inLiquid / released, 1.0, 0.01);
}

TEST(LiquidChem, TheAcidLedgerClosesAcrossFilmsAndLiquid) {
    World w;
    TankOptions o;
    o.arrheniusA = 2e4f;
    o.filmThickness = 1e-3f;
    o.openTop = true;
    o.acidPerSolid = 1.0f;  // another stoichiometry on the way
    buildTank(o, &w);
    w.gravity = Vec3(0.0f, -9.81f, 0.0f);
    // Balls dropped into the liquid beside the cube (they dissolve where they enter it) and one
    // onto the cube (its film is under the liquid: it dissolves too).
    for (int i = 0; i < 3; ++i) {
        Shot s;
        s.origin = Vec3(0.05f + 0.15f * float(i), 0.5f, 0.05f + 0.15f * float(i));
        s.direction = Vec3(0.0f, -1.0f, 0.0f);
        s.params.acid = 0.5f;
        s.params.speed = 3.0f;
        w.fire(s);
    }
    // A pour of acid liquid from above, for half a second.
    AcidPour pour;
    pour.position = Vec3(0.3f, 0.6f, 0.3f);
    pour.direction = Vec3(0.0f, -1.0f, 0.0f);
    pour.radius = 0.03f;
    pour.rate = 2.0f;
    pour.concentration = 2000.0f;
    pour.end = 0.5;
    w.settings.sources.pours.push_back(pour);
    const double volume0 = w.fluid().state.surface.volume();
    for (int i = 0; i < 60; ++i) w.step(1.0f / 60.0f);
    std::printf("the pour's liquid: %.2e m^3 nominal (rate x time / concentration), the liquid grew by %.2e m^3\n",
                1.0 / 2000.0, w.fluid().state.surface.volume() - volume0);
    const WorldTotals t = w.totals();
    const double in = t.acidFired + t.acidPoured + t.acidFromBaths + t.acidLiquidInitial;
    std::printf("ledger: fired %.4f + poured %.4f + initial %.4f = in flight %.4f + liquid %.4f + films %.4f + "
                "consumed %.4f + outflow %.4f + missed %.4f + spilled %.4f; balls dissolved %.4f; error %.2e "
                "(%.2e of the acid; want < 1e-3); transport corrections %.4f\n",
                t.acidFired, t.acidPoured, t.acidLiquidInitial, t.acidInFlight, t.acidInLiquid, t.acid,
                t.acidConsumed, t.acidOutflow, t.acidMissed, t.acidSpilled, t.acidBallsDissolved,
                t.acidLedgerError, std::abs(t.acidLedgerError) / in, t.acidCorrected);
    EXPECT_NEAR(t.acidPoured, 1.0, 1e-4);
    EXPECT_NEAR(t.acidFired, 1.5, 1e-6);
    EXPECT_GT(t.acidBallsDissolved, 0.99);  // the two beside the cube
    EXPECT_GT(t.acidFromLiquid, 0.0);
    EXPECT_LT(std::abs(t.acidLedgerError), 1e-3 * in);
    // The transport is in flux form: the ledger closes without corrections (float rounding).
    EXPECT_LT(t.acidCorrected, 1e-5 * in);
    // The gas follows the material's stoichiometry (1 mol per mol of solid).
    double gas = 0.0, metal = 0.0;
    for (const Body& b : w.bodies()) gas += b.ledger.total.gasProduced, metal += b.ledger.total.metalRemoved;
    EXPECT_NEAR(gas, metal, 1e-9 * metal);
}

// A concentrated jet from an emitter (the hose's and the pours' path) falls through air into the
// tank, whose top is open: the emitter delivers its acid x speed x pi r^2 x time (not a refill of
// its ball every sub-step), and the flux-form transport closes the ledger with no correction.
TEST(LiquidChem, AnEmitterDeliversItsRateTimesTimeAndTheTransportConservesAcid) {
    World w;
    TankOptions o;
    o.openTop = true;
    o.concentration = 100.0f;
    FluidEmitter e;
    e.position = Vec3(0.06f, 0.37f, 0.06f);
    e.direction = Vec3(0.0f, -1.0f, 0.0f);
    e.radius = 0.03f;
    e.speed = 1.5f;
    e.acid = 4000.0f;
    o.emitters.push_back(e);
    buildTank(o, &w);
    w.gravity = Vec3(0.0f, -9.81f, 0.0f);
    const int steps = 30;
    for (int i = 0; i < steps; ++i) w.step(1.0f / 60.0f);
    const double nominal = double(e.acid) * e.speed * kPi * double(e.radius) * e.radius * steps / 60.0;
    const WorldTotals t = w.totals();
    const double in = t.acidPoured + t.acidLiquidInitial;
    std::printf("emitter: delivered %.6f mol vs acid x speed x pi r^2 x t %.6f mol (rel %.2e, want < 1e-4); "
                "transport corrections %.3e mol (%.2e of the acid, want < 1e-5); ledger error %.2e\n",
                t.acidPoured, nominal, std::abs(t.acidPoured - nominal) / nominal, t.acidCorrected,
                t.acidCorrected / in, t.acidLedgerError);
    EXPECT_NEAR(t.acidPoured, nominal, 1e-4 * nominal);
    EXPECT_LT(t.acidCorrected, 1e-5 * in);
    EXPECT_LT(std::abs(t.acidLedgerError), 1e-5 * in);
}

// Shots at a cube for a second; with the fluid configured but off, the liquid mode changes
// nothing (bitwise), and the default material is today's magnesium.
TEST(LiquidChem, WithTheFluidOffTheFilmModelIsUnchanged) {
    auto run = [](bool liquidMode, std::vector<float>* phi, ChemTally* tally) {
        World w;
        TankOptions o;
        o.arrheniusA = 1000.0f;
        buildTank(o, &w);
        w.settings.acidInLiquid = liquidMode;
        w.settings.sources.baths.clear();
        w.setFluidEnabled(false);
        for (int i = 0; i < 3; ++i) {
            Shot s;
            s.origin = Vec3(0.2f, 0.18f + 0.03f * float(i), 0.6f);
            s.params.acid = 1.0f;
            w.fire(s);
        }
        for (int i = 0; i < 60; ++i) w.step(1.0f / 60.0f);
        *phi = w.bodies()[0].levelSet.phi.data();
        *tally = w.bodies()[0].ledger.total;
    };
    std::vector<float> a, b;
    ChemTally ta, tb;
    run(false, &a, &ta);
    run(true, &b, &tb);
    std::printf("fluid off: metal removed %.6f mol (film mode) vs %.6f mol (liquid mode)\n", ta.metalRemoved,
                tb.metalRemoved);
    EXPECT_GT(ta.metalRemoved, 0.1);
    EXPECT_EQ(ta.metalRemoved, tb.metalRemoved);
    EXPECT_EQ(ta.acidConsumed, 2.0 * ta.metalRemoved);
    EXPECT_TRUE(a == b);
    Material m;
    EXPECT_EQ(m.acidPerSolid, 2.0f);
    EXPECT_EQ(m.gasPerSolid, 1.0f);
}

TEST(LiquidChem, SceneKeysAreValidatedWithTheirPath) {
    auto parse = [](const std::string& extra, const std::string& material) {
        const std::string text = R"({"format": 1, )" + extra +
                                 R"("solids": [{"shape": {"type": "box", "half_extents": [0.1, 0.1, 0.1]},
                                 "resolution": 32, "material": {)" + material + "}}]}";
        SceneDef def;
        return parseSceneText(text, "test.json", "", "test", SceneLoadOptions{}, &def);
    };
    EXPECT_EQ(parse("", R"("acid_per_mol": 1, "gas_per_mol": 1, "molar_mass": 0.084, "reaction_heat": -1.2e4)"), "");
    const std::string e1 = parse("", R"("acid_per_mol": 0)");
    EXPECT_NE(e1.find("solids[0].material.acid_per_mol"), std::string::npos) << e1;
    const std::string e2 = parse("", R"("gas_per_mol": -1)");
    EXPECT_NE(e2.find("solids[0].material.gas_per_mol"), std::string::npos) << e2;
    const std::string e3 = parse(R"("chemistry": {"acid_mode": "bath"}, )", "");
    EXPECT_NE(e3.find("chemistry.acid_mode"), std::string::npos) << e3;
    const std::string e4 = parse(R"("chemistry": {"liquid_heat_capacity": 0}, )", "");
    EXPECT_NE(e4.find("chemistry.liquid_heat_capacity"), std::string::npos) << e4;
    EXPECT_EQ(parse(R"("chemistry": {"acid_mode": "liquid"}, )", ""), "");
}

}  // namespace
}  // namespace corrode

namespace corrode {
namespace {

// The tablet scene (paper figure 1), coarse: the baking-soda tablet sinks into the acid and
// dissolves; the CO2 made is one mol per mol of NaHCO3 reacted, and the solid's measured mass
// loss is the reacted mass.
TEST(LiquidChem, TheTabletDissolvesAndMakesGasInProportion) {
    SceneDef def;
    World w;
    ASSERT_EQ(buildBundledScene("tablet", &def, &w, {"solids[0].resolution=40", "fluid.resolution=24"}), "");
    ASSERT_TRUE(w.settings.acidInLiquid);
    const double mass0 = w.totals().solidMass;
    for (int i = 0; i < 60; ++i) w.step(def.timeStep);
    const WorldTotals t = w.totals();
    double gas = 0.0, solid = 0.0, acid = 0.0;
    for (const Body& b : w.bodies()) {
        gas += b.ledger.total.gasProduced;
        solid += b.ledger.total.metalRemoved;
        acid += b.ledger.total.acidConsumed;
    }
    const double lost = mass0 - t.solidMass - t.dissolvedMass;
    std::printf("tablet after 1 s: %.2f %% of %.4f kg dissolved; NaHCO3 reacted %.5f mol, CO2 %.5f mol, HCl %.5f "
                "mol; measured mass loss %.5f kg vs reacted %.5f kg; ledger error %.2e mol\n",
                100.0 * (mass0 - t.solidMass) / mass0, mass0, solid, gas, acid, lost, t.metalRemoved,
                t.acidLedgerError);
    EXPECT_GT(mass0 - t.solidMass, 0.03 * mass0);
    EXPECT_NEAR(gas, solid, 1e-9 * solid);   // gas_per_mol 1
    // The gas is on the film cells at the surface (the gas grid, venting at gas_vent_rate),
    // where the bubbles take it.
    double onFilm = 0.0;
    for (const Body& b : w.bodies()) onFilm += computeMoles(b.chem.gas);
    std::printf("tablet: CO2 on the film now %.5f mol (of %.5f made)\n", onFilm, gas);
    EXPECT_GT(onFilm, 0.0);
    EXPECT_LT(onFilm, gas);
    EXPECT_NEAR(acid, solid, 1e-9 * solid);  // acid_per_mol 1
    EXPECT_NEAR(lost, t.metalRemoved, 0.05 * t.metalRemoved);
    EXPECT_LT(std::abs(t.acidLedgerError), 1e-3 * (t.acidLiquidInitial + t.acidPoured + t.acidFired));
}

}  // namespace
}  // namespace corrode

#include <filesystem>

#include "scene/checkpoint.h"

namespace corrode {
namespace {

// A checkpoint of the tablet (acid in the liquid) resumes bit for bit: the material's reaction,
// the liquid's acid and temperature and its ledger come back.
TEST(LiquidChem, ACheckpointOfTheTabletResumesBitForBit) {
    SceneDef def;
    World straight, first;
    const std::vector<std::string> coarse = {"solids[0].resolution=32", "fluid.resolution=20"};
    ASSERT_EQ(buildBundledScene("tablet", &def, &straight, coarse), "");
    ASSERT_EQ(buildBundledScene("tablet", &def, &first, coarse), "");
    for (int s = 0; s < 40; ++s) {
        straight.step(def.timeStep);
        first.step(def.timeStep);
    }
    CheckpointMeta meta;
    meta.sceneName = def.name;
    meta.sceneJson = def.resolvedJson;
    const std::string path = (std::filesystem::path(::testing::TempDir()) / "tablet.ckpt").string();
    ASSERT_EQ(writeCheckpoint(path, meta, first), "");
    std::vector<Body> bodies;
    World::State state;
    CheckpointMeta back;
    ASSERT_EQ(readCheckpoint(path, &back, &bodies, &state), "");
    World resumed;
    applySceneSettings(def, &resumed);
    ASSERT_EQ(restoreCheckpoint(std::move(bodies), std::move(state), &resumed,
                                [&](World* w) { return applySceneFluid(def, w); }),
              "");
    ASSERT_EQ(resumed.bodies()[0].material.acidPerSolid, 1.0f);
    for (int s = 0; s < 20; ++s) {
        straight.step(def.timeStep);
        resumed.step(def.timeStep);
    }
    const WorldTotals a = straight.totals(), b = resumed.totals();
    std::printf("resumed tablet: acid in the liquid %.9f vs %.9f mol, consumed %.9f vs %.9f mol\n", a.acidInLiquid,
                b.acidInLiquid, a.acidConsumed, b.acidConsumed);
    EXPECT_EQ(straight.bodies()[0].levelSet.phi.data(), resumed.bodies()[0].levelSet.phi.data());
    EXPECT_EQ(straight.fluid().state.acid.data(), resumed.fluid().state.acid.data());
    EXPECT_EQ(straight.fluid().state.temperature.data(), resumed.fluid().state.temperature.data());
    EXPECT_EQ(a.acidInLiquid, b.acidInLiquid);
    EXPECT_EQ(a.acidConsumed, b.acidConsumed);
    EXPECT_EQ(a.acidLedgerError, b.acidLedgerError);
    EXPECT_EQ(a.acidLiquidInitial, b.acidLiquidInitial);
}

}  // namespace
}  // namespace corrode

#include "core/parallel.h"

namespace corrode {
namespace {

TEST(LiquidChem, OneAndTwoThreadsGiveTheSameTablet) {
    const int saved = threadCount();
    auto run = [](int threads, std::vector<float>* phi, std::vector<float>* acid, double* consumed) {
        setThreadCount(threads);
        SceneDef def;
        World w;
        ASSERT_EQ(buildBundledScene("tablet", &def, &w, {"solids[0].resolution=32", "fluid.resolution=20"}), "");
        for (int s = 0; s < 40; ++s) w.step(def.timeStep);
        *phi = w.bodies()[0].levelSet.phi.data();
        *acid = w.fluid().state.acid.data();
        *consumed = w.totals().acidConsumed;
    };
    std::vector<float> p1, p2, a1, a2;
    double c1 = 0.0, c2 = 0.0;
    run(1, &p1, &a1, &c1);
    run(2, &p2, &a2, &c2);
    setThreadCount(saved);
    std::printf("threads: acid consumed %.9f (1) vs %.9f (2) mol\n", c1, c2);
    EXPECT_GT(c1, 0.0);
    EXPECT_EQ(c1, c2);
    EXPECT_TRUE(p1 == p2);
    EXPECT_TRUE(a1 == a2);
}

}  // namespace
}  // namespace corrode
