#include "fluid/bubbles.h"

#include <algorithm>
#include <cmath>
#include <cstring>
#include <sstream>

#include "core/assert.h"
#include "core/parallel.h"

namespace corrode {

namespace {

constexpr int64_t kChunk = 1024;  // bubbles per parallelFor chunk

template <class T>
void put(std::vector<uint8_t>* out, const T& v) {
    const uint8_t* b = reinterpret_cast<const uint8_t*>(&v);
    out->insert(out->end(), b, b + sizeof(T));
}
template <class T>
void putVec(std::vector<uint8_t>* out, const std::vector<T>& v) {
    const uint8_t* b = reinterpret_cast<const uint8_t*>(v.data());
    out->insert(out->end(), b, b + v.size() * sizeof(T));
}

}  // namespace

std::string validateBubbleSettings(const BubbleSettings& s) {
    std::ostringstream e;
    if (!(s.molesPerBubble >= 1e-12 && s.molesPerBubble <= 1.0))
        e << "BubbleSettings.molesPerBubble: expected mol in [1e-12, 1], got " << s.molesPerBubble << "\n";
    if (s.maxBubbles < 0 || s.maxBubbles > 10000000)
        e << "BubbleSettings.maxBubbles: expected [0, 1e7], got " << s.maxBubbles << "\n";
    if (!(s.surfaceTension > 0.0f && s.surfaceTension <= 1.0f))
        e << "BubbleSettings.surfaceTension: expected N/m in (0, 1], got " << s.surfaceTension << "\n";
    if (!(s.atmosphericPressure > 0.0f && s.atmosphericPressure <= 1e7f))
        e << "BubbleSettings.atmosphericPressure: expected Pa in (0, 1e7], got " << s.atmosphericPressure << "\n";
    if (!(s.minViscosity > 0.0f && s.minViscosity <= 1.0f))
        e << "BubbleSettings.minViscosity: expected Pa s in (0, 1], got " << s.minViscosity << "\n";
    if (!(s.gasDensity >= 0.0f && s.gasDensity <= 100.0f))
        e << "BubbleSettings.gasDensity: expected kg/m^3 in [0, 100], got " << s.gasDensity << "\n";
    return e.str();
}

float bubbleDragCoefficient(float re, float eo) {
    const double r = std::max(double(re), 1e-12);
    const double viscous = 24.0 / r * (1.0 + 0.15 * std::pow(r, 0.687));
    const double shape = (8.0 / 3.0) * double(eo) / (double(eo) + 4.0);
    return float(std::max(viscous, shape));
}

float terminalRiseSpeed(float radius, float density, float viscosity, float g, float surfaceTension,
                        float gasDensity) {
    const double r = radius, rho = density, mu = viscosity, dRho = double(density) - gasDensity;
    if (!(r > 0.0) || !(dRho > 0.0) || !(g > 0.0f) || !(mu > 0.0)) return 0.0f;
    const double eo = dRho * g * 4.0 * r * r / surfaceTension;
    // Residual of the force balance, increasing in w: drag - buoyancy (per pi r^2 / 2).
    auto f = [&](double w) {
        const double re = 2.0 * r * w * rho / mu;
        const double cd = bubbleDragCoefficient(float(re), float(eo));
        return rho * cd * w * w - (8.0 / 3.0) * r * dRho * g;
    };
    // Stokes' speed bounds it from above (the drag is at least Stokes' 24 / Re).
    double lo = 0.0, hi = (2.0 / 9.0) * dRho * g * r * r / mu;
    hi = std::min(hi, 100.0);
    if (f(hi) < 0.0) return float(hi);
    for (int it = 0; it < 100; ++it) {
        const double mid = 0.5 * (lo + hi);
        (f(mid) < 0.0 ? lo : hi) = mid;
    }
    return float(0.5 * (lo + hi));
}

bool RiseTable::matches(float d, float v, float gg, float s, float gd) const {
    return !speed.empty() && d == density && v == viscosity && gg == g && s == surfaceTension && gd == gasDensity;
}

void RiseTable::build(float d, float v, float gg, float s, float gd) {
    density = d;
    viscosity = v;
    g = gg;
    surfaceTension = s;
    gasDensity = gd;
    logMin = std::log(kMinRadius);
    const float step = (std::log(kMaxRadius) - logMin) / float(kEntries - 1);
    invStep = 1.0f / step;
    speed.resize(kEntries);
    for (int i = 0; i < kEntries; ++i)
        speed[size_t(i)] = terminalRiseSpeed(std::exp(logMin + step * float(i)), d, v, gg, s, gd);
}

float RiseTable::lookup(float radius) const { return lookupLog(std::log(std::max(radius, 1e-30f))); }

float RiseTable::lookupLog(float logRadius) const {
    const float x = (logRadius - logMin) * invStep;
    if (!(x > 0.0f)) return speed.front();
    if (x >= float(kEntries - 1)) return speed.back();
    const int i = int(x);
    const float t = x - float(i);
    return speed[size_t(i)] + (speed[size_t(i) + 1] - speed[size_t(i)]) * t;
}

void BubbleSystem::clear() {
    position.clear();
    velocity.clear();
    moles.clear();
    temperature.clear();
    radius.clear();
}

bool BubbleSystem::spawn(const BubbleSettings& settings, const FluidSettings& fluid, const FluidState& state,
                         const Vec3& p, float n, float t) {
    if (int64_t(size()) >= int64_t(settings.maxBubbles)) return false;
    (void)fluid;
    const double pressure = double(settings.atmosphericPressure) + std::max(0.0, double(pressureAt(state, p)));
    position.push_back(p);
    velocity.push_back(Vec3(0.0f));
    moles.push_back(n);
    temperature.push_back(t);
    radius.push_back(bubbleRadius(n, t, pressure));
    return true;
}

BubbleStats BubbleSystem::step(const BubbleSettings& settings, const FluidSettings& fluid, const FluidState& state,
                               float dt) {
    BubbleStats stats;
    const int64_t n = int64_t(size());
    const float gLen = glm::length(fluid.gravity);
    const float mu = std::max(fluid.viscosity, settings.minViscosity);
    if (!table.matches(fluid.density, mu, gLen, settings.surfaceTension, settings.gasDensity))
        table.build(fluid.density, mu, gLen, settings.surfaceTension, settings.gasDensity);
    if (n == 0 || !(dt > 0.0f)) {
        stats.count = n;
        return stats;
    }
    const Vec3 up = gLen > 0.0f ? -fluid.gravity / gLen : Vec3(0.0f, 1.0f, 0.0f);
    const GridShape& cells = state.cells;
    const FluidCellSampler sm(cells);
    CORRODE_ASSERT(state.surface.phi().shape() == cells && state.pressure.shape() == cells,
                   "the liquid's level set and pressure live on the fluid's cells");
    const float* phiL = state.surface.phi().data().data();
    const float* pressure = state.pressure.data().data();
    const bool solids = state.solidPhi.shape() == cells && state.solidPhi.cellCount() > 0;
    const float* solid = solids ? state.solidPhi.data().data() : nullptr;
    const float h = cells.spacing;
    const Vec3 boxLo = cells.origin, boxHi = cells.origin + Vec3(cells.size) * h;
    const double pAtm = settings.atmosphericPressure;
    // r = (3 n R T / (4 pi p))^(1/3), as log r for the table.
    const float logShape = float(std::log(3.0 * kGasConstant / (4.0 * kPi)));
    popped.resize(size_t(n));
    parallelFor(0, n, kChunk, [&](int64_t b0, int64_t b1) {
        for (int64_t i = b0; i < b1; ++i) {
            const size_t s = size_t(i);
            const Vec3 x = position[s];
            const FluidCellSampler::Axes c = sm.cell(x);
            // Radius at the liquid's pressure here (ideal gas), then the rise speed.
            const float p = float(pAtm) + std::max(0.0f, sm.at(pressure, c));
            const float logR = (std::log(moles[s] * temperature[s] / p) + logShape) * (1.0f / 3.0f);
            radius[s] = std::exp(logR);
            const float rise = table.lookupLog(logR);
            const Vec3 target = sm.velocity(state.mac, x, c) + rise * up;
            const float tau = std::max(rise / (2.0f * std::max(gLen, 1e-6f)), 1e-6f);
            const float e = std::exp(-dt / tau);
            const Vec3 dv = velocity[s] - target;
            Vec3 vNew = target + dv * e;
            Vec3 d = target * dt + dv * (tau * (1.0f - e));  // integral of v over the step
            Vec3 xNew = x + d;
            FluidCellSampler::Axes cn = sm.cell(xNew);
            if (solid && sm.at(solid, cn) < 0.0f) {
                // Into a solid: drop the motion along its inward normal (slide along it).
                const Vec3 gr(sm.at(solid, xNew + Vec3(h, 0, 0)) - sm.at(solid, xNew - Vec3(h, 0, 0)),
                              sm.at(solid, xNew + Vec3(0, h, 0)) - sm.at(solid, xNew - Vec3(0, h, 0)),
                              sm.at(solid, xNew + Vec3(0, 0, h)) - sm.at(solid, xNew - Vec3(0, 0, h)));
                const float len = glm::length(gr);
                if (len > 0.0f) {
                    const Vec3 nrm = gr / len;
                    const float dn = glm::dot(d, nrm);
                    if (dn < 0.0f) d -= dn * nrm;
                    const float vn = glm::dot(vNew, nrm);
                    if (vn < 0.0f) vNew -= vn * nrm;
                    xNew = x + d;
                    cn = sm.cell(xNew);
                }
            }
            const bool outside = glm::any(glm::lessThan(xNew, boxLo)) || glm::any(glm::greaterThan(xNew, boxHi));
            popped[s] = uint8_t(outside || !(sm.at(phiL, cn) < 0.0f) || !std::isfinite(xNew.x + xNew.y + xNew.z));
            position[s] = xNew;
            velocity[s] = vNew;
        }
    });
    // Remove the popped ones, keeping the order (serial: the result is independent of threads).
    size_t keep = 0;
    for (size_t s = 0; s < size_t(n); ++s) {
        if (popped[s]) {
            ++stats.popped;
            stats.gasPopped += double(moles[s]);
            continue;
        }
        if (keep != s) {
            position[keep] = position[s];
            velocity[keep] = velocity[s];
            moles[keep] = moles[s];
            temperature[keep] = temperature[s];
            radius[keep] = radius[s];
        }
        ++keep;
    }
    position.resize(keep);
    velocity.resize(keep);
    moles.resize(keep);
    temperature.resize(keep);
    radius.resize(keep);
    stats.count = int64_t(keep);
    return stats;
}

double BubbleSystem::gas() const {
    double sum = 0.0;
    for (float m : moles) sum += double(m);
    return sum;
}

void saveBubbles(const BubbleSystem& b, std::vector<uint8_t>* out) {
    out->clear();
    put(out, uint32_t(1));  // this section's own layout version
    put(out, uint64_t(b.size()));
    putVec(out, b.position);
    putVec(out, b.velocity);
    putVec(out, b.moles);
    putVec(out, b.temperature);
    putVec(out, b.radius);
}

std::string loadBubbles(const std::vector<uint8_t>& in, BubbleSystem* b) {
    size_t at = 0;
    auto get = [&](void* dst, size_t bytes) {
        if (bytes > in.size() - at) return false;
        if (bytes > 0) std::memcpy(dst, in.data() + at, bytes);  // an empty vector's data() may be null
        at += bytes;
        return true;
    };
    uint32_t layout = 0;
    uint64_t count = 0;
    if (!get(&layout, 4) || !get(&count, 8)) return "bubbles: truncated header";
    if (layout != 1) return "bubbles: unknown layout " + std::to_string(layout);
    const uint64_t perBubble = 2 * sizeof(Vec3) + 3 * sizeof(float);
    if (count > (in.size() - at) / perBubble || count * perBubble != in.size() - at)
        return "bubbles: " + std::to_string(count) + " bubbles do not fit in " + std::to_string(in.size() - at) +
               " bytes";
    BubbleSystem r;
    r.position.resize(size_t(count));
    r.velocity.resize(size_t(count));
    r.moles.resize(size_t(count));
    r.temperature.resize(size_t(count));
    r.radius.resize(size_t(count));
    get(r.position.data(), r.position.size() * sizeof(Vec3));
    get(r.velocity.data(), r.velocity.size() * sizeof(Vec3));
    get(r.moles.data(), r.moles.size() * sizeof(float));
    get(r.temperature.data(), r.temperature.size() * sizeof(float));
    get(r.radius.data(), r.radius.size() * sizeof(float));
    for (size_t i = 0; i < r.size(); ++i) {
        const Vec3& p = r.position[i];
        const Vec3& v = r.velocity[i];
        if (!std::isfinite(p.x + p.y + p.z + v.x + v.y + v.z) || !(r.moles[i] > 0.0f) || !(r.temperature[i] > 0.0f))
            return "bubbles: bubble " + std::to_string(i) + " has a non-finite position or velocity, or no gas";
    }
    b->position = std::move(r.position);
    b->velocity = std::move(r.velocity);
    b->moles = std::move(r.moles);
    b->temperature = std::move(r.temperature);
    b->radius = std::move(r.radius);
    return "";
}

}  // namespace corrode
