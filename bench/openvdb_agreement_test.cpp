// The benchmarks' two pipelines do the same work and give the same answer (issue 30): 40 steps
// of a sphere shrinking at a constant speed, Corrode's and OpenVDB's (bench/levelset_pipelines.h),
// at 128^3, each within 0.2 cell of the analytic radius r0 - F t, and their surfaces within 0.2 cell of
// each other; their eikonal errors are printed beside.
#include <gtest/gtest.h>

#include <cmath>
#include <cstdio>

#include "levelset_pipelines.h"

namespace corrode::bench {
namespace {

TEST(OpenVdbAgreement, FortyStepsOfAShrinkingSphere) {
    const int res = 128, steps = 40;
    const ScalarGrid ours = runCorrode(Shape::Sphere, res, Speed::Constant, steps);
    const ScalarGrid vdb = runOpenVdb(Shape::Sphere, res, Speed::Constant, steps);
    const Accuracy a = measureAccuracy(ours, Shape::Sphere, Speed::Constant, steps);
    const Accuracy b = measureAccuracy(vdb, Shape::Sphere, Speed::Constant, steps);
    const double diff = surfaceDifference(ours, vdb);
    std::printf("[agreement] %d^3, %d steps: radius error Corrode %+.3f cells, OpenVDB %+.3f; "
                "eikonal mean / p95 Corrode %.4f / %.4f, OpenVDB %.4f / %.4f; surfaces differ by "
                "at most %.3f cells\n",
                res, steps, a.radiusError, b.radiusError, a.eikonalMean, a.eikonalP95, b.eikonalMean,
                b.eikonalP95, diff);
    EXPECT_LT(std::abs(a.radiusError), 0.2);
    EXPECT_LT(std::abs(b.radiusError), 0.2);
    EXPECT_LT(diff, 0.2);
}

TEST(OpenVdbAgreement, TheBenchmarksVaryingSpeedOnTheBlobs) {
    // No analytic answer here: the two libraries' surfaces after 10 steps of the benchmarks' own
    // work stay within 0.4 cell of each other (observed 0.32 at 64^3, at the seams between the
    // balls, where the union's kinks make the two schemes' upwinding differ).
    const int res = 64, steps = 10;
    const ScalarGrid ours = runCorrode(Shape::Blobs, res, Speed::Varying, steps);
    const ScalarGrid vdb = runOpenVdb(Shape::Blobs, res, Speed::Varying, steps);
    const double diff = surfaceDifference(ours, vdb);
    std::printf("[agreement] blobs %d^3, %d steps of the varying speed: surfaces differ by at most "
                "%.3f cells\n", res, steps, diff);
    EXPECT_LT(diff, 0.4);
}

}  // namespace
}  // namespace corrode::bench
