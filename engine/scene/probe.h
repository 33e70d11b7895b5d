#pragma once
// Probes: a field sampled along a line of points in the world, for plots and tests
// (`corrode run --probe FIELD:x0,y0,z0:x1,y1,z1:N`).
//
// Each point p (world, m) is sampled in one body: the first body (in bodies() order) whose level
// set holds p inside (phi < 0), else the first body. The value is read through the body's pose
// (local = pose.toLocal(p)) by trilinear interpolation of the cell-centred grid, clamped at the
// grid's border:
//   phi      signed distance, m, world units (the local value times the pose scale); beyond the
//            narrow band it is clamped to +-band width (LevelSet convention)
//   density      kg/m^3
//   acid         [HCl], mol/m^3 (non-zero only in the acid film just outside the surface)
//   temperature  K

#include <string>
#include <vector>

#include "core/math.h"
#include "world.h"

namespace corrode {

// Phi, Density, Acid, Temperature: the solids' grids (the first body whose solid holds the point,
// else the first body). The fluid's (NaN without a fluid): U, V, W (m/s, world axes), Pressure
// (Pa), LiquidPhi (m, < 0 in the liquid), LiquidTemperature (K), LiquidAcid (mol/m^3),
// Sediment (kg/m^3).
enum class ProbeField { Phi, Density, Acid, Temperature, U, V, W, Pressure, LiquidPhi, LiquidTemperature, LiquidAcid, Sediment };
inline bool isFluidField(ProbeField f) { return f >= ProbeField::U; }

struct ProbeSpec {
    ProbeField field = ProbeField::Phi;
    Vec3 from{0.0f}, to{0.0f};  // m, world
    int count = 2;              // points, [1, 100000]; evenly spaced from `from` to `to`
    std::string text;           // the spec as given
};

struct ProbeSample {
    Vec3 position{0.0f};  // m, world
    BodyId body = -1;     // -1 when the world has no bodies (value is NaN)
    float value = 0.0f;
};

// Parses "FIELD:x0,y0,z0:x1,y1,z1:N" (FIELD phi, density, acid or temperature). Returns "" or a message saying what was expected.
std::string parseProbe(const std::string& text, ProbeSpec* out);

// The i-th point of a probe (i in [0, count)).
Vec3 probePoint(const ProbeSpec& spec, int i);

// Samples every point of the probe in the current world.
void sampleProbe(const ProbeSpec& spec, const World& world, std::vector<ProbeSample>* out);

const char* probeFieldName(ProbeField f);

}  // namespace corrode
