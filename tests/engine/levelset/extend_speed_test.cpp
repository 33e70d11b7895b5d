// extendSpeed skips the cells that no non-zero F can reach and does the others 8 to a vector where
// the CPU has AVX2 (levelset/extend_speed.cpp). These tests check that neither changes anything:
// the result is bitwise the one of a plain scalar pass
// over every band cell of the Active bricks (the reference below, the method of advect.h as it
// was written before the skipping), for a speed patch like the corrosion step leaves (non-zero
// only where acid reacted), with stale non-zero values off the surface, and for a wide band.
#include <gtest/gtest.h>

#include <cmath>
#include <cstring>

#include "core/parallel.h"
#include "levelset/advect.h"
#include "level_set_test_util.h"

namespace corrode {
namespace {

using namespace testutil;

// Reference: every band cell of every Active brick, serially.
void extendSpeedReference(const LevelSet& ls, ScalarGrid* speed) {
    const Vec3i n = ls.shape().size;
    const float h = ls.spacing(), w = ls.bandWidth();
    const int64_t sy = n.x, sz = int64_t(n.x) * n.y;
    const float* phi = ls.phi.data().data();
    float* F = speed->data().data();
    for (int64_t b = 0; b < ls.bricks.brickCount(); ++b) {
        if (!ls.bricks.active(b)) continue;
        Vec3i lo, hi;
        ls.bricks.cellRange(b, &lo, &hi);
        for (int k = lo.z; k < hi.z; ++k)
            for (int j = lo.y; j < hi.y; ++j)
                for (int i = lo.x; i < hi.x; ++i) {
                    const int64_t id = i + sy * j + sz * k;
                    const float pc = phi[id], ac = std::abs(pc);
                    if (ac < h || ac >= w) continue;
                    const int c[3] = {i, j, k};
                    const int64_t st[3] = {1, sy, sz};
                    Vec3 g(0.0f);
                    for (int a = 0; a < 3; ++a) {
                        const bool hasM = c[a] > 0 && std::abs(phi[id - st[a]]) < w;
                        const bool hasP = c[a] + 1 < n[a] && std::abs(phi[id + st[a]]) < w;
                        if (hasM && hasP) g[a] = 0.5f * (phi[id + st[a]] - phi[id - st[a]]);
                        else if (hasP) g[a] = phi[id + st[a]] - pc;
                        else if (hasM) g[a] = pc - phi[id - st[a]];
                    }
                    const float len = glm::length(g);
                    if (!(len > 0.0f)) continue;
                    const Vec3 p = Vec3(float(i), float(j), float(k)) - (pc / h) * (g / len);
                    const Vec3 f = glm::clamp(glm::floor(p), Vec3(0.0f), Vec3(n - 2));
                    const Vec3 t = glm::clamp(p - f, Vec3(0.0f), Vec3(1.0f));
                    const int64_t q0 = int64_t(f.x) + sy * int64_t(f.y) + sz * int64_t(f.z);
                    const int64_t off[8] = {0, 1, sy, sy + 1, sz, sz + 1, sz + sy, sz + sy + 1};
                    const float wx[2] = {1.0f - t.x, t.x}, wy[2] = {1.0f - t.y, t.y},
                                wz[2] = {1.0f - t.z, t.z};
                    float sumW = 0.0f, sumWF = 0.0f, lo0 = 0.0f, hi0 = 0.0f;
                    bool first = true;
                    for (int corner = 0; corner < 8; ++corner) {
                        const int64_t qi = q0 + off[corner];
                        if (!(std::abs(phi[qi]) < h)) continue;
                        const float wt = wx[corner & 1] * wy[(corner >> 1) & 1] * wz[corner >> 2];
                        if (!(wt > 0.0f)) continue;
                        const float fq = F[qi];
                        sumW += wt;
                        sumWF += wt * fq;
                        lo0 = first ? fq : std::min(lo0, fq);
                        hi0 = first ? fq : std::max(hi0, fq);
                        first = false;
                    }
                    if (!(sumW > 0.0f)) continue;
                    F[id] = lo0 == hi0 ? lo0 : sumWF / sumW;
                }
    }
}

int64_t bitwiseDifferences(const ScalarGrid& a, const ScalarGrid& b) {
    int64_t d = 0;
    for (int64_t n = 0; n < a.cellCount(); ++n) d += std::memcmp(&a[n], &b[n], sizeof(float)) != 0;
    return d;
}

// A sphere with F > 0 only on the source cells inside a cap around +x (an acid patch), varying
// along the surface; every other cell +0 except, optionally, stale values on a few band cells.
struct PatchCase {
    LevelSet ls;
    ScalarGrid F;
};

PatchCase makePatch(int n, float band, bool stale) {
    const float h = 1.0f / float(n);
    const Vec3 centre(0.5f + 0.21f * h, 0.5f - 0.13f * h, 0.5f + 0.37f * h);
    PatchCase c{makeSphere(n, h, centre, 0.3f, band), ScalarGrid()};
    c.F.reset(c.ls.shape(), 0.0f);
    for (int k = 0; k < n; ++k)
        for (int j = 0; j < n; ++j)
            for (int i = 0; i < n; ++i) {
                const Vec3 d = c.ls.shape().cellCenter(i, j, k) - centre;
                const float p = c.ls.phi.at(i, j, k);
                const float cosine = d.x / glm::length(d);
                if (std::abs(p) < h && cosine > 0.8f)
                    c.F.at(i, j, k) = 0.02f * (1.0f + std::sin(40.0f * d.y) * std::cos(30.0f * d.z));
                else if (stale && std::abs(p) >= h && std::abs(p) < c.ls.bandWidth() && (i + j + k) % 97 == 0)
                    c.F.at(i, j, k) = 5.0f;  // a stale value: overwritten only where a source reaches
            }
    return c;
}

TEST(ExtendSpeed, SkippingMatchesThePlainPassOnAPatch) {
    const int saved = threadCount();
    for (int threads : {1, 2}) {
        setThreadCount(threads);
        PatchCase c = makePatch(56, 4.0f, false);
        ScalarGrid expected = c.F;
        extendSpeedReference(c.ls, &expected);
        extendSpeed(c.ls, &c.F);
        EXPECT_EQ(bitwiseDifferences(c.F, expected), 0) << threads << " threads";
        // The patch really was extended: band cells off the surface carry the patch's speed.
        int64_t extended = 0;
        for (int64_t q = 0; q < c.F.cellCount(); ++q)
            extended += std::abs(c.ls.phi[q]) >= c.ls.spacing() && c.F[q] > 0.0f;
        EXPECT_GT(extended, 500);
    }
    setThreadCount(saved);
}

TEST(ExtendSpeed, SkippingOverwritesStaleValuesLikeThePlainPass) {
    // Stale non-zero F on non-source band cells, also far from the patch: the plain pass
    // overwrites every one of them (with 0 away from the patch, as every band cell of a sphere
    // has sources around its foot point); a stale value makes its own brick's box non-empty, so
    // the skipping pass visits and overwrites it too.
    PatchCase c = makePatch(48, 4.0f, true);
    int64_t stale = 0;
    for (int64_t q = 0; q < c.F.cellCount(); ++q) stale += c.F[q] == 5.0f;
    ASSERT_GT(stale, 10);
    ScalarGrid expected = c.F;
    extendSpeedReference(c.ls, &expected);
    extendSpeed(c.ls, &c.F);
    EXPECT_EQ(bitwiseDifferences(c.F, expected), 0);
    for (int64_t q = 0; q < c.F.cellCount(); ++q) ASSERT_NE(c.F[q], 5.0f) << "cell " << q;
}

TEST(ExtendSpeed, WideBandFallsBackToEveryCell) {
    // bandCells 7: the reach exceeds a brick's width, so every band cell is visited.
    PatchCase c = makePatch(48, 7.0f, true);
    ScalarGrid expected = c.F;
    extendSpeedReference(c.ls, &expected);
    extendSpeed(c.ls, &c.F);
    EXPECT_EQ(bitwiseDifferences(c.F, expected), 0);
}

TEST(ExtendSpeed, RestrictedActiveFlags) {
    // The corrosion step narrows the Active flags to the bricks that move; a source just outside
    // them (in an inactive neighbour brick) still feeds the cells of the Active bricks.
    PatchCase c = makePatch(48, 4.0f, false);
    for (int64_t b = 0; b < c.ls.bricks.brickCount(); ++b) {
        const Vec3i bc = c.ls.bricks.brickCoord(b);
        if ((bc.x + bc.y + bc.z) % 2) c.ls.bricks.clear(b, BrickMask::Active);
    }
    ScalarGrid expected = c.F;
    extendSpeedReference(c.ls, &expected);
    extendSpeed(c.ls, &c.F);
    EXPECT_EQ(bitwiseDifferences(c.F, expected), 0);
}

}  // namespace
}  // namespace corrode
