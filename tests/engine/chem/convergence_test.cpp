// Converged corrosion rates (issue 23, docs/corrosion-model.md): the metal a bath removes, and
// the metal a shot's acid removes over time, do not depend on the cell size or the time step.
//
// The solid is a static magnesium sphere of radius R = 0.1 m, centred on a grid corner so that
// the grid holds one octant of it (the rate per octant is an eighth of the sphere's; the cells
// cover exactly the octant, so no symmetry factor is approximated). "Resolution N" is the full
// sphere's grid: N cells across 0.25 m, h = 0.25 / N; the octant grid has N / 2 cells per side.
// Every case runs the full corrosion step (corrodeSolid: chemistry, speed extension, advection,
// redistancing, acid carry), so the sphere shrinks while it is eaten.
//
// Print the tables: corrode_engine_tests --gtest_filter='ChemConvergence.*'

#include "chem/acid_sources.h"
#include "chem/corrosion.h"

#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <vector>

#include "chem_test_util.h"
#include "quick_tests.h"

namespace corrode {
namespace {

using namespace chemtest;

constexpr float kRadius = 0.1f;  // m
constexpr float kSpan = 0.25f;   // m, the full sphere's grid

struct OctantSphere {
    LevelSet ls;
    ScalarGrid density;
    ChemGrids chem;
    ChemLedger ledger;
    CorrosionScratch scratch;
};

void makeOctant(int resolution, const Material& mat, const ChemistrySettings& set, OctantSphere* s) {
    const float h = kSpan / float(resolution);
    const int n = resolution / 2 + 2;  // the octant and a margin beyond the sphere
    s->ls = makeLevelSet(cube(n, h), [](const Vec3& p) { return glm::length(p) - kRadius; });
    s->density.reset(s->ls.shape(), mat.density);
    resetChemGrids(s->ls.shape(), set, false, &s->chem);
}

// Moles of metal in the octant between radius r0 and r1 < r0.
double shellMoles(const Material& mat, double r0, double r1) {
    return double(mat.density) / mat.molarMass * (4.0 / 3.0) * kPi * (r0 * r0 * r0 - r1 * r1 * r1) / 8.0;
}

struct BathRun {
    double metal = 0.0;     // mol Mg reacted (ledger)
    double geometry = 0.0;  // kg the grids lost (ledger)
};

// A stirred bath covering everything, `seconds` long at `dt`.
BathRun runBath(int resolution, float dt, double seconds, const Material& mat, const ChemistrySettings& set,
                const AcidBath& bath) {
    OctantSphere s;
    makeOctant(resolution, mat, set, &s);
    const int steps = int(std::lround(seconds / dt));
    for (int i = 0; i < steps; ++i) {
        holdBath(bath, Transform{}, s.ls, set.filmThickness, &s.chem, &s.ledger);
        corrodeSolid(mat, set, AdvectSettings{}, s.density, dt, &s.ls, &s.chem, &s.scratch, &s.ledger, nullptr);
    }
    return {s.ledger.total.metalRemoved, s.ledger.total.geometryMassRemoved};
}

Material bathMetal() {
    Material m;
    m.arrheniusA = 2.0e4f;  // k = 21.6 /s at 293 K: the bath eats ~3 mm/s (the case)
    m.reactionHeat = 0.0f;
    return m;
}

AcidBath stirredBath(const ChemistrySettings& set) {
    AcidBath b;
    b.level = 1.0f;  // above everything
    b.concentration = 1000.0f;
    b.temperature = set.ambientTemperature;  // 293.15 K
    b.stirred = true;
    return b;
}

// The analytic answer: the surface recedes at v = k [HCl] delta M / rho, so in t seconds the
// octant loses the shell between R and R - v t.
double bathAnalytic(const Material& mat, const ChemistrySettings& set, const AcidBath& bath, double t) {
    const double k = mat.arrheniusA * std::exp(-double(mat.arrheniusB) / bath.temperature);
    const double v = k * bath.concentration * set.filmThickness * mat.molarMass / mat.density;
    return shellMoles(mat, kRadius, kRadius - v * t);
}

TEST(ChemConvergence, BathMetalRemovedIndependentOfResolution) {
    const Material mat = bathMetal();
    const ChemistrySettings set;
    const AcidBath bath = stirredBath(set);
    const double seconds = 2.0;
    const double expected = bathAnalytic(mat, set, bath, seconds);
    std::printf("bath, 2 s, dt 1/60 s: metal removed (mol) by resolution, analytic %.4f\n", expected);
    std::printf("  %-5s %-9s %-12s %-9s %-12s\n", "res", "h (mm)", "metal (mol)", "/ analyt", "grid kg/ledg");
    std::vector<double> got;
    const std::vector<int> resolutions = quickTestsSkipping("resolution 256")
                                             ? std::vector<int>{64, 128}
                                             : std::vector<int>{64, 128, 256};
    for (int res : resolutions) {
        const BathRun r = runBath(res, 1.0f / 60.0f, seconds, mat, set, bath);
        got.push_back(r.metal);
        std::printf("  %-5d %-9.3f %-12.4f %-9.4f %-12.4f\n", res, 1e3 * kSpan / res, r.metal, r.metal / expected,
                    r.geometry / (r.metal * mat.molarMass));
        // The metal reacted is the analytic amount within 5 %, and the grids lost it.
        EXPECT_NEAR(r.metal, expected, 0.05 * expected) << "resolution " << res;
        EXPECT_NEAR(r.geometry, r.metal * mat.molarMass, 0.02 * r.metal * mat.molarMass) << "resolution " << res;
    }
    for (size_t i = 1; i < got.size(); ++i) EXPECT_NEAR(got[i], got[0], 0.05 * got[0]) << "resolution index " << i;
}

// The bath's reaction (per brick in parallel, heat deposited serially) gives bitwise the same
// result on 1 and 2 threads.
TEST(ChemConvergence, BathIdenticalOnOneAndTwoThreads) {
    ThreadGuard guard;
    Material mat = bathMetal();
    mat.reactionHeat = 4.6e5f;  // the heat's serial deposit too
    ChemistrySettings set;
    AcidBath bath = stirredBath(set);
    bath.stirred = false;
    bath.level = 0.05f;  // a waterline across the octant
    double metal[2];
    for (int threads : {1, 2}) {
        setThreadCount(threads);
        metal[threads - 1] = runBath(48, 1.0f / 60.0f, 0.5, mat, set, bath).metal;
    }
    EXPECT_GT(metal[0], 0.0);
    EXPECT_EQ(metal[0], metal[1]);
}

TEST(ChemConvergence, BathMetalRemovedIndependentOfTimeStep) {
    const Material mat = bathMetal();
    const ChemistrySettings set;
    const AcidBath bath = stirredBath(set);
    const double seconds = 2.0;
    const double expected = bathAnalytic(mat, set, bath, seconds);
    std::printf("bath, 2 s, resolution 64: metal removed (mol) by time step, analytic %.4f\n", expected);
    std::printf("  %-7s %-12s %-9s\n", "dt", "metal (mol)", "/ analyt");
    std::vector<double> got;
    const bool quick = quickTestsSkipping("the 1/240 s step");
    for (int rate : {60, 120, 240}) {
        if (quick && rate == 240) continue;
        const BathRun r = runBath(64, 1.0f / float(rate), seconds, mat, set, bath);
        got.push_back(r.metal);
        std::printf("  1/%-5d %-12.4f %-9.4f\n", rate, r.metal, r.metal / expected);
        EXPECT_NEAR(r.metal, expected, 0.05 * expected) << "dt 1/" << rate;
    }
    for (size_t i = 1; i < got.size(); ++i) EXPECT_NEAR(got[i], got[0], 0.05 * got[0]) << "dt index " << i;
}

// A shot: `moles` of acid on a patch of radius 3 cm around the octant's diagonal point; no bath.
// Returns the metal reacted (mol) at each of `times`.
std::vector<double> runShot(int resolution, float dt, const std::vector<double>& times, const Material& mat,
                            const ChemistrySettings& set, double moles, double* hottest = nullptr) {
    OctantSphere s;
    makeOctant(resolution, mat, set, &s);
    const Vec3 hit = Vec3(kRadius / std::sqrt(3.0f));
    const double landed = depositAcid(hit, 0.03f, moles, s.ls, &s.chem, &s.ledger);
    EXPECT_NEAR(landed, moles, 1e-5 * moles);
    std::vector<double> out;
    int step = 0;
    for (double t : times) {
        const int until = int(std::lround(t / dt));
        for (; step < until; ++step) {
            corrodeSolid(mat, set, AdvectSettings{}, s.density, dt, &s.ls, &s.chem, &s.scratch, &s.ledger, nullptr);
            if (hottest)
                for (float temp : s.chem.temperature.data()) *hottest = std::max(*hottest, double(temp));
        }
        out.push_back(s.ledger.total.metalRemoved);
    }
    return out;
}

// firstTime: the first column of `times` that is asserted across cases.
void shotTable(const Material& mat, const char* label, bool assertAnalytic, size_t firstTime = 0,
               double moles = 1.0, const std::vector<double>& times = {0.25, 0.5, 1.0, 2.0}) {
    const ChemistrySettings set;
    const double k = mat.arrheniusA * std::exp(-double(mat.arrheniusB) / set.ambientTemperature);
    std::printf("shot of %.2f mol (%s): metal removed (mol) at t\n", moles, label);
    std::printf("  %-16s", "case");
    for (double t : times) std::printf(" t=%-7.2f", t);
    std::printf("\n  %-16s", "analytic (293K)");
    std::vector<double> analytic;
    for (double t : times) {
        analytic.push_back(0.5 * moles * (1.0 - std::exp(-2.0 * k * t)));
        std::printf(moles < 0.5 ? " %-9.5f" : " %-9.4f", analytic.back());
    }
    std::printf("\n");
    struct Case {
        int res;
        int rate;
    };
    std::vector<std::vector<double>> rows;
    std::vector<Case> cases{Case{64, 60}, Case{128, 60}, Case{256, 60}, Case{64, 120}, Case{64, 240}, Case{128, 240}};
    if (quickTestsSkipping("the cases at resolution 256 and at 128 with dt 1/240")) {
        cases.pop_back();  // 128, 1/240
        cases.erase(cases.begin() + 2);  // 256, 1/60
    }
    for (const Case c : cases) {
        double hottest = 0.0;
        rows.push_back(runShot(c.res, 1.0f / float(c.rate), times, mat, set, moles, &hottest));
        std::printf("  res %-3d dt 1/%-3d", c.res, c.rate);
        for (double m : rows.back()) std::printf(moles < 0.5 ? " %-9.5f" : " %-9.4f", m);
        std::printf("  hottest %.1f K\n", hottest);
    }
    std::printf("  %-16s", "spread max/min");
    for (size_t i = 0; i < times.size(); ++i) {
        double lo = rows[0][i], hi = rows[0][i];
        for (const auto& row : rows) lo = std::min(lo, row[i]), hi = std::max(hi, row[i]);
        std::printf(" %-9.4f", hi / lo);
    }
    std::printf("   (asserted: every case within 5%% of the first from t=%.2f)\n", times[firstTime]);
    for (size_t r = 0; r < rows.size(); ++r)
        for (size_t i = firstTime; i < times.size(); ++i) {
            EXPECT_NEAR(rows[r][i], rows[0][i], 0.05 * rows[0][i]) << label << " case " << r << " t " << times[i];
            if (assertAnalytic) {
                EXPECT_NEAR(rows[r][i], analytic[i], 0.05 * analytic[i]) << label << " case " << r << " t " << times[i];
            }
        }
}

TEST(ChemConvergence, ShotMetalRemovedIndependentOfResolutionAndTimeStep) {
    Material mat;  // A = 1000: the acid lasts ~1 s at 293 K
    mat.reactionHeat = 0.0f;
    shotTable(mat, "reaction heat 0, 293 K", true);
}

TEST(ChemConvergence, ShotWithReactionHeatAgreesAcrossGrids) {
    // With the default reaction heat the film heats up within a few steps and the acid is spent
    // faster than at 293 K (the analytic column does not apply). The heat goes into the film's
    // heat capacity per unit area (C x heat_film_thickness), diffuses along the film and leaves it
    // per unit area (docs/corrosion-model.md, "Heat"), so the film temperature, and the Arrhenius
    // rate it feeds back, agree at every grid and step: within 5 % at every time (asserted).
    // (The old model, heat into each cell's h^3 and diffused over the band, spread 0.36-0.44 mol
    // at 0.25 s.)
    const Material mat;
    shotTable(mat, "default reaction heat", false, 0);
}

TEST(ChemConvergence, ShotThatWarmsTheFilmWithoutBoilingAgreesAcrossGrids) {
    // A weak shot (0.05 mol) with a third of Mg's reaction heat: the film warms by tens of K
    // and (but for single cells) stays below max_temperature, so the rate follows the film
    // temperature the whole time: the heat capacity per area, the diffusion along the film and
    // the loss per area decide it, not the clamp. Within 5 % at every time (asserted).
    Material mat;
    mat.reactionHeat = 1.5e5f;
    shotTable(mat, "a third of the reaction heat, mostly below boiling", false, 0, 0.05, {0.25, 0.5, 1.0});
}

}  // namespace
}  // namespace corrode
