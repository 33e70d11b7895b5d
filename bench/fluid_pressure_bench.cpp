// The fluid's pressure solve against OpenVDB 10's tools::poisson and Eigen 3.4's
// ConjugateGradient, on the half-full tank of engine/fluid/pressure_tank.h (sloped free surface,
// a box obstacle, a sphere obstacle cutting faces fractionally, the divergence of a downward
// impulse plus noise), solved to a relative max-norm residual of 1e-6.
//
//   BM_Pressure_Corrode/64, /128      Corrode's MGPCG, 64x32x64 and 128x64x128, cut-face weights
//   BM_Pressure_Corrode_MIC/64        Corrode with its MIC(0) preconditioner (same problem)
//   BM_Pressure_Eigen/64              Eigen CG + IncompleteCholesky<double>, the identical matrix
//   BM_Pressure_CorrodeUnit/64        Corrode on the unit-weight tank (every open face weight 1)
//   BM_Pressure_OpenVDB/64            OpenVDB poisson (IC-preconditioned CG) on that unit tank
//
// OpenVDB's Laplacian has unit off-diagonals, so it gets the unit-weight version of the tank: the
// same cells, the ghost-fluid terms added by its boundary op (the cell's Dirichlet part split
// over its exterior neighbours), Neumann at solids. Each timed iteration is a whole solve from a
// zero guess, setup included (Corrode's hierarchy, OpenVDB's index tree, matrix and
// preconditioner, Eigen's factorization; Eigen's matrix assembly is outside the timing). Every
// benchmark reports `iterations` and `residual`: max|b - A p| / max|b| recomputed here in double
// from the returned p. Eigen stops on the 2-norm residual: its tolerance is lowered (factors of
// 2 from 1e-6, found once before timing) until the max-norm residual is <= 1e-6 (`eigen_tol`).
// Eigen runs on one thread (no OpenMP in this build); OpenVDB on TBB's threads; Corrode on the
// engine's pool (CORRODE_BENCH_THREADS).
#include <benchmark/benchmark.h>

#include <openvdb/openvdb.h>
#include <openvdb/tools/PoissonSolver.h>
#include <Eigen/IterativeLinearSolvers>
#include <Eigen/Sparse>
#include <algorithm>
#include <cmath>
#include <vector>

#include "core/parallel.h"
#include "fluid/pressure.h"
#include "fluid/pressure_tank.h"

