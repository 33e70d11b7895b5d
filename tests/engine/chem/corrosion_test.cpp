// The full corrosion step (chemistry -> extendSpeed -> advectNormal -> reinitialize -> carry):
// mass ledger against the grids, corrosion only where acid is, temperature and density effects,
// pitting, and thread determinism.

#include "chem/corrosion.h"

#include <gtest/gtest.h>

#include <cmath>
#include <cstdio>

#include "body/measures.h"
#include "levelset/diagnostics.h"
#include "chem_test_util.h"

namespace corrode {
namespace {

using namespace chemtest;

constexpr float kDt = 1.0f / 60.0f;

struct Solid {
    LevelSet ls;
    ScalarGrid density;
    ChemGrids chem;
    ChemLedger ledger;
    CorrosionScratch scratch;
    double deposited = 0.0;
};

// Two runs that must be the same bit for bit: the level set, the chemistry's grids, the metal
// removed and the mass debt.
void expectSameRun(const Solid& a, const Solid& b) {
    EXPECT_TRUE(bitwiseEqual(a.ls.phi, b.ls.phi));
    EXPECT_TRUE(bitwiseEqual(a.chem.acid, b.chem.acid));
    EXPECT_TRUE(bitwiseEqual(a.chem.temperature, b.chem.temperature));
    EXPECT_TRUE(bitwiseEqual(a.chem.gas, b.chem.gas));
    EXPECT_EQ(a.ledger.total.metalRemoved, b.ledger.total.metalRemoved);
    EXPECT_EQ(a.ledger.massDebt, b.ledger.massDebt);
}

Solid sphereSolid(int n, float h, float radius, const Material& mat, const ChemistrySettings& set) {
    Solid s;
    s.ls = makeSphere(n, h, radius);
    s.density.reset(s.ls.shape(), mat.density);
    resetChemGrids(s.ls.shape(), set, true, &s.chem);
    return s;
}

CorrosionStepResult step(const Material& mat, const ChemistrySettings& set, Solid* s,
                         StepProfile* prof = nullptr) {
    return corrodeSolid(mat, set, AdvectSettings{}, s->density, kDt, &s->ls, &s->chem, &s->scratch,
                        &s->ledger, prof);
}

// Acid consumed = 2 x metal removed, with metal removed measured from the grids (density x
// sub-cell occupancy), within 2 %; acid (grids + consumed) conserved to 1e-6.
TEST(LedgerCorrosion, MeasuredMassMatchesAcidConsumed) {
    // (mass correction, redistance cadence in cells): the default; the first-order estimate
    // alone; and redistancing every step, whose drift the correction must absorb.
    const std::pair<bool, float> configs[] = {{true, 0.5f}, {false, 0.5f}, {true, 0.0f}};
    for (const auto& [correction, redistance] : configs) {
        const int n = 40;
        const float h = 0.01f;
        Material mat;
        ChemistrySettings set;
        set.massCorrection = correction;
        set.redistanceCells = redistance;
        Solid s = sphereSolid(n, h, 12.4f * h, mat, set);
        const Vec3 c(0.5f * n * h);
        // Three hits, one of them strong enough to dig a few cells.
        s.deposited += depositAcid(c + Vec3(12.4f * h, 0, 0), 4.0f * h, 1.5, s.ls, &s.chem, &s.ledger);
        s.deposited += depositAcid(c + Vec3(0, 12.4f * h, 0), 3.0f * h, 0.5, s.ls, &s.chem, &s.ledger);
        s.deposited += depositAcid(c - glm::normalize(Vec3(1, 1, 1)) * (12.4f * h), 5.0f * h, 0.8,
                                   s.ls, &s.chem, &s.ledger);
        auto mass = [&] {
            return computeMassProperties(s.ls, s.density, VolumeMethod::SubCell).mass;
        };
        const double mass0 = mass();
        int moved = 0, redistanced = 0;
        for (int i = 0; i < 40; ++i) {
            const CorrosionStepResult r = step(mat, set, &s);
            moved += r.moved;
            redistanced += r.redistanced;
        }
        // Redistancing every step shrinks the whole sphere a little each time (reinitialize()
        // moves curved crossings by ~1e-4 cell); the correction then holds the acid sites back
        // until the reaction has caught up, so not every step moves.
        if (redistance > 0.0f) {
            EXPECT_EQ(moved, 40);
        }
        const double mass1 = mass();
        const double measuredMol = (mass0 - mass1) / mat.molarMass;
        const double ledgerMol = s.ledger.total.metalRemoved;
        const double rel = std::abs(measuredMol - ledgerMol) / ledgerMol;
        std::printf("[ledger] correction %d, redistance %.1f: metal removed ledger %.5f mol, grids %.5f mol, "
                    "relative difference %.2e, debt %.3g kg, %d redistancings\n",
                    int(correction), redistance, ledgerMol, measuredMol, rel, s.ledger.massDebt,
                    redistanced);
        // The corroded volume is real: several cells' worth.
        EXPECT_GT(ledgerMol * mat.molarMass / mat.density, 10.0 * h * h * h);
        // Eq 12: acid consumed = 2 x metal removed, the metal measured on the grids. 2 % is the
        // brief's bound; with the correction the residual is about one step's error (observed
        // 0.000 %, and 1.2 % when redistancing every step); without it 0.02-0.09 %.
        // The default (correction on, redistancing every half cell) agrees to ~2e-6 (observed
        // 2.4e-6: the debt still outstanding after the last step); the first-order estimate
        // alone misses by ~1e-3, so a disabled correction fails the first bound; redistancing
        // every step drifts ~1.2 %.
        if (correction && redistance > 0.0f) {
            EXPECT_LT(rel, 1e-5);
            // What the grids lost is what reacted less what is still owed, to float rounding.
            const double owed = (ledgerMol * mat.molarMass - s.ledger.massDebt) - (mass0 - mass1);
            std::printf("[ledger] reacted - debt - measured: %.3e kg of %.4f kg\n", owed, mass0 - mass1);
            EXPECT_LT(std::abs(owed), 1e-9 * (mass0 - mass1));
        }
        else if (correction) EXPECT_LT(rel, 0.02);
        else {
            EXPECT_LT(rel, 0.10);  // first-order estimate alone
            EXPECT_GT(rel, 1e-4) << "the correction should matter in this test";
        }
        EXPECT_NEAR(s.ledger.total.acidConsumed, 2.0 * measuredMol,
                    (correction ? 0.02 : 0.10) * s.ledger.total.acidConsumed);
        // The ledger's own record of the measured change is the full-grid difference (1e-6:
        // float occupancy weights summed in a different order).
        EXPECT_NEAR(s.ledger.total.geometryMassRemoved, mass0 - mass1, 1e-4 * (mass0 - mass1));
        // Acid: what is on the grids plus what reacted is what was deposited.
        const double left = computeMoles(s.chem.acid);
        EXPECT_NEAR(left + s.ledger.total.acidConsumed, s.deposited, 1e-6 * s.deposited);
        // And it is all in the new film.
        EXPECT_EQ(checkChemistry(s.chem, s.ls), "");
    }
}

TEST(ChemCorrosion, NoAcidNoChange) {
    const int n = 32;
    const float h = 0.01f;
    Material mat;
    ChemistrySettings set;
    Solid s = sphereSolid(n, h, 9.3f * h, mat, set);
    // Heat but no acid: temperature evolves, the surface does not.
    s.chem.temperature.at(n / 2 + 9, n / 2, n / 2) = 350.0f;
    const ScalarGrid phi0 = s.ls.phi;
    for (int i = 0; i < 10; ++i) {
        const CorrosionStepResult r = step(mat, set, &s);
        EXPECT_FALSE(r.moved);
    }
    EXPECT_TRUE(bitwiseEqual(phi0, s.ls.phi));
    EXPECT_EQ(s.ledger.total.metalRemoved, 0.0);
}

// Acid on one side only: the other side does not move at all.
TEST(ChemCorrosion, OnlyWhereAcidIs) {
    const int n = 40;
    const float h = 0.01f;
    Material mat;
    ChemistrySettings set;
    set.acidDiffusion = 0.0f;
    Solid s = sphereSolid(n, h, 12.4f * h, mat, set);
    const Vec3 c(0.5f * n * h);
    depositAcid(c + Vec3(12.4f * h, 0, 0), 3.0f * h, 2.0, s.ls, &s.chem, &s.ledger);
    const ScalarGrid phi0 = s.ls.phi;
    for (int i = 0; i < 20; ++i) step(mat, set, &s);
    // The -x half (4 cells and more away from the hit's reach) keeps its zero crossing: phi
    // changes there only by redistancing, far below a cell (1e-3 h).
    float maxNear = 0.0f, maxFar = 0.0f;
    for (int k = 0; k < n; ++k)
        for (int j = 0; j < n; ++j)
            for (int i = 0; i < n; ++i) {
                if (std::abs(phi0.at(i, j, k)) > h) continue;
                const float d = std::abs(s.ls.phi.at(i, j, k) - phi0.at(i, j, k));
                if (s.ls.shape().cellCenter(i, j, k).x < c.x) maxFar = std::max(maxFar, d);
                else maxNear = std::max(maxNear, d);
            }
    EXPECT_GT(maxNear, 0.5f * h);
    EXPECT_LT(maxFar, 0.05f * h);
}

// Metal volume removed per half of a slab: hot half (fixed 360 K) vs cold half (293 K).
TEST(ArrheniusCorrosion, HotSpotCorrodesFaster) {
    const int n = 32;
    const float h = 0.01f;
    Material mat;
    mat.reactionHeat = 0.0f;  // temperatures stay as set
    ChemistrySettings set;
    set.acidDiffusion = 0.0f;
    set.heatDiffusion = 0.0f;
    set.heatLossRate = 0.0f;
    Solid s;
    s.ls = makeSlab(n, h, 16.3f * h);
    s.density.reset(s.ls.shape(), mat.density);
    resetChemGrids(s.ls.shape(), set, false, &s.chem);
    fillFilm(s.ls, 60000.0f, &s.chem.acid);
    const float mid = 0.5f * n * h;
    for (int k = 0; k < n; ++k)
        for (int j = 0; j < n; ++j)
            for (int i = 0; i < n; ++i)
                s.chem.temperature.at(i, j, k) = s.ls.shape().cellCenter(i, j, k).x > mid ? 360.0f
                                                                                         : 293.15f;
    const LevelSet before = s.ls;
    // Each half is measured 4 cells away from the seam: at the seam the hot half's faster
    // recession bares a step whose film takes some of the hot acid to the cold side.
    auto half = [&](int i, int j, int k) {
        const float x = s.ls.shape().cellCenter(i, j, k).x;
        return std::abs(x - mid) < 4.0f * h ? -1 : int(x > mid);
    };
    double acid0[2] = {0.0, 0.0};  // mol on the cold and hot halves' films at the start
    for (int k = 0; k < n; ++k)
        for (int j = 0; j < n; ++j)
            for (int i = 0; i < n; ++i)
                if (half(i, j, k) >= 0) acid0[half(i, j, k)] += s.chem.acid.at(i, j, k) * h * h * h;
    const int steps = 20;
    for (int i = 0; i < steps; ++i) step(mat, set, &s);
    double hot = 0.0, cold = 0.0;
    for (int k = 0; k < n; ++k)
        for (int j = 0; j < n; ++j)
            for (int i = 0; i < n; ++i) {
                const double dw = subCellOccupancy(before.phi.at(i, j, k), h) -
                                  subCellOccupancy(s.ls.phi.at(i, j, k), h);
                if (half(i, j, k) >= 0) (half(i, j, k) == 1 ? hot : cold) += dw;
            }
    // Closed form: no diffusion, no heat, the film's acid decays first order at 2k (eq 16,
    // k = A exp(-B/T), eq 14), so after t the metal removed is (acid0 / 2)(1 - exp(-2 k t)) mol
    // (eq 12: 2 HCl per Mg), in cells of volume M / (rho h^3) per mol. The k ratio (3.55) holds
    // only at the start; the hot film runs out first.
    const double t = steps * double(kDt);
    auto expectedCells = [&](int side, double temperature) {
        const double k = mat.arrheniusA * std::exp(-mat.arrheniusB / temperature);
        return acid0[side] / kAcidPerMetal * (1.0 - std::exp(-2.0 * k * t)) * mat.molarMass /
               (mat.density * double(h) * h * h);
    };
    const double coldExpected = expectedCells(0, 293.15), hotExpected = expectedCells(1, 360.0);
    std::printf("[hot spot] removed cells: hot %.2f (closed form %.2f), cold %.2f (%.2f); ratio %.3f "
                "(closed form %.3f; k ratio %.2f)\n",
                hot, hotExpected, cold, coldExpected, hot / cold, hotExpected / coldExpected,
                std::exp(-mat.arrheniusB / 360.0) / std::exp(-mat.arrheniusB / 293.15));
    EXPECT_GT(cold, 1.0);
    // Observed: hot 2.8 % under, cold 5.5 % over the closed form (ratio 1.94 against 2.10): the
    // film's acid is carried onto the receding surface a step late and the first-order mass
    // estimate's debt lags. A rate off by 10 % (or B ignored: ratio 1) fails.
    EXPECT_NEAR(hot, hotExpected, 0.08 * hotExpected);
    EXPECT_NEAR(cold, coldExpected, 0.08 * coldExpected);
    EXPECT_NEAR(hot / cold, hotExpected / coldExpected, 0.10 * hotExpected / coldExpected);
}

// Denser metal recedes slower for the same acid: a top layer twice as dense loses half the
// volume (and the same mass).
TEST(ChemCorrosion, DenserLayerCorrodesSlower) {
    const int n = 32;
    const float h = 0.01f;
    Material mat;
    ChemistrySettings set;
    set.acidDiffusion = 0.0f;  // the acid stays on the top face
    const float top = 16.3f * h;
    double volume[2], mass[2];
    for (int dense = 0; dense < 2; ++dense) {
        Solid s;
        s.ls = makeSlab(n, h, top);
        s.density.reset(s.ls.shape(), mat.density);
        for (int k = 0; k < n; ++k)
            for (int j = 0; j < n; ++j)
                for (int i = 0; i < n; ++i)
                    if (dense && s.ls.shape().cellCenter(i, j, k).y > top - 6.0f * h)
                        s.density.at(i, j, k) = 2.0f * mat.density;
        resetChemGrids(s.ls.shape(), set, false, &s.chem);
        fillFilm(s.ls, 60000.0f, &s.chem.acid);
        // Acid only on the top face, away from its edges: the dense layer is all it meets.
        for (int k = 0; k < n; ++k)
            for (int j = 0; j < n; ++j)
                for (int i = 0; i < n; ++i) {
                    const Vec3 p = s.ls.shape().cellCenter(i, j, k);
                    const bool onTop = p.y > top && i >= 8 && i < n - 8 && k >= 8 && k < n - 8;
                    if (!onTop) s.chem.acid.at(i, j, k) = 0.0f;
                }
        const double v0 = subCellVolume(s.ls), m0 = subCellMass(s.ls, s.density);
        for (int i = 0; i < 30; ++i) step(mat, set, &s);
        volume[dense] = v0 - subCellVolume(s.ls);
        mass[dense] = m0 - subCellMass(s.ls, s.density);
    }
    const double cellsRemoved = volume[0] / (double(h) * h * h);
    std::printf("[density] volume removed: light %.3g m^3 (%.1f cells), dense %.3g m^3, "
                "ratio %.3f; mass %.4g vs %.4g kg\n",
                volume[0], cellsRemoved, volume[1], volume[1] / volume[0], mass[0], mass[1]);
    EXPECT_GT(cellsRemoved, 100.0);  // ~1 cell deep over 16 x 16 cells
    // Same acid, same reaction: the same mass (2 %, the ledger bound), so half the volume.
    EXPECT_NEAR(mass[1], mass[0], 0.02 * mass[0]);
    EXPECT_NEAR(volume[1] / volume[0], 0.5, 0.05);
}

// Pitting (paper fig 6): with a large B and almost no heat diffusion, small temperature
// differences run away (hot spots react faster, release more heat, react faster still), so the
// surface temperature and the removal become much less uniform than with a small B tuned to the
// same rate at ambient.
TEST(PittingCorrosion, LargeBRunsAwayWhereHeatConcentrates) {
    const int n = 32;
    const float h = 0.01f;
    const float t0 = 293.15f;
    const float k0 = 0.5f;  // 1/s at ambient, both runs
    double tempStd[2], removalCv[2];
    for (int high = 0; high < 2; ++high) {
        Material mat;
        mat.reactionHeat = 4.6e4f;  // a tenth of Mg's, so the strong acid heats the film ~100 K
        mat.arrheniusB = high ? 6000.0f : 100.0f;
        mat.arrheniusA = k0 * std::exp(mat.arrheniusB / t0);
        ChemistrySettings set;
        set.heatDiffusion = 1e-6f;
        set.heatLossRate = 0.0f;
        set.maxTemperature = 1000.0f;
        set.acidDiffusion = 5e-4f;
        Solid s;
        s.ls = makeSlab(n, h, 16.3f * h);
        s.density.reset(s.ls.shape(), mat.density);
        resetChemGrids(s.ls.shape(), set, false, &s.chem);
        fillFilm(s.ls, 30000.0f, &s.chem.acid);
        // +-2 K of deterministic per-column noise.
        for (int k = 0; k < n; ++k)
            for (int i = 0; i < n; ++i) {
                const uint32_t hsh = (uint32_t(i) * 73856093u) ^ (uint32_t(k) * 19349663u);
                const float u = float((hsh * 2654435761u) >> 8) / float(1u << 24);  // [0, 1)
                for (int j = 0; j < n; ++j) s.chem.temperature.at(i, j, k) = t0 + 4.0f * (u - 0.5f);
            }
        const LevelSet before = s.ls;
        for (int i = 0; i < 40; ++i) step(mat, set, &s);
        // Per-column removal (cells) and film temperature over the interior columns.
        double sum = 0, sum2 = 0, tsum = 0, tsum2 = 0;
        int cols = 0, films = 0;
        for (int k = 6; k < n - 6; ++k)
            for (int i = 6; i < n - 6; ++i) {
                double removed = 0.0;
                for (int j = 0; j < n; ++j) {
                    removed += subCellOccupancy(before.phi.at(i, j, k), h) -
                               subCellOccupancy(s.ls.phi.at(i, j, k), h);
                    if (isAcidShell(s.ls.phi.at(i, j, k), h)) {
                        const double t = s.chem.temperature.at(i, j, k);
                        tsum += t;
                        tsum2 += t * t;
                        ++films;
                    }
                }
                sum += removed;
                sum2 += removed * removed;
                ++cols;
            }
        const double mean = sum / cols;
        removalCv[high] = std::sqrt(std::max(sum2 / cols - mean * mean, 0.0)) / mean;
        const double tmean = tsum / films;
        tempStd[high] = std::sqrt(std::max(tsum2 / films - tmean * tmean, 0.0));
        std::printf("[pitting] B %.0f: mean removal %.2f cells, removal CV %.3f, film T mean %.1f K "
                    "std %.2f K\n",
                    mat.arrheniusB, mean, removalCv[high], tmean, tempStd[high]);
        EXPECT_GT(mean, 0.25);  // the surface really moved (0.43 and 0.91 cells observed)
    }
    EXPECT_GT(tempStd[1], 3.0 * tempStd[0]);
    EXPECT_GT(removalCv[1], 3.0 * removalCv[0]);
}

// Section 6 inside the full step: the top of a slab recedes several cells; the acid rides down
// with it (conserved, always in the film next to the new surface).
TEST(AcidCarry, RidesDownWithCorrodingSurface) {
    const int n = 32;
    const float h = 0.01f;
    Material mat;
    ChemistrySettings set;
    set.acidDiffusion = 0.0f;
    const float top = 20.3f * h;
    Solid s;
    s.ls = makeSlab(n, h, top);
    s.density.reset(s.ls.shape(), mat.density);
    resetChemGrids(s.ls.shape(), set, true, &s.chem);
    fillFilm(s.ls, 4.0e5f, &s.chem.acid);
    for (int k = 0; k < n; ++k)
        for (int j = 0; j < n; ++j)
            for (int i = 0; i < n; ++i) {
                const bool onTop = s.ls.shape().cellCenter(i, j, k).y > top && i >= 10 &&
                                   i < n - 10 && k >= 10 && k < n - 10;
                if (!onTop) s.chem.acid.at(i, j, k) = 0.0f;
            }
    const double acid0 = computeMoles(s.chem.acid);
    for (int i = 0; i < 60; ++i) {
        step(mat, set, &s);
        // Every step: grids + consumed = initial (float adds, 1e-6), and no acid off the film.
        ASSERT_NEAR(computeMoles(s.chem.acid) + s.ledger.total.acidConsumed, acid0, 1e-6 * acid0);
        ASSERT_EQ(checkChemistry(s.chem, s.ls), "") << "step " << i;
    }
    // The centre column's surface went down several cells, and the acid left is right above it.
    const int c = n / 2;
    float surface = 0.0f;
    for (int j = 0; j + 1 < n; ++j) {
        const float a = s.ls.phi.at(c, j, c), b = s.ls.phi.at(c, j + 1, c);
        if (a < 0.0f && b >= 0.0f) surface = (float(j) + 0.5f + a / (a - b)) * h;
    }
    std::printf("[carry] surface moved %.2f cells, %.3g of %.3g mol acid left\n",
                (top - surface) / h, computeMoles(s.chem.acid), acid0);
    EXPECT_GT((top - surface) / h, 3.0);
    for (int j = 0; j < n; ++j)
        if (s.chem.acid.at(c, j, c) > 0.0f) {
            const float y = s.ls.shape().cellCenter(c, j, c).y;
            EXPECT_GT(y, surface);
            EXPECT_LE(y, surface + 2.5f * h);  // the film's 1.5 h plus a cell of tilt
        }
}

// A strong shot (issue 23): each step is ONE shift of phi += F dt, with no re-track, F clamped
// cell by cell at bandCells - 1 cells a step (the farthest one shift on the band is exact); what
// the acid eats beyond that stays in the mass debt, and the ledger still closes. Checked every
// step: no cell deeper than the clamp (plus a quarter cell for the redistancing) leaves the
// metal, the field is a healthy level set, and reacted - debt = what the grids lost.
TEST(ChemCorrosion, AStrongStepIsOneShiftOfAtMostTheBandLessOneCell) {
    const int n = 40;
    const float h = 0.01f;
    Material mat;
    mat.arrheniusA = 1e7f;  // each deposit reacts within its first step  // 100 times the default: the acid eats several cells a step
    ChemistrySettings set;
    Solid s = sphereSolid(n, h, 12.4f * h, mat, set);
    const Vec3 c(0.5f * n * h);
    s.deposited += depositAcid(c + Vec3(12.4f * h, 0, 0), 4.0f * h, 30.0, s.ls, &s.chem, &s.ledger);
    auto mass = [&] { return computeMassProperties(s.ls, s.density, VolumeMethod::SubCell).mass; };
    const double mass0 = mass();
    const float clampCells = s.ls.bandCells - 1.0f;
    int strong = 0, clamped = 0;
    float deepest = 0.0f;  // cells: the largest depth of a cell that left the metal in one step
    for (int i = 0; i < 20; ++i) {
        const ScalarGrid before = s.ls.phi;
        const CorrosionStepResult r = step(mat, set, &s);
        EXPECT_EQ(r.advect.retracks, 0) << "step " << i;
        EXPECT_LE(r.advect.substeps, 1) << "step " << i;
        const float wanted = r.chemistry.maxSpeed * r.speedScale * kDt / h;  // cells
        strong += wanted > s.ls.bandCells - 1.5f;
        clamped += wanted > clampCells;
        for (int64_t q = 0; q < before.cellCount(); ++q)
            if (before[q] < 0.0f && s.ls.phi[q] > 0.0f) deepest = std::max(deepest, -before[q] / h);
        EXPECT_EQ(checkLevelSet(s.ls), "") << "step " << i;
    }
    const double lost = mass0 - mass();
    const double owed = s.ledger.total.metalRemoved * mat.molarMass - s.ledger.massDebt - lost;
    std::printf("[one shift] 20 steps: %d strong (wanted > bandCells - 1.5 cells), %d past the clamp "
                "of %.1f cells; deepest cell eaten in a step %.3f cells; reacted %.4f kg, lost %.4f kg, "
                "debt %.4f kg, reacted - debt - lost %.2e kg\n",
                strong, clamped, clampCells, deepest, s.ledger.total.metalRemoved * mat.molarMass, lost,
                s.ledger.massDebt, owed);
    EXPECT_GE(clamped, 1) << "the shot should outrun the clamp";
    EXPECT_LE(deepest, clampCells + 0.25f);
    EXPECT_GT(deepest, clampCells - 0.5f) << "the clamped cells should move about the clamp";
    EXPECT_LT(std::abs(owed), 1e-6 * lost);
    EXPECT_EQ(checkChemistry(s.chem, s.ls), "");
}

// The strong shot above with 1 and 2 threads: bitwise the same (the one shift and the
// redistancing after it are per brick).
TEST(ChemCorrosion, AStrongShotGivesTheSameBitsOnOneAndTwoThreads) {
    const int n = 40;
    const float h = 0.01f;
    Material mat;
    mat.arrheniusA = 1e7f;  // each deposit reacts within its first step
    ChemistrySettings set;
    auto run = [&](int threads) {
        ScopedThreadCount count(threads);
        Solid s = sphereSolid(n, h, 12.4f * h, mat, set);
        const Vec3 c(0.5f * n * h);
        depositAcid(c + Vec3(12.4f * h, 0, 0), 4.0f * h, 30.0, s.ls, &s.chem, &s.ledger);
        int clamped = 0;
        for (int i = 0; i < 6; ++i) {
            const CorrosionStepResult r = step(mat, set, &s);
            clamped += r.chemistry.maxSpeed * r.speedScale * kDt > (s.ls.bandCells - 1.0f) * h;
        }
        EXPECT_GE(clamped, 1) << "the shot should reach the clamp";
        return s;
    };
    const Solid a = run(1);
    const Solid b = run(2);
    EXPECT_TRUE(bitwiseEqual(a.ls.phi, b.ls.phi));
    EXPECT_TRUE(bitwiseEqual(a.chem.acid, b.chem.acid));
    EXPECT_EQ(a.ledger.total.metalRemoved, b.ledger.total.metalRemoved);
    EXPECT_EQ(a.ledger.massDebt, b.ledger.massDebt);
}

// Determinism: corrodeSolid gives bitwise-identical fields for 1 and 2 threads.
TEST(ChemCorrosion, OneAndTwoThreadsIdentical) {
    ThreadGuard guard;
    const int n = 32;
    const float h = 0.01f;
    Material mat;
    ChemistrySettings set;
    auto run = [&](int threads) {
        setThreadCount(threads);
        Solid s = sphereSolid(n, h, 9.4f * h, mat, set);
        const Vec3 c(0.5f * n * h);
        depositAcid(c + Vec3(0, 9.4f * h, 0), 4.0f * h, 1.0, s.ls, &s.chem, &s.ledger);
        depositAcid(c - Vec3(9.4f * h, 0, 0), 3.0f * h, 0.5, s.ls, &s.chem, &s.ledger);
        for (int i = 0; i < 15; ++i) step(mat, set, &s);
        return s;
    };
    const Solid a = run(1);
    const Solid b = run(2);
    expectSameRun(a, b);
}

}  // namespace
}  // namespace corrode

