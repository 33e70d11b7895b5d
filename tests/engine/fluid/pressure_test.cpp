// The pressure solve: multigrid-preconditioned CG and its MIC(0) and Jacobi options
// (engine/fluid/pressure.h).

#include "fluid/pressure.h"

#include <gtest/gtest.h>

#include <cmath>
#include <cstdio>
#include <cstring>

#include "core/parallel.h"
#include "fluid/pressure_tank.h"

namespace corrode {
namespace {

using Pre = PressureSettings::Preconditioner;
constexpr Pre kAllPre[] = {Pre::Multigrid, Pre::IncompleteCholesky, Pre::Jacobi};
const char* preName(Pre p) {
    return p == Pre::Multigrid ? "multigrid" : p == Pre::IncompleteCholesky ? "MIC(0)" : "Jacobi";
}

int64_t at(const PoissonProblem& P, int i, int j, int k) {
    return i + int64_t(P.size.x) * (j + int64_t(P.size.y) * k);
}

// Unit-weight Laplacian on an active box region; Dirichlet (p = 0 one cell out) on the faces
// listed in `dirichlet` (-x, +x, -y, +y, -z, +z), Neumann elsewhere.
void unitBox(Vec3i n, const bool dirichlet[6], PoissonProblem* P) {
    P->resize(n);
    for (int k = 0; k < n.z; ++k)
        for (int j = 0; j < n.y; ++j)
            for (int i = 0; i < n.x; ++i) {
                const int64_t c = at(*P, i, j, k);
                P->active[size_t(c)] = 1;
                float d = 0;
                const int ijk[3] = {i, j, k};
                for (int a = 0; a < 3; ++a) {
                    const int lo = ijk[a] == 0, hi = ijk[a] == n[a] - 1;
                    d += lo ? (dirichlet[2 * a] ? 1.0f : 0.0f) : 1.0f;
                    d += hi ? (dirichlet[2 * a + 1] ? 1.0f : 0.0f) : 1.0f;
                }
                P->diag[size_t(c)] = d;
                if (i + 1 < n.x) P->ax[size_t(c)] = 1;
                if (j + 1 < n.y) P->ay[size_t(c)] = 1;
                if (k + 1 < n.z) P->az[size_t(c)] = 1;
            }
}

// b - A p in double at one cell.
template <class T>
double residualAt(const PoissonProblem& P, const std::vector<T>& p, int i, int j, int k) {
    const Vec3i n = P.size;
    const int64_t c = at(P, i, j, k);
    auto val = [&](int ii, int jj, int kk) {
        const int64_t t = at(P, ii, jj, kk);
        return P.active[size_t(t)] ? double(p[size_t(t)]) : 0.0;
    };
    double ap = double(P.diag[size_t(c)]) * p[size_t(c)];
    if (i + 1 < n.x) ap -= P.ax[size_t(c)] * val(i + 1, j, k);
    if (i > 0) ap -= P.ax[size_t(at(P, i - 1, j, k))] * val(i - 1, j, k);
    if (j + 1 < n.y) ap -= P.ay[size_t(c)] * val(i, j + 1, k);
    if (j > 0) ap -= P.ay[size_t(at(P, i, j - 1, k))] * val(i, j - 1, k);
    if (k + 1 < n.z) ap -= P.az[size_t(c)] * val(i, j, k + 1);
    if (k > 0) ap -= P.az[size_t(at(P, i, j, k - 1))] * val(i, j, k - 1);
    return P.rhs[size_t(c)] - ap;
}

template <class T>
double maxAbs(const std::vector<T>& v) {
    double m = 0;
    for (T x : v) m = std::max(m, std::fabs(double(x)));
    return m;
}

// 3x3x3, Dirichlet all round, b = 1 at the centre only. By symmetry the unknowns take four
// values (centre a, face centres b, edges c, corners d); the 4x4 system
//   6a - 6b = 1,  6b - a - 4c = 0,  6c - 2b - 2d = 0,  6d - 3c = 0
// (every diagonal is 6: unit faces, Dirichlet ghosts at distance 1), solved by hand below.
TEST(Pressure, HandChecked3x3x3) {
    const bool dir[6] = {true, true, true, true, true, true};
    PoissonProblem P;
    unitBox(Vec3i(3), dir, &P);
    P.rhs[size_t(at(P, 1, 1, 1))] = 1.0f;
    // Reduced system: from 6d = 3c: d = c/2; 6c = 2b + 2d = 2b + c: c = 2b/5;
    // 6b = a + 4c = a + 8b/5: b = 5a/22; 6a - 6b = 1: a (6 - 30/22) = 1: a = 22/102.
    const double a = 22.0 / 102.0, b = 5.0 * a / 22.0, c = 2.0 * b / 5.0, d = c / 2.0;
    for (Pre pre : kAllPre) {
        PressureSolver solver;
        PressureSettings s;
        s.preconditioner = pre;
        s.tolerance = 1e-7;
        std::vector<double> p;
        const PressureStats st = solver.solve(P, s, &p);
        ASSERT_TRUE(st.converged) << preName(pre);
        double err = 0;
        for (int k = 0; k < 3; ++k)
            for (int j = 0; j < 3; ++j)
                for (int i = 0; i < 3; ++i) {
                    const int off = (i != 1) + (j != 1) + (k != 1);
                    const double want = off == 0 ? a : off == 1 ? b : off == 2 ? c : d;
                    err = std::max(err, std::fabs(p[size_t(at(P, i, j, k))] - want));
                }
        std::printf("3x3x3 %s: %d iterations, max error %.2e (centre %.6f, want %.6f)\n",
                    preName(pre), st.iterations, err, p[size_t(at(P, 1, 1, 1))], a);
        EXPECT_LT(err, 1e-6) << preName(pre);  // float output of values ~0.2
    }
}

// Manufactured solution: p = sin(pi x) sin(pi y) sin(pi z) sampled at cell centres of a unit
// cube, b = A p exactly (computed in double from the discrete operator), Dirichlet all round.
// The solver must recover the discrete p to the accuracy the tolerance implies, and its
// discrete solution must match the continuous one to the scheme's second order.
TEST(Pressure, ManufacturedDirichlet) {
    const int n = 24;
    const bool dir[6] = {true, true, true, true, true, true};
    PoissonProblem P;
    unitBox(Vec3i(n), dir, &P);
    // Cell-centred grid with the Dirichlet wall one cell past the last centre: the unknowns sit
    // at x = (i + 1) h with h = 1 / (n + 1), so p = 0 on the ghost cells is exact.
    const double h = 1.0 / (n + 1);
    std::vector<double> exact(size_t(P.cellCount()));
    for (int k = 0; k < n; ++k)
        for (int j = 0; j < n; ++j)
            for (int i = 0; i < n; ++i)
                exact[size_t(at(P, i, j, k))] = std::sin(kPi * (i + 1) * h) *
                                                std::sin(kPi * (j + 1) * h) *
                                                std::sin(kPi * (k + 1) * h);
    // b = A exact (double), so the discrete solution is exact up to the float rounding of b.
    for (int k = 0; k < n; ++k)
        for (int j = 0; j < n; ++j)
            for (int i = 0; i < n; ++i) {
                auto e = [&](int ii, int jj, int kk) {
                    if (ii < 0 || jj < 0 || kk < 0 || ii >= n || jj >= n || kk >= n) return 0.0;
                    return exact[size_t(at(P, ii, jj, kk))];
                };
                const double ap = 6 * e(i, j, k) - e(i + 1, j, k) - e(i - 1, j, k) -
                                  e(i, j + 1, k) - e(i, j - 1, k) - e(i, j, k + 1) - e(i, j, k - 1);
                P.rhs[size_t(at(P, i, j, k))] = float(ap);
            }
    for (Pre pre : kAllPre) {
        PressureSolver solver;
        PressureSettings s;
        s.preconditioner = pre;
        std::vector<double> p;
        const PressureStats st = solver.solve(P, s, &p);
        double err = 0;
        for (size_t c = 0; c < p.size(); ++c) err = std::max(err, std::fabs(p[c] - exact[c]));
        // The continuous solution of -lap p = 3 pi^2 p h^-2 ... the discrete eigenvalue is
        // 6 - 6 cos(pi h) per h^2 against 3 pi^2: relative O(h^2) = (pi h)^2 / 12 ~ 1.3e-3.
        const double lam = 6.0 - 6.0 * std::cos(kPi * h), lamC = 3.0 * kPi * kPi * h * h;
        std::printf(
            "manufactured %d^3 %s: %d iterations, residual %.2e, max error vs discrete %.2e "
            "(eigenvalue ratio discrete/continuous %.5f)\n",
            n, preName(pre), st.iterations, st.residual, err, lam / lamC);
        EXPECT_TRUE(st.converged) << preName(pre);
        EXPECT_LE(st.residual, 1e-6);
        // Error <= residual * ||A^-1||_inf * max|b| with ||A^-1||_inf ~ 1 / (8 h^2)... use the
        // loose bound 1e-6 * max|b| / lambda_min, lambda_min = lam (the same mode): plus float
        // rounding of p (values <= 1: 6e-8).
        EXPECT_LT(err, 1e-6 * maxAbs(P.rhs) / lam * 4 + 1e-6) << preName(pre);
        EXPECT_LT(std::fabs(lam / lamC - 1.0), (kPi * h) * (kPi * h) / 12.0 * 1.1);
    }
}

// The returned residual is the max-norm residual of the returned p, recomputed here.
TEST(Pressure, ReportedResidualIsHonest) {
    TankProblemDef def;
    def.size = Vec3i(32, 16, 32);
    PoissonProblem P;
    buildTankProblem(def, &P);
    for (Pre pre : kAllPre) {
        for (double tol : {1e-3, 1e-6}) {
            PressureSolver solver;
            PressureSettings s;
            s.preconditioner = pre;
            s.tolerance = tol;
            std::vector<double> p;
            const PressureStats st = solver.solve(P, s, &p);
            const double mine = pressureResidualMax(P, p) / maxAbs(P.rhs);
            double mine2 = 0;
            for (int k = 0; k < P.size.z; ++k)
                for (int j = 0; j < P.size.y; ++j)
                    for (int i = 0; i < P.size.x; ++i)
                        if (P.active[size_t(at(P, i, j, k))])
                            mine2 = std::max(mine2, std::fabs(residualAt(P, p, i, j, k)));
            mine2 /= maxAbs(P.rhs);
            std::printf(
                "tank 32x16x32 %s tol %.0e: %d iterations, reported %.3e, recomputed %.3e\n",
                preName(pre), tol, st.iterations, st.residual, mine2);
            EXPECT_TRUE(st.converged);
            EXPECT_LE(st.residual, tol);
            // The solver's (vectorized) residual kernel against the plain loop here: both in
            // double, different summation order only.
            EXPECT_NEAR(st.residual, mine2, 1e-9 * mine2 + 1e-15);
            EXPECT_NEAR(mine, mine2, 1e-9 * mine2 + 1e-15);
        }
    }
    // Float output: the residual reported is that of the rounded p (it may exceed the double
    // iterate's), and converged follows it.
    {
        PressureSolver solver;
        PressureSettings s;
        std::vector<float> pf;
        const PressureStats st = solver.solve(P, s, &pf);
        const double mine = pressureResidualMax(P, pf) / maxAbs(P.rhs);
        std::printf("float p: %d iterations, reported %.3e, recomputed %.3e, converged %d\n",
                    st.iterations, st.residual, mine, st.converged);
        EXPECT_NEAR(st.residual, mine, 1e-9 * mine);
        EXPECT_EQ(st.converged, st.residual <= s.tolerance);
        EXPECT_LT(st.residual, 1e-5);  // the rounding floor (header): max|p| ~ 10 max|b| here
    }
    // Too few iterations: not converged, and the residual says so.
    PressureSolver solver;
    PressureSettings s;
    s.maxIterations = 2;
    s.preconditioner = Pre::Jacobi;
    std::vector<double> p;
    const PressureStats st = solver.solve(P, s, &p);
    const double mine = pressureResidualMax(P, p) / maxAbs(P.rhs);
    std::printf("2 Jacobi iterations: converged %d, residual %.3e (recomputed %.3e)\n",
                st.converged, st.residual, mine);
    EXPECT_FALSE(st.converged);
    EXPECT_EQ(st.iterations, 2);
    EXPECT_NEAR(st.residual, mine, 1e-6 * mine);
}

TEST(Pressure, EmptyAndZero) {
    PressureSolver solver;
    PressureSettings s;
    PoissonProblem P;
    std::vector<float> p{1.0f};
    PressureStats st = solver.solve(P, s, &p);  // no cells
    EXPECT_TRUE(st.converged);
    EXPECT_EQ(st.iterations, 0);
    EXPECT_TRUE(p.empty());
    P.resize(Vec3i(4, 3, 2));  // cells, none active
    p.assign(24, 5.0f);
    st = solver.solve(P, s, &p);
    EXPECT_TRUE(st.converged);
    EXPECT_EQ(maxAbs(p), 0.0);
    const bool dir[6] = {true, true, true, true, true, true};
    unitBox(Vec3i(5), dir, &P);  // active, zero rhs
    p.assign(125, 3.0f);
    st = solver.solve(P, s, &p);
    EXPECT_TRUE(st.converged);
    EXPECT_EQ(st.iterations, 0);
    EXPECT_EQ(maxAbs(p), 0.0);
    // Mis-sized arrays: refused, flagged.
    P.rhs.resize(3);
    st = solver.solve(P, s, &p);
    EXPECT_FALSE(st.converged);
    EXPECT_TRUE(std::isinf(st.residual));
}

// A closed box full of water: the constants are the null space. The solver projects b to zero
// mean (the reachable part) and returns a zero-mean p whose residual against the projected b
// meets the tolerance. Two components, one touching a Dirichlet cell and one closed, are
// handled apart.
TEST(Pressure, SingularNeumann) {
    TankProblemDef def;
    def.size = Vec3i(24, 12, 24);
    def.closed = true;
    PoissonProblem P;
    buildTankProblem(def, &P);
    double mean = 0;
    int64_t count = 0;
    for (size_t c = 0; c < P.rhs.size(); ++c)
        if (P.active[c]) mean += P.rhs[c], ++count;
    mean /= double(count);
    for (size_t c = 0; c < P.rhs.size(); ++c)
        if (P.active[c]) P.rhs[c] += float(0.1 - mean);  // an incompatible mean of 0.1 on purpose
    for (Pre pre : kAllPre) {
        PressureSolver solver;
        PressureSettings s;
        s.preconditioner = pre;
        std::vector<double> p;
        const PressureStats st = solver.solve(P, s, &p);
        PoissonProblem Q = P;  // the projected problem
        double bm = 0, pm = 0;
        for (size_t c = 0; c < P.rhs.size(); ++c)
            if (P.active[c]) bm += P.rhs[c], pm += p[c];
        bm /= double(count);
        pm /= double(count);
        for (size_t c = 0; c < P.rhs.size(); ++c)
            if (P.active[c]) Q.rhs[c] = float(P.rhs[c] - bm);
        const double res = pressureResidualMax(Q, p) / maxAbs(Q.rhs);
        std::printf(
            "closed tank %s: %d iterations, reported %.3e, recomputed vs projected b %.3e, "
            "mean p %.2e (max |p| %.3f)\n",
            preName(pre), st.iterations, st.residual, res, pm, maxAbs(p));
        EXPECT_TRUE(st.converged) << preName(pre);
        EXPECT_LE(res, 1.5e-6);  // float rounding of the projected b
        EXPECT_LT(std::fabs(pm), 1e-5 * maxAbs(p));
    }
}

// Fractional weights and a one-cell-thick wall (weight 0 across it, the wall cells inactive):
// the two sides are decoupled: a source on one side leaves the other side's p at exactly 0 (the
// other side has Dirichlet cells and b = 0 there), and the solution does not depend on what
// the other side holds.
TEST(Pressure, FractionalWeightsAndThinWall) {
    const Vec3i n(17, 8, 8);
    PoissonProblem P;
    P.resize(n);
    const int wall = 8;
    for (int k = 0; k < n.z; ++k)
        for (int j = 0; j < n.y; ++j)
            for (int i = 0; i < n.x; ++i) {
                const int64_t c = at(P, i, j, k);
                if (i == wall) continue;  // the wall
                P.active[size_t(c)] = 1;
            }
    // Weights: fractional on a band, 1 elsewhere; 0 into the wall. Dirichlet on the top (+y)
    // with theta varying along x.
    for (int k = 0; k < n.z; ++k)
        for (int j = 0; j < n.y; ++j)
            for (int i = 0; i < n.x; ++i) {
                const int64_t c = at(P, i, j, k);
                if (!P.active[size_t(c)]) continue;
                auto act = [&](int ii, int jj, int kk) {
                    return ii >= 0 && jj >= 0 && kk >= 0 && ii < n.x && jj < n.y && kk < n.z &&
                           P.active[size_t(at(P, ii, jj, kk))];
                };
                auto frac = [&](int a, int b, int cc) {
                    return 0.2f + 0.8f * float((a * 7 + b * 3 + cc * 5) % 5) / 4.0f;
                };
                if (act(i + 1, j, k)) P.ax[size_t(c)] = frac(i, j, k);
                if (act(i, j + 1, k)) P.ay[size_t(c)] = frac(j, k, i);
                if (act(i, j, k + 1)) P.az[size_t(c)] = frac(k, i, j);
            }
    for (int k = 0; k < n.z; ++k)
        for (int j = 0; j < n.y; ++j)
            for (int i = 0; i < n.x; ++i) {
                const int64_t c = at(P, i, j, k);
                if (!P.active[size_t(c)]) continue;
                float d = P.ax[size_t(c)] + P.ay[size_t(c)] + P.az[size_t(c)];
                if (i > 0) d += P.ax[size_t(at(P, i - 1, j, k))];
                if (j > 0) d += P.ay[size_t(at(P, i, j - 1, k))];
                if (k > 0) d += P.az[size_t(at(P, i, j, k - 1))];
                if (j == n.y - 1) d += 0.7f / std::max(0.05f, float(i + 1) / float(n.x));
                P.diag[size_t(c)] = d;
                if (i < wall) P.rhs[size_t(c)] = std::sin(0.7f * float(i + 2 * j + 3 * k));
            }
    for (Pre pre : kAllPre) {
        PressureSolver solver;
        PressureSettings s;
        s.preconditioner = pre;
        std::vector<double> p;
        const PressureStats st = solver.solve(P, s, &p);
        double other = 0, mine = 0;
        for (int k = 0; k < n.z; ++k)
            for (int j = 0; j < n.y; ++j)
                for (int i = wall + 1; i < n.x; ++i)
                    other = std::max(other, std::fabs(double(p[size_t(at(P, i, j, k))])));
        mine = pressureResidualMax(P, p) / maxAbs(P.rhs);
        std::printf(
            "thin wall %s: %d iterations, residual %.3e, max |p| beyond the wall %.3e "
            "(max |p| %.3f)\n",
            preName(pre), st.iterations, mine, other, maxAbs(p));
        EXPECT_TRUE(st.converged);
        EXPECT_LE(mine, 1e-6);
        EXPECT_EQ(other, 0.0) << preName(pre);
        // Adding a source beyond the wall changes nothing on this side.
        PoissonProblem Q = P;
        for (int k = 0; k < n.z; ++k)
            for (int j = 0; j < n.y; ++j)
                for (int i = wall + 1; i < n.x; ++i) Q.rhs[size_t(at(Q, i, j, k))] = 0.5f;
        std::vector<double> q;
        solver.solve(Q, s, &q);
        double diff = 0;
        for (int k = 0; k < n.z; ++k)
            for (int j = 0; j < n.y; ++j)
                for (int i = 0; i < wall; ++i)
                    diff = std::max(diff, std::fabs(double(p[size_t(at(P, i, j, k))]) -
                                                    q[size_t(at(P, i, j, k))]));
        std::printf("   change on this side from a source beyond the wall: %.3e\n", diff);
        EXPECT_LT(diff, 2e-6 * maxAbs(p)) << preName(pre);  // two solves, each to 1e-6
    }
}

// Bitwise the same p, iteration count and residual for 1 and 2 threads.
TEST(Pressure, ThreadCountDeterminism) {
    TankProblemDef def;
    def.size = Vec3i(48, 24, 40);
    PoissonProblem P;
    buildTankProblem(def, &P);
    const int saved = threadCount();
    for (Pre pre : kAllPre) {
        std::vector<double> p1, p2;
        PressureSettings s;
        s.preconditioner = pre;
        setThreadCount(1);
        PressureSolver a;
        const PressureStats s1 = a.solve(P, s, &p1);
        setThreadCount(2);
        PressureSolver b;
        const PressureStats s2 = b.solve(P, s, &p2);
        const bool same = p1.size() == p2.size() &&
                          std::memcmp(p1.data(), p2.data(), p1.size() * sizeof(double)) == 0;
        std::printf("%s: 1 thread %d it %.6e, 2 threads %d it %.6e, p bitwise same: %d\n",
                    preName(pre), s1.iterations, s1.residual, s2.iterations, s2.residual, same);
        EXPECT_TRUE(same);
        EXPECT_EQ(s1.iterations, s2.iterations);
        EXPECT_EQ(s1.residual, s2.residual);
    }
    setThreadCount(saved);
}

// The multigrid preconditioner keeps its iteration count as the grid doubles (the tank with
// its free surface, obstacles and cut faces), and beats MIC(0) by a wide margin.
TEST(Pressure, MultigridIterationsScale) {
    int its[2] = {0, 0};
    const Vec3i sizes[2] = {Vec3i(32, 16, 32), Vec3i(64, 32, 64)};
    for (int s = 0; s < 2; ++s) {
        TankProblemDef def;
        def.size = sizes[s];
        PoissonProblem P;
        buildTankProblem(def, &P);
        PressureSolver solver;
        PressureSettings set;
        std::vector<double> p;
        const PressureStats st = solver.solve(P, set, &p);
        its[s] = st.iterations;
        std::printf("tank %dx%dx%d multigrid: %d iterations, residual %.3e\n", sizes[s].x,
                    sizes[s].y, sizes[s].z, st.iterations, st.residual);
        EXPECT_TRUE(st.converged);
        if (s == 1) {
            set.preconditioner = Pre::IncompleteCholesky;
            std::fill(p.begin(), p.end(), 0.0);
            const PressureStats mic = solver.solve(P, set, &p);
            std::printf("tank 64x32x64 MIC(0): %d iterations\n", mic.iterations);
            EXPECT_LT(2 * st.iterations, mic.iterations);
        }
    }
    EXPECT_LE(double(its[1]), 1.2 * its[0]);
    // About a decade per two iterations: 1e-6 in at most 12.
    EXPECT_LE(its[1], 12);
}

// Reuse: a second solve with the same solver from the first's answer converges at once; a solve
// after a size change works.
TEST(Pressure, ReuseAndWarmStart) {
    TankProblemDef def;
    def.size = Vec3i(32, 16, 32);
    PoissonProblem P;
    buildTankProblem(def, &P);
    PressureSolver solver;
    PressureSettings s;
    std::vector<double> p;
    const PressureStats a = solver.solve(P, s, &p);
    const PressureStats b = solver.solve(P, s, &p);
    std::printf("cold %d iterations, warm %d\n", a.iterations, b.iterations);
    EXPECT_TRUE(b.converged);
    EXPECT_EQ(b.iterations, 0);
    def.size = Vec3i(20, 9, 13);
    buildTankProblem(def, &P);
    const PressureStats c = solver.solve(P, s, &p);
    EXPECT_TRUE(c.converged);
    EXPECT_LE(pressureResidualMax(P, p) / maxAbs(P.rhs), 1e-6);
    // Same size, other liquid (the solver clears only what its last solve wrote): the answer is
    // bitwise that of a fresh solver, for each preconditioner, after a closed (singular) tank.
    def.size = Vec3i(24, 12, 20);
    PoissonProblem first, second;
    def.closed = true;
    buildTankProblem(def, &first);
    def.closed = false;
    def.seed = 7;
    buildTankProblem(def, &second);
    for (Pre pre : kAllPre) {
        PressureSettings t;
        t.preconditioner = pre;
        PressureSolver reused, fresh;
        std::vector<double> pa, pb;
        reused.solve(first, t, &pa);
        pa.assign(pa.size(), 0.0);
        const PressureStats sa = reused.solve(second, t, &pa);
        const PressureStats sb = fresh.solve(second, t, &pb);
        EXPECT_EQ(sa.iterations, sb.iterations) << preName(pre);
        EXPECT_TRUE(std::memcmp(pa.data(), pb.data(), pa.size() * sizeof(double)) == 0)
            << preName(pre);
    }
}

// Each preconditioner is a symmetric positive definite operator (CG needs it): for two random
// vectors, r1 . M r2 = r2 . M r1 to float precision, and r . M r > 0. The multigrid cycle keeps
// it through equal smoothing before and after, restriction = prolongation^T and a fixed
// coarsest solve (a W-cycle's second coarse pass included).
TEST(Pressure, PreconditionersAreSymmetric) {
    TankProblemDef def;
    def.size = Vec3i(40, 20, 36);
    PoissonProblem P;
    buildTankProblem(def, &P);
    std::vector<double> r1(P.rhs.size()), r2(P.rhs.size());
    for (size_t c = 0; c < r1.size(); ++c) {
        r1[c] = P.active[c] ? std::sin(0.37 * double(c)) : 0.0;
        r2[c] = P.active[c] ? std::cos(1.91 * double(c) + 0.3) : 0.0;
    }
    for (Pre pre : kAllPre) {
        PressureSolver solver;
        PressureSettings s;
        s.preconditioner = pre;
        std::vector<double> z1, z2;
        solver.applyPreconditioner(P, s, r1, &z1);
        solver.applyPreconditioner(P, s, r2, &z2);
        double a = 0, b = 0, n1 = 0, scale = 0;
        for (size_t c = 0; c < r1.size(); ++c) {
            a += r1[c] * z2[c];
            b += r2[c] * z1[c];
            n1 += r1[c] * z1[c];
            scale += std::fabs(r1[c] * z2[c]);
        }
        std::printf("%s: r1.Mr2 = %.9e, r2.Mr1 = %.9e (relative difference %.2e), r1.Mr1 = %.4e\n",
                    preName(pre), a, b, std::fabs(a - b) / scale, n1);
        // Float vectors inside: ~1e-7 of the terms' magnitudes; an unsymmetric cycle (one sweep
        // fewer after than before) misses by far more than 1e-4 (checked by hand).
        EXPECT_LT(std::fabs(a - b), 1e-4 * std::max(std::fabs(a), std::fabs(b))) << preName(pre);
        EXPECT_GT(n1, 0.0);
    }
}

// Two components in one box, split by a solid wall: the left one closed (singular), the right
// one under air. The left gets zero mean and the projected b; the right is the same as when
// solved alone.
TEST(Pressure, ClosedAndOpenComponents) {
    const Vec3i n(16, 8, 8);
    PoissonProblem P;
    P.resize(n);
    const int wall = 7;
    for (int k = 0; k < n.z; ++k)
        for (int j = 0; j < n.y; ++j)
            for (int i = 0; i < n.x; ++i)
                if (i != wall) P.active[size_t(at(P, i, j, k))] = 1;
    for (int k = 0; k < n.z; ++k)
        for (int j = 0; j < n.y; ++j)
            for (int i = 0; i < n.x; ++i) {
                const int64_t c = at(P, i, j, k);
                if (!P.active[size_t(c)]) continue;
                auto act = [&](int ii, int jj, int kk) {
                    return ii >= 0 && jj >= 0 && kk >= 0 && ii < n.x && jj < n.y && kk < n.z &&
                           P.active[size_t(at(P, ii, jj, kk))];
                };
                if (act(i + 1, j, k)) P.ax[size_t(c)] = 1;
                if (act(i, j + 1, k)) P.ay[size_t(c)] = 1;
                if (act(i, j, k + 1)) P.az[size_t(c)] = 1;
            }
    for (int k = 0; k < n.z; ++k)
        for (int j = 0; j < n.y; ++j)
            for (int i = 0; i < n.x; ++i) {
                const int64_t c = at(P, i, j, k);
                if (!P.active[size_t(c)]) continue;
                float d = P.ax[size_t(c)] + P.ay[size_t(c)] + P.az[size_t(c)];
                if (i > 0) d += P.ax[size_t(at(P, i - 1, j, k))];
                if (j > 0) d += P.ay[size_t(at(P, i, j - 1, k))];
                if (k > 0) d += P.az[size_t(at(P, i, j, k - 1))];
                if (i > wall && j == n.y - 1) d += 1.0f / 0.3f;  // air above the right part only
                P.diag[size_t(c)] = d;
                P.rhs[size_t(c)] = std::cos(0.9f * float(i * 3 + j * 5 + k * 7)) + 0.2f;
            }
    PressureSolver solver;
    PressureSettings s;
    std::vector<double> p;
    const PressureStats st = solver.solve(P, s, &p);
    // Projected b: the left part's mean removed.
    PoissonProblem Q = P;
    double mean = 0, pmean = 0;
    int count = 0;
    for (int k = 0; k < n.z; ++k)
        for (int j = 0; j < n.y; ++j)
            for (int i = 0; i < wall; ++i) {
                mean += P.rhs[size_t(at(P, i, j, k))];
                pmean += p[size_t(at(P, i, j, k))];
                ++count;
            }
    mean /= count;
    pmean /= count;
    for (int k = 0; k < n.z; ++k)
        for (int j = 0; j < n.y; ++j)
            for (int i = 0; i < wall; ++i) Q.rhs[size_t(at(Q, i, j, k))] -= float(mean);
    const double res = pressureResidualMax(Q, p) / maxAbs(Q.rhs);
    // The right part alone.
    PoissonProblem R = P;
    for (int k = 0; k < n.z; ++k)
        for (int j = 0; j < n.y; ++j)
            for (int i = 0; i <= wall; ++i) {
                const size_t c = size_t(at(R, i, j, k));
                R.active[c] = 0;
                R.rhs[c] = R.diag[c] = R.ax[c] = R.ay[c] = R.az[c] = 0;
            }
    std::vector<double> q;
    solver.solve(R, s, &q);
    double diff = 0;
    for (int k = 0; k < n.z; ++k)
        for (int j = 0; j < n.y; ++j)
            for (int i = wall + 1; i < n.x; ++i)
                diff = std::max(diff,
                                std::fabs(p[size_t(at(P, i, j, k))] - q[size_t(at(P, i, j, k))]));
    std::printf(
        "closed + open: %d iterations, residual vs projected b %.3e, left mean p %.2e, "
        "right part vs alone %.2e (max |p| %.3f)\n",
        st.iterations, res, pmean, diff, maxAbs(p));
    EXPECT_TRUE(st.converged);
    EXPECT_LE(res, 1.1e-6);
    EXPECT_LT(std::fabs(pmean), 1e-9 * maxAbs(p));
    EXPECT_LT(diff, 1e-5 * maxAbs(p));  // two solves, each to 1e-6 in the residual
}

// A dam-break shape (a column plus a floor layer under air): the components search must find
// the air terms of long x-runs that joined other runs first (a run's Dirichlet flag lives on its
// root); treating this system as singular would wreck it.
TEST(Pressure, DamBreakShape) {
    const Vec3i n(32, 16, 32);
    PoissonProblem P;
    P.resize(n);
    auto liquid = [&](int i, int j, int k) {
        return i >= 0 && j >= 0 && k >= 0 && i < n.x && j < n.y && k < n.z && (i < 10 || j < 3);
    };
    for (int k = 0; k < n.z; ++k)
        for (int j = 0; j < n.y; ++j)
            for (int i = 0; i < n.x; ++i) {
                const int64_t c = at(P, i, j, k);
                if (!liquid(i, j, k)) continue;
                P.active[size_t(c)] = 1;
                float d = 0;
                const int nb[6][3] = {{1, 0, 0},  {-1, 0, 0}, {0, 1, 0},
                                      {0, -1, 0}, {0, 0, 1},  {0, 0, -1}};
                for (auto& o : nb) {
                    const int ii = i + o[0], jj = j + o[1], kk = k + o[2];
                    const bool inside =
                        ii >= 0 && jj >= 0 && kk >= 0 && ii < n.x && jj < n.y && kk < n.z;
                    if (!inside) continue;                  // the tank's walls: Neumann
                    d += liquid(ii, jj, kk) ? 1.0f : 2.0f;  // air: theta = 0.5
                }
                P.diag[size_t(c)] = d;
                if (liquid(i + 1, j, k)) P.ax[size_t(c)] = 1;
                if (liquid(i, j + 1, k)) P.ay[size_t(c)] = 1;
                if (liquid(i, j, k + 1)) P.az[size_t(c)] = 1;
                P.rhs[size_t(c)] = j == 0 ? 1.0f : 0.0f;  // a gravity impulse into the floor
            }
    for (Pre pre : {Pre::Multigrid, Pre::IncompleteCholesky}) {
        PressureSolver solver;
        PressureSettings s;
        s.preconditioner = pre;
        std::vector<double> p;
        const PressureStats st = solver.solve(P, s, &p);
        std::printf("dam break %s: %d iterations, residual %.3e\n", preName(pre), st.iterations,
                    st.residual);
        EXPECT_TRUE(st.converged);
        EXPECT_LE(pressureResidualMax(P, p) / maxAbs(P.rhs), 1e-6);
        if (pre == Pre::Multigrid) {
            EXPECT_LE(st.iterations, 14);
        }
    }
}

// The solver's vectorized operator kernel (four double lanes per row, float inputs) against a
// plain loop: A d for a rough d on the tank, cut faces and ghost terms included, on every row
// length (the tank's rows start and end anywhere: the kernels' scalar tails run too).
TEST(Pressure, OperatorKernelMatchesPlainLoop) {
    TankProblemDef def;
    def.size = Vec3i(37, 19, 23);  // odd sizes: rows of every length mod 4
    PoissonProblem P;
    buildTankProblem(def, &P);
    std::vector<float> d(P.rhs.size());
    for (size_t c = 0; c < d.size(); ++c) d[c] = float(std::sin(0.77 * double(c)) * 3.0);
    PressureSolver solver;
    std::vector<double> q;
    solver.applyOperator(P, d, &q);
    // Plain reference: residualAt with b = 0 is -(A d).
    PoissonProblem Z = P;
    std::fill(Z.rhs.begin(), Z.rhs.end(), 0.0f);
    double worst = 0, scale = 0;
    for (int k = 0; k < P.size.z; ++k)
        for (int j = 0; j < P.size.y; ++j)
            for (int i = 0; i < P.size.x; ++i) {
                const size_t c = size_t(at(P, i, j, k));
                if (!P.active[c]) {
                    EXPECT_EQ(q[c], 0.0);
                    continue;
                }
                const double ref = -residualAt(Z, d, i, j, k);
                worst = std::max(worst, std::fabs(q[c] - ref));
                scale = std::max(scale, std::fabs(ref));
            }
    std::printf("operator kernel vs plain loop: max difference %.3e (max |A d| %.3f)\n", worst,
                scale);
    EXPECT_LT(worst, 1e-12 * scale);  // exact float products summed in double: order only
}

}  // namespace
}  // namespace corrode
