// chem/film_rows.h (the SSE2 row masks and updates of the film passes) against the plain loops
// they replace, bit for bit, on rows that hold the edge cases: 0, -0, the film's edges, NaN, Inf,
// denormals, values around the snap thresholds.
#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <cstdint>
#include <cstring>
#include <limits>
#include <random>
#include <vector>

#include "chem/film_rows.h"
#include "chem_test_util.h"

namespace corrode {
namespace {

uint32_t bitsOf(float v) {
    uint32_t u;
    std::memcpy(&u, &v, sizeof(u));
    return u;
}

// Rows of 8 values drawn from a set with the edge cases, and random ones around `scale`.
std::vector<float> edgeValues(float h, float ta) {
    const float inf = std::numeric_limits<float>::infinity();
    const float nan = std::numeric_limits<float>::quiet_NaN();
    const float film = kAcidShellCells * h;
    return {0.0f, -0.0f, film, std::nextafter(film, 0.0f), std::nextafter(film, 2.0f * film), h, -h,
            std::nextafter(h, 0.0f), -std::nextafter(h, 0.0f), 1e-40f, -1e-40f, inf, -inf, nan, -nan,
            ta, std::nextafter(ta, 0.0f), ta + 1e-3f, ta - 1e-3f, ta + 0.5f, 2.0f * ta, 1e30f, -1e30f};
}

TEST(FilmRows, MasksAndRowUpdatesMatchThePlainLoops) {
    const float h = 1.0f / 256.0f, film = kAcidShellCells * h, ta = 293.15f;
    const std::vector<float> edge = edgeValues(h, ta);
    std::mt19937 rng(7);
    std::uniform_int_distribution<size_t> pick(0, edge.size() - 1);
    std::uniform_real_distribution<float> around(-3.0f * h, 3.0f * h);
    std::uniform_real_distribution<float> warm(ta - 2.0f, ta + 2.0f);
    std::bernoulli_distribution useEdge(0.5);
    auto row = [&](bool temps) {
        std::vector<float> r(kBrickSize);
        for (float& v : r) v = useEdge(rng) ? edge[pick(rng)] : (temps ? warm(rng) : around(rng));
        return r;
    };
    for (int trial = 0; trial < 20000; ++trial) {
        const bool temps = trial % 2 == 1;
        const std::vector<float> a = row(temps), b = row(temps), c = row(temps);
        uint32_t film8 = 0, absLess = 0, positive = 0, notNonPositive = 0, notEqual = 0;
        for (int x = 0; x < kBrickSize; ++x) {
            film8 |= uint32_t(isAcidShell(a[size_t(x)], h)) << x;
            absLess |= uint32_t(std::abs(a[size_t(x)]) < h) << x;
            positive |= uint32_t(a[size_t(x)] > 0.0f) << x;
            notNonPositive |= uint32_t(!(a[size_t(x)] <= 0.0f)) << x;
            notEqual |= uint32_t(a[size_t(x)] != b[size_t(x)]) << x;
        }
        ASSERT_EQ(filmBits8(a.data(), film), film8) << trial;
        ASSERT_EQ(absLessBits8(a.data(), h), absLess) << trial;
        ASSERT_EQ(positiveBits8(a.data()), positive) << trial;
        ASSERT_EQ(notNonPositiveBits8(a.data()), notNonPositive) << trial;
        ASSERT_EQ(notEqualBits8(a.data(), b.data()), notEqual) << trial;
        // carryAcidOnBricks' orphans: acid (or gas) off the film.
        int orphans = 0, orphansGas = 0;
        for (int x = 0; x < kBrickSize; ++x) {
            const bool off = !isAcidShell(c[size_t(x)], h);
            orphans += int(a[size_t(x)] > 0.0f && off);
            orphansGas += int((a[size_t(x)] > 0.0f || b[size_t(x)] > 0.0f) && off);
        }
        ASSERT_EQ(orphanCount8(a.data(), nullptr, c.data(), film), orphans) << trial;
        ASSERT_EQ(orphanCount8(a.data(), b.data(), c.data(), film), orphansGas) << trial;
        // The heat commit's cooling (step 2's kIdleSnapKelvin and step 3's kSnapKelvin alike).
        for (float snap : {1e-3f, 1e-6f}) {
            const float cooling = 0.97f;
            std::vector<float> ref(kBrickSize), got(kBrickSize), inPlace = a;
            bool refWarm = false;
            for (int x = 0; x < kBrickSize; ++x) {
                const float d = (a[size_t(x)] - ta) * cooling;
                const float t = std::abs(d) < snap ? ta : ta + d;
                ref[size_t(x)] = t;
                refWarm |= t != ta;
            }
            ASSERT_EQ(coolRow8(a.data(), got.data(), ta, cooling, snap), refWarm) << trial;
            ASSERT_EQ(coolRow8(inPlace.data(), inPlace.data(), ta, cooling, snap), refWarm) << trial;
            for (int x = 0; x < kBrickSize; ++x) {
                ASSERT_EQ(bitsOf(got[size_t(x)]), bitsOf(ref[size_t(x)])) << trial << " " << x;
                ASSERT_EQ(bitsOf(inPlace[size_t(x)]), bitsOf(ref[size_t(x)])) << trial << " " << x;
            }
        }
        // The acid commit: film cells (phi a) take max(tmp b, 0), the others keep acid c.
        std::vector<float> ref = c, got = c;
        bool refAny = false;
        for (int x = 0; x < kBrickSize; ++x) {
            if (isAcidShell(a[size_t(x)], h)) ref[size_t(x)] = std::max(b[size_t(x)], 0.0f);
            refAny |= ref[size_t(x)] > 0.0f;
        }
        ASSERT_EQ(acidCommitRow8(a.data(), b.data(), got.data(), film), refAny) << trial;
        for (int x = 0; x < kBrickSize; ++x)
            ASSERT_EQ(bitsOf(got[size_t(x)]), bitsOf(ref[size_t(x)])) << trial << " " << x;
    }
}

}  // namespace
}  // namespace corrode

