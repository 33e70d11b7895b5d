#include "scene/probe.h"

#include <cmath>
#include <cstdlib>
#include <limits>
#include <sstream>

namespace corrode {
namespace {

std::vector<std::string> split(const std::string& s, char sep) {
    std::vector<std::string> out;
    std::string cur;
    for (char c : s) {
        if (c == sep) {
            out.push_back(cur);
            cur.clear();
        } else {
            cur += c;
        }
    }
    out.push_back(cur);
    return out;
}

bool parseVec3(const std::string& s, Vec3* v) {
    const std::vector<std::string> p = split(s, ',');
    if (p.size() != 3) return false;
    for (int i = 0; i < 3; ++i) {
        char* end = nullptr;
        const double x = std::strtod(p[size_t(i)].c_str(), &end);
        if (p[size_t(i)].empty() || *end != '\0' || !std::isfinite(x) || std::abs(x) > 1e4) return false;
        (*v)[i] = float(x);
    }
    return true;
}

}  // namespace

const char* probeFieldName(ProbeField f) {
    switch (f) {
        case ProbeField::Phi: return "phi";
        case ProbeField::Density: return "density";
        case ProbeField::Acid: return "acid";
        case ProbeField::Temperature: return "temperature";
        case ProbeField::U: return "u";
        case ProbeField::V: return "v";
        case ProbeField::W: return "w";
        case ProbeField::Pressure: return "pressure";
        case ProbeField::LiquidPhi: return "liquid_phi";
        case ProbeField::LiquidTemperature: return "liquid_temperature";
        case ProbeField::LiquidAcid: return "liquid_acid";
        case ProbeField::Sediment: return "sediment";
    }
    return "?";
}

std::string parseProbe(const std::string& text, ProbeSpec* out) {
    const std::string want = "--probe " + text + ": expected FIELD:x0,y0,z0:x1,y1,z1:N with FIELD phi, density, acid, temperature (the solids') or " +
                             "u, v, w, pressure, liquid_phi, liquid_temperature, liquid_acid, sediment (the fluid's), " +
                             "coordinates in metres (world, |x| <= 1e4) and N points in [1, 100000]";
    const std::vector<std::string> p = split(text, ':');
    if (p.size() != 4) return want;
    ProbeSpec s;
    s.text = text;
    if (p[0] == "phi") s.field = ProbeField::Phi;
    else if (p[0] == "density") s.field = ProbeField::Density;
    else if (p[0] == "acid") s.field = ProbeField::Acid;
    else if (p[0] == "temperature") s.field = ProbeField::Temperature;
    else if (p[0] == "u") s.field = ProbeField::U;
    else if (p[0] == "v") s.field = ProbeField::V;
    else if (p[0] == "w") s.field = ProbeField::W;
    else if (p[0] == "pressure") s.field = ProbeField::Pressure;
    else if (p[0] == "liquid_phi") s.field = ProbeField::LiquidPhi;
    else if (p[0] == "liquid_temperature") s.field = ProbeField::LiquidTemperature;
    else if (p[0] == "liquid_acid") s.field = ProbeField::LiquidAcid;
    else if (p[0] == "sediment") s.field = ProbeField::Sediment;
    else return want + " (unknown field '" + p[0] + "')";
    if (!parseVec3(p[1], &s.from)) return want + " (bad start point '" + p[1] + "')";
    if (!parseVec3(p[2], &s.to)) return want + " (bad end point '" + p[2] + "')";
    char* end = nullptr;
    const long n = std::strtol(p[3].c_str(), &end, 10);
    if (p[3].empty() || *end != '\0' || n < 1 || n > 100000) return want + " (bad count '" + p[3] + "')";
    s.count = int(n);
    *out = s;
    return {};
}

Vec3 probePoint(const ProbeSpec& spec, int i) {
    if (spec.count <= 1) return spec.from;
    const float t = float(i) / float(spec.count - 1);
    return spec.from + (spec.to - spec.from) * t;
}

void sampleProbe(const ProbeSpec& spec, const World& world, std::vector<ProbeSample>* out) {
    out->assign(size_t(spec.count), ProbeSample{});
    const std::vector<Body>& bodies = world.bodies();
    if (isFluidField(spec.field)) {
        const FluidPart& f = world.fluid();
        for (int i = 0; i < spec.count; ++i) {
            ProbeSample& s = (*out)[size_t(i)];
            s.position = probePoint(spec, i);
            if (!f.built) {
                s.value = std::numeric_limits<float>::quiet_NaN();
                continue;
            }
            const Transform& pose = fluidPose(f.state);
            const Vec3 p = pose.toLocal(s.position);
            switch (spec.field) {
                case ProbeField::U:
                case ProbeField::V:
                case ProbeField::W: {
                    const Vec3 u = pose.dirToWorld(velocityAt(f.state, p));
                    s.value = u[int(spec.field) - int(ProbeField::U)];
                    break;
                }
                case ProbeField::Pressure: s.value = pressureAt(f.state, p); break;
                case ProbeField::LiquidPhi: s.value = liquidPhiAt(f.state, p) * pose.scale; break;
                case ProbeField::LiquidTemperature: s.value = scalarAt(f.state, FluidScalar::Temperature, p); break;
                case ProbeField::LiquidAcid: s.value = scalarAt(f.state, FluidScalar::Acid, p); break;
                default: s.value = scalarAt(f.state, FluidScalar::Sediment, p); break;
            }
        }
        return;
    }
    for (int i = 0; i < spec.count; ++i) {
        ProbeSample& s = (*out)[size_t(i)];
        s.position = probePoint(spec, i);
        if (bodies.empty()) {
            s.value = std::numeric_limits<float>::quiet_NaN();
            continue;
        }
        const Body* chosen = &bodies.front();
        for (const Body& b : bodies)
            if (b.levelSet.phi.sample(b.pose().toLocal(s.position)) < 0.0f) {
                chosen = &b;
                break;
            }
        const Vec3 local = chosen->pose().toLocal(s.position);
        s.body = chosen->id;
        const ScalarGrid* grid = spec.field == ProbeField::Phi       ? &chosen->levelSet.phi
                                 : spec.field == ProbeField::Density ? &chosen->density
                                 : spec.field == ProbeField::Acid    ? &chosen->chem.acid
                                                                     : &chosen->chem.temperature;
        if (grid->cellCount() == 0) s.value = std::numeric_limits<float>::quiet_NaN();
        else s.value = grid->sample(local) * (spec.field == ProbeField::Phi ? chosen->pose().scale : 1.0f);
    }
}

}  // namespace corrode
