#pragma once
// The fluid's pressure projection solve (paper section 3): A p = b for a symmetric positive
// (semi)definite 7-point system on a box of cells.
//
// Method: conjugate gradients preconditioned by one geometric multigrid cycle (McAdams, Sifakis,
// Teran 2010, "A parallel multigrid Poisson solver for fluids simulation on large grids"). The
// cycle is kept symmetric positive definite so CG stays CG: damped Jacobi (omega 0.8), two
// sweeps before and two after each coarse correction, restriction = the transpose of the
// prolongation (piecewise constant: each child takes its parent's value), a fixed number of
// symmetric Gauss-Seidel pairs on the coarsest level, and below the finest level two coarse
// corrections per level (a W-cycle: the piecewise-constant transfer needs it to keep the
// iteration count flat as levels are added). Coarse levels halve each axis (odd sizes round up)
// until a level has at most 64 unknowns; a coarse cell is active when any of its eight
// children is; a coarse face weight is half the sum of the fine face weights over the coarse
// face (the doubled spacing), and the Dirichlet (ghost-fluid) part of each child's diagonal is
// carried the same way, so fractional faces (Batty, Bertails, Bridson 2007) and free surfaces
// shape the coarse operators too. Bridson's MIC(0) (Fluid Simulation for Computer Graphics, 2nd
// ed., section 5.4; serial) and plain Jacobi are kept as options for comparison.
//
// Precision: the iterate, b and the residual are double; the search direction, the multigrid's
// vectors and the operator's coefficients are float; dot products and norms accumulate in
// double. An active cell needs diag > 0 (finite); one without is treated as inactive (p = 0).
// Non-finite or negative face weights count as 0.
//
// Stopping rule: max_i |b - A p|_i <= tolerance * max_i |b_i| (relative residual in the max
// norm), checked on the true residual recomputed in double from the iterate.
//
// Singular systems: a connected group of active cells (connected through faces of nonzero
// weight) that touches no Dirichlet term (diag equal to the sum of its face weights, within a
// relative 1e-5; for example a closed box full of water) has the constants as its null space.
// For each such component the solver removes the mean of b over the component (the part of b
// A cannot reach), keeps the iterate at zero mean there, and measures the residual against the
// projected b. The returned p then has zero mean on every such component.
//
// Determinism: dot products and norms are accumulated in double per fixed chunk of rows and
// combined in chunk order, so results are bitwise the same for any thread count.

#include <cstdint>
#include <memory>
#include <vector>

#include "core/math.h"

namespace corrode {

// A symmetric positive (semi)definite 7-point system on a box of cells, x fastest
// (index i + nx * (j + ny * k)).
struct PoissonProblem {
    Vec3i size{0};                // cells
    std::vector<uint8_t> active;  // 1 = an unknown (a liquid cell); 0 = not solved (air or solid),
                                  // its p is 0 and ignored
    std::vector<float> diag;  // A_ii (> 0 for active cells): sum of face weights plus ghost-fluid
                              // terms (weight / theta) for air neighbours
    std::vector<float> ax, ay, az;  // face weights to the +x/+y/+z neighbour: A(i, i+x) = -ax[i]; 0
                                    // unless both cells are active
    std::vector<float> rhs;  // b (for the fluid: -divergence scaled the same way as the weights)
    void resize(Vec3i s);    // sizes every array, zero-filled
    int64_t cellCount() const { return int64_t(size.x) * size.y * size.z; }
};

struct PressureSettings {
    double tolerance =
        1e-6;  // stop when max|b - A p| <= tolerance * max|b| (relative residual, max norm)
    int maxIterations = 200;  // CG iterations at most
    enum class Preconditioner { Multigrid, IncompleteCholesky, Jacobi };
    Preconditioner preconditioner = Preconditioner::Multigrid;
};

struct PressureStats {
    int iterations = 0;  // CG iterations done
    double residual =
        0;  // max|b - A p| / max|b| of the returned p (b projected on singular components)
    bool converged = false;  // residual <= tolerance
};

// Holds the scratch vectors and the multigrid hierarchy; reuse it step to step (no allocation
// when the size is unchanged).
class PressureSolver {
public:
    PressureSolver();
    ~PressureSolver();
    PressureSolver(PressureSolver&&) noexcept;
    PressureSolver& operator=(PressureSolver&&) noexcept;

    // p: initial guess in, solution out (size = cell count; inactive entries set to 0; resized
    // when its size is wrong, then the guess is 0). Never throws; a solve that does not reach
    // the tolerance returns converged = false with its residual. Inputs whose arrays do not
    // match the size return converged = false with residual = infinity and p zeroed.
    //
    // Float p and the stopping rule: the solver iterates in double until its iterate meets the
    // tolerance, then rounds it to float. Rounding alone leaves a residual of about
    // 1e-7 * max(diag) * max|p| (float's relative precision), which exceeds 1e-6 * max|b| where
    // p is large next to b (a deep hydrostatic tank: max|p| ~ depth in cells * max|b|). The
    // returned residual is always that of the returned p, and converged says whether it meets
    // the tolerance; callers that need the tolerance met whatever the depth use the double
    // overload (same iterations, same cost but the conversion).
    PressureStats solve(const PoissonProblem& problem, const PressureSettings& settings,
                        std::vector<float>* p);
    PressureStats solve(const PoissonProblem& problem, const PressureSettings& settings,
                        std::vector<double>* p);

    // z = M^-1 r: one application of the preconditioner `settings` names, on the unknowns of
    // `problem` (z is 0 elsewhere). For tests and diagnostics (M must be symmetric positive
    // definite on the space CG works in: r projected to zero mean on singular components).
    void applyPreconditioner(const PoissonProblem& problem, const PressureSettings& settings,
                             const std::vector<double>& r, std::vector<double>* z);

    // q = A d with the solver's own (vectorized) operator kernel, on the unknowns of `problem`
    // (q is 0 elsewhere); for tests against a plain loop.
    void applyOperator(const PoissonProblem& problem, const std::vector<float>& d,
                       std::vector<double>* q);

    struct Impl;

private:
    std::unique_ptr<Impl> mImpl;
};

// max_i |b - A p|_i over active cells, in double (b as given, no projection); for tests and
// diagnostics.
double pressureResidualMax(const PoissonProblem& problem, const std::vector<float>& p);
double pressureResidualMax(const PoissonProblem& problem, const std::vector<double>& p);

}  // namespace corrode
