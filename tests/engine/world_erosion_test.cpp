// Erosion and sedimentation in the World (paper 5.1-5.2): a sandbar under a collapsing water
// column wears away, its mass goes into the liquid's sediment, settles, and part deposits on a
// floor that accepts deposits; the sediment ledger closes, and the solids' measured masses agree
// with it.
#include <gtest/gtest.h>

#include <cmath>
#include <cstdio>

#include "core/parallel.h"
#include "world.h"

namespace corrode {
namespace {

struct Tank {
    World world;
    BodyId bar = -1, floor = -1;
    double barMass0 = 0, floorMass0 = 0;
};

void buildTank(Tank* t, bool closed) {
    World& w = t->world;
    w.settings.rigid.ground = false;
    BodyDef bar;
    bar.name = "bar";
    bar.shape = box(Vec3(0.05f, 0.05f, 0.12f));
    bar.pose.translation = Vec3(0.55f, 0.1f, 0.15f);
    bar.resolution = 32;
    bar.density.base = 1600.0f;
    bar.material.arrheniusA = 0.0f;
    bar.erodible = true;
    bar.erosion.k = 0.002f;
    bar.erosion.criticalShearStress = 0.5f;
    ASSERT_EQ(w.addBody(bar, &t->bar), "");
    BodyDef floor;
    floor.name = "floor";
    floor.shape = box(Vec3(0.4f, 0.025f, 0.15f));
    floor.pose.translation = Vec3(0.4f, 0.025f, 0.15f);
    floor.resolution = 48;
    floor.density.base = 1600.0f;
    floor.material.arrheniusA = 0.0f;
    floor.acceptsDeposits = true;
    floor.depositDensity = 1600.0f;
    ASSERT_EQ(w.addBody(floor, &t->floor), "");
    FluidConfig c;
    c.resolution = Vec3i(32, 16, 12);
    c.spacing = 0.8f / 32.0f;
    FluidSettings s;
    s.faces[3].kind = FluidBoundary::Kind::Open;  // air above
    if (!closed) s.faces[1].kind = FluidBoundary::Kind::Open;
    w.settings.sediment.particleRadius = 2e-4f;  // settles ~8 cm/s: visible within the test
    std::vector<Sdf> liquid;
    Sdf column = box(Vec3(0.12f, 0.15f, 0.15f));
    liquid.push_back(translate(column, Vec3(0.12f, 0.2f, 0.15f)));
    ASSERT_EQ(w.configureFluid(c, s, liquid, true), "");
    t->barMass0 = w.findBody(t->bar)->mass.mass;
    t->floorMass0 = w.findBody(t->floor)->mass.mass;
}

TEST(WorldErosion, ADamBreakWearsABarAwayAndTheSedimentLedgerCloses) {
    Tank t;
    buildTank(&t, true);
    World& w = t.world;
    bool untracked = false;
    for (int i = 0; i < 90; ++i) {
        w.step(1.0f / 60.0f);
        untracked |= w.flags().erosionUntracked;
    }
    EXPECT_FALSE(untracked);
    const WorldTotals tot = w.totals();
    const double barLoss = t.barMass0 - w.findBody(t.bar)->mass.mass;
    const double floorGain = w.findBody(t.floor)->mass.mass - t.floorMass0;
    const double residual = tot.sedimentInitial + tot.erodedMass - tot.suspendedMass - tot.depositedMass - tot.outflowMass;
    std::printf("eroded %.6g kg (bar lost %.6g), suspended %.6g, deposited %.6g (floor gained %.6g), out %.3g, "
                "residual %.3g kg, corrected %.3g kg\n",
                tot.erodedMass, barLoss, tot.suspendedMass, tot.depositedMass, floorGain, tot.outflowMass, residual,
                w.fluid().sediment.corrected);
    EXPECT_GT(tot.erodedMass, 1e-3) << "the wave should erode the bar";
    EXPECT_GT(tot.depositedMass, 0.0) << "some sediment should settle on the floor";
    EXPECT_LT(std::abs(tot.outflowMass), 1e-3 * tot.erodedMass) << "only splashes leave through the open top";
    {
        const Body& b = *w.findBody(t.bar);
        const MassProperties direct = computeMassProperties(b.levelSet, b.density, w.settings.volumeMethod);
        std::printf("bar mass: world %.9g, direct %.9g, start %.9g\n", b.mass.mass, direct.mass, t.barMass0);
    }
    // The ledger closes to float rounding of the sediment field (1e-6 of what moved).
    EXPECT_LT(std::abs(residual), 1e-5 * tot.erodedMass + 1e-9);
    // Each solid's measured mass (eqs 3-5 on its grids) moved by what the ledger booked. Pieces
    // that broke off the bar would carry mass away: none here (checked).
    ASSERT_EQ(w.bodies().size(), 2u);
    EXPECT_NEAR(barLoss, tot.erodedMass - 0.0, 1e-4 * tot.erodedMass + 1e-7);
    EXPECT_NEAR(floorGain, tot.depositedMass, 1e-4 * tot.erodedMass + 1e-7);
}

TEST(WorldErosion, NothingErodesWithTheFluidOffAndResultsMatchForOneAndTwoThreads) {
    Tank off;
    buildTank(&off, true);
    off.world.setFluidEnabled(false);
    const std::vector<float> phi0 = off.world.findBody(off.bar)->levelSet.phi.data();
    for (int i = 0; i < 10; ++i) off.world.step(1.0f / 60.0f);
    EXPECT_TRUE(off.world.findBody(off.bar)->levelSet.phi.data() == phi0) << "no liquid, no erosion";

    const int threads = threadCount();
    double eroded[2];
    std::vector<float> phi[2];
    for (int n = 1; n <= 2; ++n) {
        setThreadCount(n);
        Tank t;
        buildTank(&t, false);
        for (int i = 0; i < 30; ++i) t.world.step(1.0f / 60.0f);
        eroded[n - 1] = t.world.totals().erodedMass;
        phi[n - 1] = t.world.findBody(t.bar)->levelSet.phi.data();
    }
    setThreadCount(threads);
    EXPECT_EQ(eroded[0], eroded[1]);
    EXPECT_TRUE(phi[0] == phi[1]) << "1 and 2 threads differ";
    EXPECT_GT(eroded[0], 0.0);
}

}  // namespace
}  // namespace corrode
