#pragma once
// Fluid set-ups shared by the tests and the benchmarks (engine-level, no World).

#include <functional>
#include <vector>

#include "fluid/fluid.h"

namespace corrode {

struct FluidScene {
    FluidConfig config;
    FluidSettings settings;
    std::vector<std::function<float(const Vec3&)>> liquid;  // initial liquid shapes (fluid frame)
};

// Signed distance to an axis-aligned box [lo, hi] (m; < 0 inside).
float boxDistance(const Vec3& p, const Vec3& lo, const Vec3& hi);

// Martin and Moyce's dam break: a column of width a and height 2a (n^2 = 2) in the -x corner of
// a closed tank of `resolution` cells whose x extent is `lengthInColumns` a; `columnCells` cells
// across a. Walls free-slip.
FluidScene damBreakScene(const Vec3i& resolution, int columnCells, float a = 0.1f);

// A closed tank of `resolution` cells (spacing h) filled to `fill` (0..1) of its height.
FluidScene tankScene(const Vec3i& resolution, float h, float fill);

}  // namespace corrode
