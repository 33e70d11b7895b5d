// World's fluid stage (paper sections 3 and 4.1): each body's level set is seen by the fluid
// through its pose, the fluid steps, and its liquid surface is meshed for the renderer and the
// exporters.

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <limits>

#include "core/assert.h"
#include "core/parallel.h"
#include "mesh/marching_cubes.h"
#include "world.h"

namespace corrode {

namespace {

// The world box of a body's local box [lo, hi] seen through `pose`, then taken into the frame
// of `frame` (its 8 corners, each transformed).
void boxThroughPoses(const Vec3& lo, const Vec3& hi, const Transform& pose, const Transform& frame,
                     Vec3* outLo, Vec3* outHi) {
    Vec3 mn(std::numeric_limits<float>::max()), mx(-std::numeric_limits<float>::max());
    for (int c = 0; c < 8; ++c) {
        const Vec3 p((c & 1) ? hi.x : lo.x, (c & 2) ? hi.y : lo.y, (c & 4) ? hi.z : lo.z);
        const Vec3 q = frame.toLocal(pose.toWorld(p));
        mn = glm::min(mn, q);
        mx = glm::max(mx, q);
    }
    *outLo = mn;
    *outHi = mx;
}

uint64_t mix64(uint64_t h, uint64_t v) {
    h ^= v + 0x9e3779b97f4a7c15ull + (h << 6) + (h >> 2);
    return h;
}
uint64_t floatBits(float f) {
    uint32_t u;
    std::memcpy(&u, &f, sizeof u);
    return u;
}

}  // namespace

void fitFluidCells(const Vec3& extent, int cellsAlongLongest, FluidConfig* config) {
    const float longest = std::max(extent.x, std::max(extent.y, extent.z));
    config->spacing = longest / float(cellsAlongLongest);
    for (int a = 0; a < 3; ++a) config->resolution[a] = std::max(4, int(std::lround(extent[a] / config->spacing)));
}

FluidSolidView World::fluidView(const Body& b) const {
    // The body's level set and rigid velocity (eq 6) at a fluid-frame point, through both poses.
    FluidSolidView v;
    const Body* body = &b;
    const Transform fluidFrame = mFluid.config.pose;
    v.phi = [body, fluidFrame](const Vec3& fp) {
        const Vec3 local = body->pose().toLocal(fluidFrame.toWorld(fp));
        return body->levelSet.phi.sample(local) * body->pose().scale;
    };
    v.velocity = [body, fluidFrame](const Vec3& fp) {
        return fluidFrame.dirToLocal(body->rigid.velocityAt(fluidFrame.toWorld(fp)));
    };
    boxThroughPoses(b.localMin, b.localMax, b.pose(), fluidFrame, &v.boundsMin, &v.boundsMax);
    v.id = b.id;
    return v;
}

FluidScalars fluidScalarsAt(const FluidPart& fluid, const Vec3& world) {
    FluidScalars s;
    if (!fluid.built) return s;
    const Vec3 p = fluidPose(fluid.state).toLocal(world);
    s.temperature = scalarAt(fluid.state, FluidScalar::Temperature, p);
    s.acid = scalarAt(fluid.state, FluidScalar::Acid, p);
    s.sediment = scalarAt(fluid.state, FluidScalar::Sediment, p);
    return s;
}

std::string World::configureFluid(const FluidConfig& config, const FluidSettings& settings,
                                  std::vector<Sdf> initialLiquid, bool enabled) {
    if (std::string err = validate(config, settings); !err.empty()) return err;
    mFluid.config = config;
    mFluid.settings = settings;
    mFluid.initialLiquid = std::move(initialLiquid);
    mFluid.present = true;
    if (std::string err = rebuildFluid(); !err.empty()) return err;
    mFluid.enabled = enabled;
    return "";
}

std::string World::rebuildFluid() {
    if (!mFluid.present) return "no fluid is configured";
    if (std::string err = validate(mFluid.config, mFluid.settings); !err.empty()) return err;
    std::vector<std::function<float(const Vec3&)>> shapes;
    const Transform frame = mFluid.config.pose;  // the shapes are in the world: distances kept (scale 1)
    for (const Sdf& s : mFluid.initialLiquid)
        shapes.push_back([&s, frame](const Vec3& p) { return s.eval(frame.toWorld(p)) / frame.scale; });
    discardLiquidAcid();
    resetFluid(mFluid.config, mFluid.settings, shapes, &mFluid.state);
    mFluid.built = true;
    mFluid.stats = FluidStats{};
    // The solids first, so the starting volume counts only the liquid outside them.
    mFluidViews.clear();
    for (const Body& b : mBodies) {
        FluidSolidView v = fluidView(b);
        v.version = 0;
        mFluidViews.push_back(std::move(v));
    }
    updateSolids(mFluidViews, &mFluid.state);
    fillLiquidAcid();  // the baths' acid liquid (world_liquid_chem.cpp)
    mFluid.initialVolume = mFluid.state.surface.volume();
    mFluid.sediment = FluidPart::SedimentLedger{};
    mFluid.sediment.initial = suspendedSediment(mFluid.state);
    mFluid.stats.liquidVolume = mFluid.initialVolume;
    meshLiquidSurface();
    return "";
}

void World::setFluidEnabled(bool on) {
    if (on && !mFluid.built && mFluid.present) rebuildFluid();
    mFluid.enabled = on && mFluid.built;
}

std::string World::ensureFluidDomain(int resolution) {
    if (mFluid.present) return "";
    Vec3 lo(-0.5f, 0.0f, -0.5f), hi(0.5f, 0.5f, 0.5f);
    if (!mBodies.empty()) {
        lo = Vec3(std::numeric_limits<float>::max());
        hi = -lo;
        for (const Body& b : mBodies) {
            Vec3 a, c;
            boxThroughPoses(b.localMin, b.localMax, b.pose(), Transform{}, &a, &c);
            lo = glm::min(lo, a);
            hi = glm::max(hi, c);
        }
        // Room around the solids on every side (as much across a thin wall as along it), and
        // above them for the water to fall from.
        const Vec3 e = hi - lo;
        const float side = 0.25f * std::max(e.x, e.z) + 0.1f;
        lo -= Vec3(side, 0.0f, side);
        hi += Vec3(side, 0.3f * e.y + 0.1f, side);
    }
    if (settings.rigid.ground) lo.y = settings.rigid.groundHeight;
    FluidConfig config;
    fitFluidCells(hi - lo, std::max(resolution, 8), &config);
    config.pose.translation = lo;
    FluidSettings fs;
    fs.faces[3].kind = FluidBoundary::Kind::Open;
    fs.gravity = gravity;
    // The plain level set with the volume ledger: the particle level set still builds sheets of
    // liquid in the air in splashing flows (escaped particles), see the bundled scenes.
    fs.surface.particles = false;
    return configureFluid(config, fs, {}, mFluid.enabled);
}

void World::setHose(bool on, const Vec3& worldPos, const Vec3& worldDir, float speed, float radius) {
    mFluid.hoseOn = on && mFluid.built;
    if (!mFluid.hoseOn) return;
    const Transform& frame = mFluid.config.pose;
    FluidEmitter& e = mFluid.hose;
    const float h = mFluid.config.spacing;
    const Vec3 lo = mFluid.config.origin + Vec3(radius + 1.5f * h);
    const Vec3 hi = mFluid.config.origin + Vec3(mFluid.config.resolution) * h - Vec3(radius + 1.5f * h);
    e.direction = glm::length(worldDir) > 0.0f ? glm::normalize(frame.dirToLocal(worldDir)) : Vec3(0, -1, 0);
    // A nozzle outside the box moves along its ray to where the ray enters the box (slabs).
    Vec3 p = frame.toLocal(worldPos);
    float tIn = 0.0f, tOut = std::numeric_limits<float>::max();
    for (int a = 0; a < 3; ++a) {
        if (std::abs(e.direction[a]) < 1e-8f) {
            if (p[a] < lo[a] || p[a] > hi[a]) tOut = -1.0f;
            continue;
        }
        float t0 = (lo[a] - p[a]) / e.direction[a], t1 = (hi[a] - p[a]) / e.direction[a];
        if (t0 > t1) std::swap(t0, t1);
        tIn = std::max(tIn, t0);
        tOut = std::min(tOut, t1);
    }
    if (tIn <= tOut) p += e.direction * tIn;
    e.position = glm::clamp(p, lo, glm::max(lo, hi));
    e.speed = speed;
    e.radius = std::max(radius, 0.75f * h);
    e.enabled = true;
}

void World::stepFluidStage(float dt) {
    if (!mFluid.enabled || !mFluid.built) return;
    ScopedTimer timer(&mProfile.fluid);
    FluidState& fs = mFluid.state;
    const Transform fluidFrame = mFluid.config.pose;
    // 4.1: each body as the fluid sees it, through its pose. A body is sampled again only when
    // its version changes: its pose (rigid motion) or its surface (a new mesh).
    mFluidViews.clear();
    mFluidViews.reserve(mBodies.size());
    for (const Body& b : mBodies) {
        FluidSolidView v = fluidView(b);
        uint64_t h = mix64(0, b.meshVersion);
        const Transform& p = b.pose();
        for (float f : {p.translation.x, p.translation.y, p.translation.z, p.rotation.w, p.rotation.x,
                        p.rotation.y, p.rotation.z, p.scale})
            h = mix64(h, floatBits(f));
        if (b.dynamic() && !b.rigid.sleeping)
            for (float f : {b.rigid.linearVelocity.x, b.rigid.linearVelocity.y, b.rigid.linearVelocity.z,
                            b.rigid.angularVelocity.x, b.rigid.angularVelocity.y, b.rigid.angularVelocity.z})
                h = mix64(h, floatBits(f));
        v.version = h;
        v.id = b.id;
        mFluidViews.push_back(std::move(v));
    }
    updateSolids(mFluidViews, &fs);
    // Gravity is the world's, in the fluid's frame.
    mFluid.settings.gravity = fluidFrame.dirToLocal(gravity);
    const double sedimentBefore = suspendedSediment(fs);
    if (mFluid.hoseOn || !mAcidEmitters.empty()) {
        FluidSettings withHose = mFluid.settings;
        if (mFluid.hoseOn) withHose.emitters.push_back(mFluid.hose);
        withHose.emitters.insert(withHose.emitters.end(), mAcidEmitters.begin(), mAcidEmitters.end());
        mFluid.stats = stepFluid(withHose, dt, &fs);
    } else {
        mFluid.stats = stepFluid(mFluid.settings, dt, &fs);
    }
    // The sediment: the liquid's transport is conservative (fluid/conservative_transport.h) and
    // reports what crossed the box's open and inflow faces; nothing is rescaled. Without
    // emitters, inflow faces, drains or the hose that is all that left (`outflow`), and what the
    // field changed by beyond it is the transport's float rounding (`corrected`, signed, ~1e-7
    // of the mass). With them, their writes into the field are booked as outflow too (less what
    // they brought in), so `outflow` is the field's net change (FluidPart::SedimentLedger).
    const double sedimentAfter = suspendedSediment(fs);
    bool sources = mFluid.hoseOn || !mFluid.settings.drains.empty();
    for (const FluidEmitter& e : mFluid.settings.emitters) sources |= e.enabled;
    for (const FluidBoundary& b : mFluid.settings.faces) sources |= b.kind == FluidBoundary::Kind::Inflow;
    if (sources) {
        mFluid.sediment.outflow += sedimentBefore - sedimentAfter;
    } else {
        mFluid.sediment.outflow += mFluid.stats.sedimentOutflow;
        mFluid.sediment.corrected += sedimentAfter - (sedimentBefore - mFluid.stats.sedimentOutflow);
    }
    if (mFluid.twoWay) pushBodies(dt);
    mFlags.fluidSubstepCapHit |= mFluid.stats.substepCapHit;
    mFlags.pressureNotConverged |= !mFluid.stats.pressureConverged;
    meshLiquidSurface();
}

void World::pushBodies(float dt) {
    // The liquid pushes back (two-way coupling), as buoyancy and drag:
    //  - buoyancy: the hydrostatic pressure rho g d over the wetted surface (the triangles whose
    //    outside, one and a half fluid cells out, is liquid), F = -sum p n dA and its torque about
    //    the centre of mass, d each triangle's depth below the free surface over its column:
    //    Archimedes' rho g V_submerged in still water, with the righting torque (the fluid
    //    frame's y axis is taken as up);
    //  - drag: 1/2 rho C_d A |v_rel| v_rel, v_rel the liquid's velocity one and a half fluid cells
    //    out from the wetted surface minus the body's own there (eq 6), averaged over the wetted
    //    triangles, A a quarter of the wetted area (a sphere's frontal area); applied at the
    //    wetted centre, its impulse capped at what stops the relative motion in the step;
    //  - damping (FluidPart::damping) of the motion relative to the liquid, times the wetted
    //    fraction of the surface.
    // The liquid's dynamic pressure is not integrated over the surface: with an explicit,
    // partitioned step it feeds energy into light bodies (a floating box bobbed without end).
    const FluidState& fs = mFluid.state;
    const Transform frame = mFluid.config.pose;
    const float l = fs.cells.spacing * frame.scale;
    const float rho = mFluid.settings.density;
    const Vec3 lo = frame.toWorld(fs.cells.origin), hi = frame.toWorld(fs.cells.origin + fs.cells.extent());
    // The free surface's height over each column of the fluid grid (fluid frame, along its y
    // axis): the crossing of the liquid's level set below the highest air cell over liquid. The
    // level set is a distance only near the surface (clamped past its band), so depths come from
    // these heights, not from the level set's values.
    const Vec3i n = fs.cells.size;
    const ScalarGrid& lphi = fs.surface.phi();
    mSurfaceHeight.assign(size_t(n.x) * n.z, -std::numeric_limits<float>::max());
    bool anyBody = false;
    for (const Body& b : mBodies) anyBody |= b.dynamic() && !b.rigid.sleeping;
    if (!anyBody) return;
    // A column that passes through a solid before it meets liquid (a floating body, a roof) takes
    // the height of the free surface around it: its neighbours' mean, filled in a few passes.
    const bool solids = fs.solidPhi.cellCount() == lphi.cellCount();
    constexpr float kUnknown = -std::numeric_limits<float>::max();
    for (int k = 0; k < n.z; ++k)
        for (int i = 0; i < n.x; ++i) {
            bool blocked = false;
            for (int j = n.y - 1; j >= 0; --j) {
                if (solids && fs.solidPhi.at(i, j, k) < 0.0f) {
                    blocked = true;
                    continue;
                }
                const float v = lphi.at(i, j, k);
                if (v >= 0.0f) continue;
                if (blocked) break;
                float y = fs.cells.cellCenter(i, j, k).y;
                if (j + 1 < n.y) {  // the crossing between this cell and the air cell above
                    const float a = lphi.at(i, j + 1, k);
                    y += fs.cells.spacing * std::clamp(-v / (a - v), 0.0f, 1.0f);
                } else {
                    y += 0.5f * fs.cells.spacing;
                }
                mSurfaceHeight[size_t(i) + size_t(n.x) * k] = y;
                break;
            }
        }
    for (int pass = 0; pass < 16; ++pass) {
        bool missing = false;
        mSurfaceFill = mSurfaceHeight;
        for (int k = 0; k < n.z; ++k)
            for (int i = 0; i < n.x; ++i) {
                float& h = mSurfaceFill[size_t(i) + size_t(n.x) * k];
                if (h != kUnknown) continue;
                double sum = 0.0;
                int count = 0;
                for (int dk = -1; dk <= 1; ++dk)
                    for (int di = -1; di <= 1; ++di) {
                        const int ii = i + di, kk = k + dk;
                        if (ii < 0 || kk < 0 || ii >= n.x || kk >= n.z) continue;
                        const float v = mSurfaceHeight[size_t(ii) + size_t(n.x) * kk];
                        if (v != kUnknown) sum += v, ++count;
                    }
                if (count > 0) h = float(sum / count);
                else missing = true;
            }
        mSurfaceHeight.swap(mSurfaceFill);
        if (!missing) break;
    }
    auto surfaceAt = [&](const Vec3& fp) {  // bilinear over the columns
        const Vec3 g = fs.cells.toIndex(fp);
        const int i0 = std::clamp(int(std::floor(g.x)), 0, n.x - 1), k0 = std::clamp(int(std::floor(g.z)), 0, n.z - 1);
        const int i1 = std::min(i0 + 1, n.x - 1), k1 = std::min(k0 + 1, n.z - 1);
        const float tx = std::clamp(g.x - float(i0), 0.0f, 1.0f), tz = std::clamp(g.z - float(k0), 0.0f, 1.0f);
        auto h = [&](int i, int k) { return mSurfaceHeight[size_t(i) + size_t(n.x) * k]; };
        const float a = h(i0, k0), b = h(i1, k0), c = h(i0, k1), d = h(i1, k1);
        if (std::min(std::min(a, b), std::min(c, d)) < -1e30f) return std::max(std::max(a, b), std::max(c, d));
        return (a * (1 - tx) + b * tx) * (1 - tz) + (c * (1 - tx) + d * tx) * tz;
    };
    for (Body& b : mBodies) {
        if (!b.dynamic() || b.rigid.sleeping) continue;
        const float m0 = b.rigid.mass();
        if (!(m0 > 0.0f)) continue;
        Vec3 blo, bhi;
        boxThroughPoses(b.localMin, b.localMax, b.pose(), Transform{}, &blo, &bhi);
        if (glm::any(glm::lessThan(bhi, glm::min(lo, hi))) || glm::any(glm::greaterThan(blo, glm::max(lo, hi))))
            continue;
        const Transform& pose = b.pose();
        const Vec3 up = glm::length(gravity) > 0.0f ? -glm::normalize(gravity) : Vec3(0, 1, 0);
        const float g = glm::length(gravity);
        // Drag over the wetted surface.
        const TriMesh& m = b.mesh();
        double wetArea = 0.0;
        Vec3d wetVelocity(0.0), wetCentre(0.0), pressureForce(0.0), pressureTorque(0.0);
        const Vec3 com = b.rigid.worldCom();
        for (size_t t = 0; t + 2 < m.indices.size(); t += 3) {
            const Vec3 a = pose.toWorld(m.positions[m.indices[t]]);
            const Vec3 bb = pose.toWorld(m.positions[m.indices[t + 1]]);
            const Vec3 c = pose.toWorld(m.positions[m.indices[t + 2]]);
            const Vec3 cross = glm::cross(bb - a, c - a);
            const float area2 = glm::length(cross);
            if (!(area2 > 0.0f)) continue;
            const Vec3 n = cross / area2;  // outward (counter-clockwise seen from outside)
            const double area = 0.5 * area2;
            const Vec3 mid = (a + bb + c) / 3.0f;
            const Vec3 out = frame.toLocal(mid + n * (1.5f * l));
            const float outPhi = liquidPhiAt(fs, out) * frame.scale;
            if (outPhi >= 0.0f) continue;
            // Hydrostatic pressure at the triangle: its depth below the free surface over it.
            const Vec3 fm = frame.toLocal(mid);
            const float depth = std::max(0.0f, (surfaceAt(fm) - fm.y) * frame.scale);
            const Vec3 f = -float(rho * g * depth * area) * n;
            pressureForce += Vec3d(f);
            pressureTorque += Vec3d(glm::cross(mid - com, f));
            const Vec3 rel = frame.dirToWorld(velocityAt(fs, out)) * frame.scale - b.rigid.velocityAt(mid);
            wetArea += area;
            wetVelocity += Vec3d(rel) * area;
            wetCentre += Vec3d(mid) * area;
        }
        if (!(wetArea > 0.0)) continue;
        b.rigid.applyImpulse(Vec3(pressureForce) * dt, b.rigid.worldCom());
        b.rigid.angularVelocity += b.rigid.worldInverseInertia() * (Vec3(pressureTorque) * dt);
        const Vec3d vRel = wetVelocity / wetArea;
        const double speed = glm::length(vRel);
        Vec3d drag = 0.5 * double(rho) * mFluid.dragCoefficient * (0.25 * wetArea) * speed * vRel * double(dt);
        const double cap = double(m0) * speed;
        if (glm::length(drag) > cap && speed > 0.0) drag *= cap / glm::length(drag);
        b.rigid.applyImpulse(Vec3(drag), Vec3(wetCentre / wetArea));
        // Damping toward the liquid's motion, in proportion to the wetted fraction (linear and
        // angular, exact decay over the step).
        double totalArea = 0.0;
        for (size_t t = 0; t + 2 < m.indices.size(); t += 3)
            totalArea += 0.5 * glm::length(glm::cross(m.positions[m.indices[t + 1]] - m.positions[m.indices[t]],
                                                      m.positions[m.indices[t + 2]] - m.positions[m.indices[t]])) *
                         double(pose.scale) * pose.scale;
        const float wetFraction = totalArea > 0.0 ? float(std::min(1.0, wetArea / totalArea)) : 0.0f;
        const float keep = std::exp(-mFluid.damping * wetFraction * dt);
        const Vec3 liquidVelocity = b.rigid.linearVelocity + Vec3(vRel);
        b.rigid.linearVelocity = liquidVelocity + (b.rigid.linearVelocity - liquidVelocity) * keep;
        b.rigid.angularVelocity *= keep;
    }
}

void World::meshLiquidSurface() {
    // The surface, meshed in the fluid frame and taken to the world. The liquid's level set is
    // padded by one outside cell so the water closes against the domain's walls, and cut half a
    // cell inside the solids (it is extended into them), where the solid hides it.
    const FluidState& fs = mFluid.state;
    const Transform fluidFrame = mFluid.config.pose;
    const ScalarGrid& phi = fs.surface.phi();
    const GridShape& c = phi.shape();
    GridShape padded = c;
    padded.size += 2;
    padded.origin -= c.spacing;
    if (!(mFluidMeshPhi.shape() == padded)) mFluidMeshPhi.reset(padded);
    const float h = c.spacing;
    const bool solids = fs.solidPhi.cellCount() == phi.cellCount();
    parallelFor(0, padded.size.z, 1, [&](int64_t k0, int64_t k1) {
        for (int k = int(k0); k < int(k1); ++k)
            for (int j = 0; j < padded.size.y; ++j)
                for (int i = 0; i < padded.size.x; ++i) {
                    const int ci = i - 1, cj = j - 1, ck = k - 1;
                    float v = h;
                    if (c.contains(ci, cj, ck)) {
                        v = phi.at(ci, cj, ck);
                        if (solids) v = std::max(v, -fs.solidPhi.at(ci, cj, ck) - 0.5f * h);
                    }
                    mFluidMeshPhi.at(i, j, k) = v;
                }
    });
    marchingCubes(mFluidMeshPhi, &mFluid.surfaceMesh);
    for (Vec3& q : mFluid.surfaceMesh.positions) q = fluidFrame.toWorld(q);
    for (Vec3& n : mFluid.surfaceMesh.normals) n = fluidFrame.dirToWorld(n);
    ++mFluid.surfaceVersion;
}

}  // namespace corrode
