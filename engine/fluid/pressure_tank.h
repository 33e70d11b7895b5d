#pragma once
// The pressure solver's test and benchmark problem: a half-full tank with a sloped free surface
// and obstacles, as a PoissonProblem (shared by tests/engine/fluid/pressure_test.cpp and
// bench/fluid_pressure_bench.cpp, so both solve the same system).
//
// Cells are unit cubes in index space. Liquid fills the cells below the plane
// y = 0.5 ny + 0.08 (x - nx/2) (ghost-fluid theta varies along x); the box's walls and floor are
// solid (Neumann), the air above is Dirichlet p = 0 through the ghost-fluid term weight / theta
// (theta clamped to >= 0.05). A box obstacle (solid cells) sits inside the liquid; a sphere
// obstacle cuts faces fractionally (open fraction clamp(phi_sphere(face) + 0.5, 0, 1), Batty et al.
// 2007 style), and cells whose centre is inside it are solid. The right-hand side is minus the
// weighted divergence of a face velocity field: a downward impulse plus deterministic noise.

#include <cstdint>

#include "fluid/pressure.h"

namespace corrode {

struct TankProblemDef {
    Vec3i size{64, 32, 64};  // cells
    bool unitWeights =
        false;  // every open face weight 1 (no sphere cut fractions; the sphere's cells stay solid)
    uint32_t seed = 1;    // velocity noise
    bool closed = false;  // no air: the tank full to the lid (a singular, all-Neumann system)
};

void buildTankProblem(const TankProblemDef& def, PoissonProblem* problem);

}  // namespace corrode
