#pragma once
// The corrosion pipelines of levelset_bench.cpp (Corrode) and openvdb_bench.cpp (OpenVDB) as
// plain functions, with the accuracy measures their benchmarks report beside the time and the
// agreement test asserts (tests: bench/openvdb_agreement_test.cpp). Both start from the same
// field (bench_shapes.h startField) and move the surface with the same speed, N steps of the same
// dt:
//   Corrode: advectNormal (WENO5 + TVD-RK3, its CFL sub-steps, re-tracking when due) and one
//            reinitialize per step.
//   OpenVDB: LevelSetAdvection (HJWENO5, TVD-RK3) with the velocity -F n (normals of the current
//            surface, each step); its advect() already
//            renormalises the band after each sub-step (its tracker, first order, one pass), so
//            nothing is run after it.

#include <vector>

#include <openvdb/openvdb.h>

#include "bench_shapes.h"

namespace corrode::bench {

// Speed: the spatially varying corrosionSpeed (the benchmarks' work), or the constant kSpeedF0
// (a sphere then has an analytic radius r0 - F0 t).
enum class Speed { Varying, Constant };

// Accuracy of a field after the steps, in cells (h = voxel size):
struct Accuracy {
    double radiusError = 0.0;  // mean distance of the zero crossings from the centre, minus the
                               // analytic radius (sphere with constant speed only; else 0)
    double eikonalMean = 0.0;  // mean of | |grad phi| - 1 | over band cells 1..2 cells from the
                               // surface (central differences)
    double eikonalP95 = 0.0;   // its 95th percentile
};

// Phi on Corrode's grid after `steps` steps: Corrode's own, or OpenVDB's copied back at the same
// voxels (cells outside its band read +-background).
ScalarGrid runCorrode(Shape s, int resolution, Speed speed, int steps);
ScalarGrid runOpenVdb(Shape s, int resolution, Speed speed, int steps);

// An OpenVDB level set read back at Corrode's cells (voxel (i, j, k) = cell (i, j, k)).
ScalarGrid vdbToGrid(const openvdb::FloatGrid& grid, const GridShape& shape);

Accuracy measureAccuracy(const ScalarGrid& phi, Shape s, Speed speed, int steps);
// Largest |phi_a - phi_b| (cells) over the cells where either is within one cell of the surface.
double surfaceDifference(const ScalarGrid& a, const ScalarGrid& b);

}  // namespace corrode::bench