namespace corrode {
namespace {

using namespace chemtest;

// The plain reference of steps 1 and 2 of stepChemistry (chemistry.cpp, diffuseAcid and
// diffuseHeat, as they were before their row masks): explicit 6-neighbour diffusion between film
// cells, the acid over the grid's film cells of the Active bricks, the heat insulated at the
// faces of the Active bricks; then the reaction's tail (acid under kAcidCutoff reacts
// completely), the only change step 3 makes with A = 0 and no reaction heat.
void referenceFilmDiffusion(const LevelSet& ls, const ChemistrySettings& set, float dt, ScalarGrid* acid,
                            ScalarGrid* temp) {
    const GridShape& shape = ls.shape();
    const Vec3i n = shape.size;
    const float h = shape.spacing;
    auto substeps = [&](float diffusion, int* steps, float* alpha) {
        const float total = diffusion * dt / (h * h);
        const float need = std::ceil(total / 0.16f);  // chemistry.cpp's kMaxAlpha
        *steps = std::max(1, int(need));
        *alpha = total / float(*steps);
    };
    auto active = [&](int i, int j, int k) {
        return ls.bricks.active(ls.bricks.brickIndex(i / kBrickSize, j / kBrickSize, k / kBrickSize));
    };
    auto film = [&](int i, int j, int k) {
        return i >= 0 && j >= 0 && k >= 0 && i < n.x && j < n.y && k < n.z && isAcidShell(ls.phi.at(i, j, k), h);
    };
    const int d[6][3] = {{-1, 0, 0}, {1, 0, 0}, {0, -1, 0}, {0, 1, 0}, {0, 0, -1}, {0, 0, 1}};
    auto diffuse = [&](ScalarGrid* v, float alpha, bool insulated, bool clampZero) {
        const ScalarGrid old = *v;
        for (int k = 0; k < n.z; ++k)
            for (int j = 0; j < n.y; ++j)
                for (int i = 0; i < n.x; ++i) {
                    if (!active(i, j, k) || !film(i, j, k)) continue;
                    const float vc = old.at(i, j, k);
                    float sum = 0.0f;
                    for (const auto& e : d) {
                        const int a = i + e[0], b = j + e[1], c = k + e[2];
                        if (!film(a, b, c)) continue;
                        if (insulated && !active(a, b, c)) continue;
                        sum += old.at(a, b, c) - vc;
                    }
                    const float nv = vc + alpha * sum;
                    v->at(i, j, k) = clampZero ? std::max(nv, 0.0f) : nv;
                }
    };
    int steps = 0;
    float alpha = 0.0f;
    substeps(set.acidDiffusion, &steps, &alpha);
    for (int s = 0; s < steps; ++s) diffuse(acid, alpha, false, true);
    substeps(set.heatDiffusion, &steps, &alpha);
    for (int s = 0; s < steps; ++s) diffuse(temp, alpha, true, false);
    for (int64_t c = 0; c < acid->cellCount(); ++c) {
        const float a = (*acid)[c];
        if (a > 0.0f && a < kAcidCutoff && isAcidShell(ls.phi[c], h)) (*acid)[c] = 0.0f;
    }
}

// Steps 1 and 2 (the film rows by bit masks where a brick row is whole, cell by cell where the
// grid cuts it) give the plain reference's acid and temperature bitwise, on a sphere that
// reaches the partial bricks at the grid's edge (44 cells: bricks of 4 there), with warm cells
// on and off the film, over several steps.
TEST(FilmRows, FilmDiffusionMatchesThePlainReferenceBitwise) {
    const int n = 44;
    const float h = 0.01f, dt = 1.0f / 60.0f;
    Material mat;
    mat.arrheniusA = 0.0f;    // no reaction but the tail's cutoff
    mat.reactionHeat = 0.0f;  // (which then heats nothing)
    ChemistrySettings set;
    set.acidDiffusion = 2e-3f;
    set.heatDiffusion = 3e-3f;
    set.heatLossRate = 0.0f;
    set.heatConductionLength = 1e30f;  // no Newton cooling: steps 1 and 2 alone change T
    const Vec3 c(29.6f * h, 22.0f * h, 21.0f * h);
    const float radius = 12.3f * h;
    const LevelSet ls = makeLevelSet(cube(n, h), [&](const Vec3& p) { return glm::length(p - c) - radius; });
    const ScalarGrid density(ls.shape(), mat.density);
    ChemGrids chem;
    resetChemGrids(ls.shape(), set, true, &chem);
    ChemLedger ledger;
    depositAcid(c + Vec3(radius, 0, 0), 6.0f * h, 0.2, ls, &chem, &ledger);
    depositAcid(c - Vec3(0, radius, 0), 3.0f * h, 0.1, ls, &chem, &ledger);
    depositAcid(c + Vec3(0, 0, radius), 4.0f * h, 0.1, ls, &chem, &ledger);
    // Warm cells: a patch of the film and some cells off it (kept as they are by step 2).
    int64_t filmCells = 0;
    for (int k = 0; k < n; ++k)
        for (int j = 0; j < n; ++j)
            for (int i = 0; i < n; ++i) {
                const float p = ls.phi.at(i, j, k);
                const float w = float((i * 7 + j * 13 + k * 5) % 17);
                if (isAcidShell(p, h)) {
                    ++filmCells;
                    if (i > 30 || j < 15) chem.temperature.at(i, j, k) += 2.0f + w;
                } else if (std::abs(p) < 4.0f * h && (i + j + k) % 5 == 0) {
                    chem.temperature.at(i, j, k) += 1.0f + w;
                }
            }
    ++chem.version;  // written above
    ASSERT_GT(filmCells, 1000);
    ChemScratch scratch;
    ScalarGrid speed;
    for (int s = 0; s < 4; ++s) {
        const ScalarGrid beforeAcid = chem.acid, beforeTemp = chem.temperature;
        ScalarGrid refAcid = chem.acid, refTemp = chem.temperature;
        referenceFilmDiffusion(ls, set, dt, &refAcid, &refTemp);
        stepChemistry(mat, set, density, ls, dt, &chem, &speed, &scratch, &ledger);
        EXPECT_TRUE(bitwiseEqual(chem.acid, refAcid)) << "step " << s;
        EXPECT_TRUE(bitwiseEqual(chem.temperature, refTemp)) << "step " << s;
        EXPECT_FALSE(bitwiseEqual(chem.acid, beforeAcid)) << "step " << s;  // both diffused
        EXPECT_FALSE(bitwiseEqual(chem.temperature, beforeTemp)) << "step " << s;
    }
    // The partial bricks (x >= 40) took part: film cells there hold acid and heat.
    int edgeAcid = 0, edgeWarm = 0;
    for (int k = 0; k < n; ++k)
        for (int j = 0; j < n; ++j)
            for (int i = 40; i < n; ++i) {
                if (!isAcidShell(ls.phi.at(i, j, k), h)) continue;
                edgeAcid += chem.acid.at(i, j, k) > 0.0f;
                edgeWarm += chem.temperature.at(i, j, k) != set.ambientTemperature;
            }
    EXPECT_GT(edgeAcid, 10);
    EXPECT_GT(edgeWarm, 10);
}

}  // namespace
}  // namespace corrode