namespace {

using corrode::PoissonProblem;
using corrode::PressureSettings;
using corrode::PressureSolver;
using corrode::Vec3i;

constexpr double kTolerance = 1e-6;

PoissonProblem tank(int res, bool unit) {
    corrode::TankProblemDef def;
    def.size = Vec3i(res, res / 2, res);
    def.unitWeights = unit;
    PoissonProblem P;
    corrode::buildTankProblem(def, &P);
    return P;
}

double maxAbsRhs(const PoissonProblem& P) {
    double m = 0;
    for (float v : P.rhs) m = std::max(m, std::fabs(double(v)));
    return m;
}

void runCorrode(benchmark::State& state, bool unit, PressureSettings::Preconditioner pc) {
    const PoissonProblem P = tank(int(state.range(0)), unit);
    PressureSolver solver;
    PressureSettings settings;
    settings.tolerance = kTolerance;
    settings.preconditioner = pc;
    std::vector<double> p;
    corrode::PressureStats st = solver.solve(P, settings, &p);  // sizes the scratch (a first frame)
    const int64_t aloneBefore = corrode::parallelJobsRunAlone();
    for (auto _ : state) {
        std::fill(p.begin(), p.end(), 0.0);
        st = solver.solve(P, settings, &p);
        benchmark::DoNotOptimize(p.data());
    }
    state.counters["iterations"] = st.iterations;
    state.counters["residual"] = corrode::pressureResidualMax(P, p) / maxAbsRhs(P);
    state.counters["converged"] = st.converged ? 1 : 0;
    // Parallel jobs per solve that the pool ran on the calling thread alone (its judgement that
    // the workers did not pay, core/parallel.cpp): 0 on a quiet machine means every pass ran on
    // all threads.
    state.counters["jobs_alone"] = double(corrode::parallelJobsRunAlone() - aloneBefore) /
                                   double(std::max<int64_t>(1, state.iterations()));
}

void BM_Pressure_Corrode(benchmark::State& state) {
    runCorrode(state, false, PressureSettings::Preconditioner::Multigrid);
}
void BM_Pressure_Corrode_MIC(benchmark::State& state) {
    runCorrode(state, false, PressureSettings::Preconditioner::IncompleteCholesky);
}
void BM_Pressure_CorrodeUnit(benchmark::State& state) {
    runCorrode(state, true, PressureSettings::Preconditioner::Multigrid);
}

// ---- Eigen ----

struct EigenSystem {
    Eigen::SparseMatrix<double, Eigen::RowMajor> A;
    Eigen::VectorXd b;
    std::vector<int64_t> cellOf;  // unknown -> cell
};

EigenSystem eigenSystem(const PoissonProblem& P) {
    EigenSystem s;
    const Vec3i n = P.size;
    std::vector<int64_t> id(P.active.size(), -1);
    for (size_t c = 0; c < P.active.size(); ++c)
        if (P.active[c]) {
            id[c] = int64_t(s.cellOf.size());
            s.cellOf.push_back(int64_t(c));
        }
    std::vector<Eigen::Triplet<double>> t;
    t.reserve(s.cellOf.size() * 7);
    s.b.resize(Eigen::Index(s.cellOf.size()));
    const int64_t sx = 1, sy = n.x, sz = int64_t(n.x) * n.y;
    for (size_t u = 0; u < s.cellOf.size(); ++u) {
        const int64_t c = s.cellOf[u];
        const int i = int(c % n.x), j = int((c / n.x) % n.y), k = int(c / sz);
        t.emplace_back(int(u), int(u), P.diag[size_t(c)]);
        s.b[Eigen::Index(u)] = P.rhs[size_t(c)];
        auto link = [&](bool inside, int64_t nb, float w) {
            if (inside && w != 0.0f && id[size_t(nb)] >= 0)
                t.emplace_back(int(u), int(id[size_t(nb)]), -double(w));
        };
        link(i + 1 < n.x, c + sx, P.ax[size_t(c)]);
        link(i > 0, c - sx, i > 0 ? P.ax[size_t(c - sx)] : 0.0f);
        link(j + 1 < n.y, c + sy, P.ay[size_t(c)]);
        link(j > 0, c - sy, j > 0 ? P.ay[size_t(c - sy)] : 0.0f);
        link(k + 1 < n.z, c + sz, P.az[size_t(c)]);
        link(k > 0, c - sz, k > 0 ? P.az[size_t(c - sz)] : 0.0f);
    }
    s.A.resize(Eigen::Index(s.cellOf.size()), Eigen::Index(s.cellOf.size()));
    s.A.setFromTriplets(t.begin(), t.end());
    return s;
}

using EigenCG =
    Eigen::ConjugateGradient<Eigen::SparseMatrix<double, Eigen::RowMajor>,
                             Eigen::Lower | Eigen::Upper, Eigen::IncompleteCholesky<double>>;

double eigenResidual(const PoissonProblem& P, const EigenSystem& s, const Eigen::VectorXd& x) {
    std::vector<double> p(P.active.size(), 0.0);
    for (size_t u = 0; u < s.cellOf.size(); ++u) p[size_t(s.cellOf[u])] = x[Eigen::Index(u)];
    return corrode::pressureResidualMax(P, p) / maxAbsRhs(P);
}

void BM_Pressure_Eigen(benchmark::State& state) {
    const PoissonProblem P = tank(int(state.range(0)), false);
    const EigenSystem s = eigenSystem(P);
    EigenCG cg;
    cg.setMaxIterations(2000);
    double tol = kTolerance;
    Eigen::VectorXd x;
    for (int tries = 0; tries < 20; ++tries) {  // the 2-norm tolerance that meets the max norm
        cg.setTolerance(tol);
        cg.compute(s.A);
        x = cg.solve(s.b);
        if (eigenResidual(P, s, x) <= kTolerance) break;
        tol *= 0.5;
    }
    for (auto _ : state) {
        cg.compute(s.A);
        x = cg.solve(s.b);
        benchmark::DoNotOptimize(x.data());
    }
    state.counters["iterations"] = double(cg.iterations());
    state.counters["residual"] = eigenResidual(P, s, x);
    state.counters["eigen_tol"] = tol;
}

// ---- OpenVDB ----

// Adds the cell's Dirichlet (ghost-fluid) part of the diagonal, split evenly over its exterior
// neighbours, and nothing else: solids and the box's walls are Neumann. OpenVDB's Laplacian is
// the negative of ours (diagonal -count), hence the subtraction.
struct TankBoundaryOp {
    const std::vector<double>* share;  // per cell: Dirichlet part / exterior neighbour count
    Vec3i n;
    void operator()(const openvdb::Coord& ijk, const openvdb::Coord&, double&,
                    double& diagonal) const {
        diagonal -= (*share)[size_t(ijk.x() + int64_t(n.x) * (ijk.y() + int64_t(n.y) * ijk.z()))];
    }
};

void BM_Pressure_OpenVDB(benchmark::State& state) {
    openvdb::initialize();
    const PoissonProblem P = tank(int(state.range(0)), true);
    const Vec3i n = P.size;
    auto at = [&](int i, int j, int k) {
        return size_t(i + int64_t(n.x) * (j + int64_t(n.y) * k));
    };
    auto act = [&](int i, int j, int k) {
        return i >= 0 && j >= 0 && k >= 0 && i < n.x && j < n.y && k < n.z && P.active[at(i, j, k)];
    };
    std::vector<double> share(P.active.size(), 0.0);
    openvdb::DoubleTree source(0.0);
    for (int k = 0; k < n.z; ++k)
        for (int j = 0; j < n.y; ++j)
            for (int i = 0; i < n.x; ++i) {
                if (!act(i, j, k)) continue;
                const size_t c = at(i, j, k);
                int inner = 0;
                const int nb[6][3] = {{1, 0, 0},  {-1, 0, 0}, {0, 1, 0},
                                      {0, -1, 0}, {0, 0, 1},  {0, 0, -1}};
                for (auto& o : nb) inner += act(i + o[0], j + o[1], k + o[2]) ? 1 : 0;
                share[c] = (double(P.diag[c]) - inner) / double(6 - inner > 0 ? 6 - inner : 1);
                source.setValueOn(openvdb::Coord(i, j, k), -double(P.rhs[c]));  // L p = -b, L = -A
            }
    TankBoundaryOp op{&share, n};
    openvdb::math::pcg::State result;
    std::vector<double> p(P.active.size(), 0.0);
    auto solveOnce = [&]() {
        openvdb::math::pcg::State st = openvdb::math::pcg::terminationDefaults<double>();
        st.iterations = 2000;
        st.relativeError = kTolerance;
        st.absoluteError = 0.0;
        openvdb::util::NullInterrupter interrupter;
        openvdb::DoubleTree::Ptr x =
            openvdb::tools::poisson::solveWithBoundaryConditionsAndPreconditioner<
                openvdb::math::pcg::IncompleteCholeskyPreconditioner<
                    openvdb::tools::poisson::LaplacianMatrix>>(source, op, st, interrupter,
                                                               /*staggered=*/true);
        result = st;
        return x;
    };
    openvdb::DoubleTree::Ptr x = solveOnce();
    for (auto _ : state) {
        x = solveOnce();
        benchmark::DoNotOptimize(x.get());
    }
    for (auto it = x->cbeginValueOn(); it; ++it) {
        const openvdb::Coord c = it.getCoord();
        p[at(c.x(), c.y(), c.z())] = *it;
    }
    state.counters["iterations"] = result.iterations;
    state.counters["residual"] = corrode::pressureResidualMax(P, p) / maxAbsRhs(P);
    state.counters["converged"] = result.success ? 1 : 0;
}

}  // namespace

BENCHMARK(BM_Pressure_Corrode)->Arg(64)->Arg(128)->Unit(benchmark::kMillisecond)->UseRealTime();
BENCHMARK(BM_Pressure_Corrode_MIC)->Arg(64)->Unit(benchmark::kMillisecond)->UseRealTime();
BENCHMARK(BM_Pressure_Eigen)->Arg(64)->Unit(benchmark::kMillisecond)->UseRealTime();
BENCHMARK(BM_Pressure_CorrodeUnit)->Arg(64)->Unit(benchmark::kMillisecond)->UseRealTime();
BENCHMARK(BM_Pressure_OpenVDB)->Arg(64)->Unit(benchmark::kMillisecond)->UseRealTime();