namespace corrode {
namespace {

// The scan of step 0 reuses the flags of bricks nothing wrote into since the last step
// (ChemScratch::keptFlags); bumping ChemGrids::version before every step forces the full scan.
// Both must give bitwise the same run, deposits mid-way and the acid carry included.
TEST(ChemCorrosion, KeptFlagsGiveTheSameRunAsFullScans) {
    const int n = 32;
    const float h = 0.01f;
    Material mat;
    ChemistrySettings set;
    set.heatLossRate = 0.2f;  // heat lingers on bricks the acid has left
    auto run = [&](bool fullScans) {
        Solid s = sphereSolid(n, h, 9.4f * h, mat, set);
        const Vec3 c(0.5f * n * h);
        depositAcid(c + Vec3(0, 9.4f * h, 0), 4.0f * h, 1.0, s.ls, &s.chem, &s.ledger);
        for (int i = 0; i < 40; ++i) {
            if (i == 12) depositAcid(c - Vec3(9.4f * h, 0, 0), 3.0f * h, 0.5, s.ls, &s.chem, &s.ledger);
            if (fullScans) ++s.chem.version;
            step(mat, set, &s);
        }
        return s;
    };
    const Solid a = run(false);
    const Solid b = run(true);
    EXPECT_GT(a.ledger.total.metalRemoved, 0.0);
    expectSameRun(a, b);
}

// Step 4 clears F only on the bricks where it may be non-zero (ChemScratch::trackSpeed, set by
// corrodeSolid; the surface move flags the bricks it extends F over): dropping the tracking
// before every step clears every Active brick, as before. Both must give bitwise the same run,
// with deposits at three places in turn (acid leaving bricks whose F was extended) and the
// surface moving (the restricted steps: F extended over part of the band).
TEST(ChemCorrosion, SpeedTrackingGivesTheSameRunAsClearingEveryBrick) {
    const int n = 48;
    const float h = 0.01f;
    Material mat;
    mat.arrheniusA = 1e7f;  // each deposit reacts within its first step
    ChemistrySettings set;
    auto run = [&](bool clearAll) {
        Solid s = sphereSolid(n, h, 15.4f * h, mat, set);
        const Vec3 c(0.5f * n * h);
        int64_t kept = 0;
        for (int i = 0; i < 45; ++i) {
            // A fast reaction: each deposit is used up within a few steps while the next one,
            // a few cells away, moves the bricks around the spent one.
            const Vec3 up = glm::normalize(Vec3(float(i % 3) - 1.0f, 4.0f, float(i % 5) - 2.0f));
            if (i % 5 == 0) depositAcid(c + 15.4f * h * up, 3.0f * h, 0.3, s.ls, &s.chem, &s.ledger);
            if (i == 20) depositAcid(c - Vec3(15.4f * h, 0, 0), 3.0f * h, 0.5, s.ls, &s.chem, &s.ledger);
            if (clearAll) dropSpeedTracking(&s.scratch.chem);
            step(mat, set, &s);
            if (!clearAll && s.scratch.chem.speedTrackedData != nullptr)
                for (int64_t b = 0; b < s.ls.bricks.brickCount(); ++b)
                    kept += s.ls.bricks.active(b) && s.scratch.chem.speedMayHold[size_t(b)] == 0;
        }
        if (!clearAll) {
            EXPECT_GT(kept, 0) << "the tracking never spared a brick";
        }
        return s;
    };
    const Solid a = run(false);
    const Solid b = run(true);
    EXPECT_GT(a.ledger.total.metalRemoved, 0.0);
    expectSameRun(a, b);
}

// Listed writes (ChemGrids::writtenBricks: depositAcid, noteListedWrite) keep the kept flags in
// use, only their bricks read again: a deposit every third step, and a direct write booked with
// noteListedWrite, give bitwise the run of full scans. An unlisted write (a bare version bump)
// still forces the full scan.
TEST(ChemCorrosion, ListedWritesKeepTheKeptFlagsAndGiveTheSameRun) {
    const int n = 32;
    const float h = 0.01f;
    Material mat;
    ChemistrySettings set;
    set.heatLossRate = 0.2f;
    int keptScans = 0;
    auto run = [&](bool fullScans) {
        Solid s = sphereSolid(n, h, 9.4f * h, mat, set);
        const Vec3 c(0.5f * n * h);
        depositAcid(c + Vec3(0, 9.4f * h, 0), 4.0f * h, 1.0, s.ls, &s.chem, &s.ledger);
        for (int i = 0; i < 40; ++i) {
            if (i % 3 == 1)
                depositAcid(c + Vec3(9.4f * h * std::cos(0.7f * i), 0, 9.4f * h * std::sin(0.7f * i)),
                            3.0f * h, 0.2, s.ls, &s.chem, &s.ledger);
            if (i == 20) {
                // A direct write into a film cell's acid, booked as a listed write.
                const Vec3i cell(n / 2, n / 2 + 10, n / 2);
                s.chem.acid.at(cell.x, cell.y, cell.z) += 5.0f;
                noteListedWrite(s.ls.bricks, cell, cell, &s.chem);
            }
            if (fullScans) ++s.chem.version;
            step(mat, set, &s);
            if (!fullScans && i % 3 == 1 && s.scratch.chem.keptCalls > 0) ++keptScans;
        }
        return s;
    };
    const Solid a = run(false);
    const Solid b = run(true);
    std::printf("steps right after a deposit that used the kept flags: %d of 13\n", keptScans);
    EXPECT_GE(keptScans, 11);  // deposits no longer force the full scan (one in 30 scans all)
    EXPECT_GT(a.ledger.total.metalRemoved, 0.0);
    expectSameRun(a, b);
}

}  // namespace
}  // namespace corrode
