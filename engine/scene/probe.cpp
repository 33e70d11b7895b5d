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
    }
    return "?";
}

std::string parseProbe(const std::string& text, ProbeSpec* out) {
    const std::string want = "--probe " + text + ": expected FIELD:x0,y0,z0:x1,y1,z1:N with FIELD phi, density, acid or temperature, " +
                             "coordinates in metres (world, |x| <= 1e4) and N points in [1, 100000]";
    const std::vector<std::string> p = split(text, ':');
    if (p.size() != 4) return want;
    ProbeSpec s;
    s.text = text;
    if (p[0] == "phi") s.field = ProbeField::Phi;
    else if (p[0] == "density") s.field = ProbeField::Density;
    else if (p[0] == "acid") s.field = ProbeField::Acid;
    else if (p[0] == "temperature") s.field = ProbeField::Temperature;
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
