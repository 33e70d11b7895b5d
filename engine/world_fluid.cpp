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
#include "fluid/ray_box.h"
#include "mesh/marching_cubes.h"
#include "world.h"

namespace corrode {

namespace {

uint64_t mix64(uint64_t h, uint64_t v) {
    h ^= v + 0x9e3779b97f4a7c15ull + (h << 6) + (h >> 2);
    return h;
}
uint64_t floatBits(float f) {
    uint32_t u;
    std::memcpy(&u, &f, sizeof u);
    return u;
}

// What a body's fluid samples depend on besides its level set's values (body_view.h
// fluidSolid): the pose, the rigid motion (eq 6) and the grid's shape. The centre of mass only
// where the velocity can depend on it: velocityAt = v + w x (p - com) with w all zero makes the
// cross product +-0, and v + (+-0) is v bit for bit unless a component of v is -0 (or com is
// not finite), so an eroding static body keeps its key while its centre of mass moves.
uint64_t solidSampleKey(const Body& b) {
    uint64_t h = mix64(0, 0x51d5a11e);
    const Transform& p = b.pose();
    for (float f : {p.translation.x, p.translation.y, p.translation.z, p.rotation.w, p.rotation.x, p.rotation.y,
                    p.rotation.z, p.scale})
        h = mix64(h, floatBits(f));
    const Vec3 v = b.rigid.linearVelocity, w = b.rigid.angularVelocity, com = b.rigid.worldCom();
    for (float f : {v.x, v.y, v.z, w.x, w.y, w.z}) h = mix64(h, floatBits(f));
    bool comFree = w.x == 0.0f && w.y == 0.0f && w.z == 0.0f;
    for (int a = 0; a < 3; ++a) comFree = comFree && (v[a] != 0.0f || !std::signbit(v[a])) && std::isfinite(com[a]);
    if (!comFree)
        for (int a = 0; a < 3; ++a) h = mix64(h, floatBits(com[a]));
    const GridShape& g = b.levelSet.shape();
    for (int a = 0; a < 3; ++a) h = mix64(mix64(h, uint64_t(uint32_t(g.size[a]))), floatBits(g.origin[a]));
    return mix64(h, floatBits(g.spacing));
}

// The fluid-frame boxes outside which the body's fluid samples cannot have changed, from the
// bricks changed since (t->bricks, made unique; BodyView::fluidBoxOfCells). False when most
// bricks changed (sampling all is cheaper).
bool changedBoxes(const Body& b, const Transform& fluidFrame, float reach, FluidSolidTrack* t) {
    std::sort(t->bricks.begin(), t->bricks.end());
    t->bricks.erase(std::unique(t->bricks.begin(), t->bricks.end()), t->bricks.end());
    const BrickMask& mask = b.levelSet.bricks;
    if (t->bricks.size() * 2 > size_t(mask.brickCount())) return false;
    const BodyView view = b.view();
    t->boxes.clear();
    for (int64_t brick : t->bricks) {
        Vec3i lo, hi;
        mask.cellRange(brick, &lo, &hi);
        std::pair<Vec3, Vec3> box;
        view.fluidBoxOfCells(lo, hi, fluidFrame, reach, &box.first, &box.second);
        t->boxes.push_back(box);
    }
    return true;
}

}  // namespace

void World::noteFluidChanges(const Body& body) {
    for (FluidSolidTrack& t : mFluidScratch.solidTracks) {
        if (t.id != body.id) continue;
        // New grids (a body added or rebuilt: its mesher is fresh) or an edit from outside (the
        // mass sums start over): what changed is not known.
        if (body.meshVersion == 0 || !body.massCache.valid) t.valid = false;
        if (!t.valid) return;
        t.bricks.insert(t.bricks.end(), body.massDirty.begin(), body.massDirty.end());
        if (t.bricks.size() > 2 * size_t(body.levelSet.bricks.brickCount())) {  // bounded
            std::sort(t.bricks.begin(), t.bricks.end());
            t.bricks.erase(std::unique(t.bricks.begin(), t.bricks.end()), t.bricks.end());
        }
        return;
    }
}

void fitFluidCells(const Vec3& extent, int cellsAlongLongest, FluidConfig* config) {
    const float longest = std::max(extent.x, std::max(extent.y, extent.z));
    config->spacing = longest / float(cellsAlongLongest);
    for (int a = 0; a < 3; ++a) config->resolution[a] = std::max(4, int(std::lround(extent[a] / config->spacing)));
}

FluidSolidView World::fluidView(const Body& b) const {
    // The body's level set and rigid velocity (eq 6) at a fluid-frame point, through both poses.
    return b.view().fluidSolid(mFluid.config.pose);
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
    mFluidScratch.solidTracks.clear();  // the samples start afresh
    mFluid.built = true;
    mFluid.stats = FluidStats{};
    // The solids first, so the starting volume counts only the liquid outside them.
    mFluidScratch.views.clear();
    for (const Body& b : mBodies) {
        FluidSolidView v = fluidView(b);
        v.version = 0;
        mFluidScratch.views.push_back(std::move(v));
    }
    updateSolids(mFluidScratch.views, &mFluid.state);
    fillLiquidAcid();  // the baths' acid liquid (world_liquid_chem.cpp)
    mFluid.initialVolume = mFluid.state.surface.volume();
    mFluid.volume = FluidPart::VolumeLedger{};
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
    e.position = rayEntryClamped(p, e.direction, lo, hi);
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
    mFluidScratch.views.clear();
    mFluidScratch.views.reserve(mBodies.size());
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
        mFluidScratch.views.push_back(std::move(v));
    }
    // A body the fluid samples again (its version changed) whose samples are of a version it
    // tracked, at the same pose, motion and grid: the fluid samples only around the bricks
    // changed since (bitwise the same samples). Tracks follow the bodies by id.
    std::vector<FluidSolidTrack>& tracks = mFluidScratch.solidTracks;
    tracks.erase(std::remove_if(tracks.begin(), tracks.end(),
                                [&](const FluidSolidTrack& t) {
                                    return std::none_of(mBodies.begin(), mBodies.end(),
                                                        [&](const Body& b) { return b.id == t.id; });
                                }),
                 tracks.end());
    tracks.reserve(tracks.size() + mBodies.size());  // the views point into it: no reallocation below
    // (m, world: past every fluid node from any grid's border)
    const float fluidDiagonal = glm::length(Vec3(mFluid.config.resolution) * mFluid.config.spacing) * fluidFrame.scale;
    for (size_t i = 0; i < mBodies.size(); ++i) {
        const Body& b = mBodies[i];
        FluidSolidView& v = mFluidScratch.views[i];
        auto cached = std::find_if(fs.solidCache.begin(), fs.solidCache.end(),
                                   [&](const FluidSolidSamples& c) { return c.id == b.id; });
        if (cached != fs.solidCache.end() && cached->version == v.version) continue;  // kept as is
        auto t = std::find_if(tracks.begin(), tracks.end(), [&](const FluidSolidTrack& x) { return x.id == b.id; });
        if (t == tracks.end()) {
            tracks.emplace_back();
            t = tracks.end() - 1;
            t->id = b.id;
        }
        const uint64_t key = solidSampleKey(b);
        const float reach = 2.0f * (fluidDiagonal + glm::length(b.levelSet.shape().extent()) * b.pose().scale);
        if (cached != fs.solidCache.end() && t->valid && t->version == cached->version && t->key == key &&
            changedBoxes(b, fluidFrame, reach / b.pose().scale, &*t)) {
            v.changed = &t->boxes;
            v.baseVersion = t->version;
        }
        t->resampling = true;
        t->nextVersion = v.version;
        t->nextKey = key;
    }
    updateSolids(mFluidScratch.views, &fs);
    for (FluidSolidTrack& t : tracks) {
        if (!t.resampling) continue;
        t.resampling = false;
        t.valid = true;  // sampled from the grids as they are: changes are listed from here on
        t.version = t.nextVersion;
        t.key = t.nextKey;
        t.bricks.clear();
    }
    for (FluidSolidView& v : mFluidScratch.views) v.changed = nullptr;
    coupleBodies();
    // The coupled bodies moved with their velocity for one step since the last call (the rigid
    // stage runs after this one), none before the first.
    if (fs.steps > 0)
        for (CoupledBody& c : fs.coupling.bodies) c.movedFor = dt;
    // Gravity is the world's, in the fluid's frame.
    mFluid.settings.gravity = fluidFrame.dirToLocal(gravity);
    // The rigid stage moves a body by dt (v + g dt (S + 1) / (2 S)) over its S sub-steps (each adds
    // its gravity before its move), v the velocity after this stage; the coupling ends with the
    // body's velocity v_start + dv + g dt, which its faces hold as the rigid motion for the next
    // step. So that the two agree (the body moves with the velocity the liquid saw), the coupling
    // starts from v_start = v - g dt (S - 1) / (2 S): else a body at rest is seen sinking at
    // g dt 3/8 (6 cm/s at 60 Hz, 4 rigid sub-steps).
    // A body that rested on a contact in the last rigid step (the floor, a pillar, another body)
    // did not fall between its sub-steps: the contacts took its gravity, so it keeps v as it is.
    if (!fs.coupling.bodies.empty()) {
        const int S = std::clamp(settings.rigid.substeps, 1, 16);
        const Vec3 lag = mFluid.settings.gravity * (dt * float(S - 1) / float(2 * S));
        std::vector<BodyId>& supported = mFluidScratch.coupledSupported;
        supported.clear();
        for (const RigidContact& k : mRigid.solver.contacts()) {
            if (!(k.maxNormalImpulse > 0.0f)) continue;
            for (int i : {k.bodyA, k.bodyB})
                if (i >= 0 && size_t(i) < mBodies.size()) supported.push_back(mBodies[size_t(i)].id);
        }
        std::sort(supported.begin(), supported.end());
        for (CoupledBody& c : fs.coupling.bodies)
            if (!std::binary_search(supported.begin(), supported.end(), BodyId(c.id))) c.velocity -= lag;
    }
    const double sedimentBefore = suspendedSediment(fs);
    if (mFluid.hoseOn || !mLiquidAcid.emitters.empty()) {
        FluidSettings withHose = mFluid.settings;
        if (mFluid.hoseOn) withHose.emitters.push_back(mFluid.hose);
        withHose.emitters.insert(withHose.emitters.end(), mLiquidAcid.emitters.begin(), mLiquidAcid.emitters.end());
        mFluid.stats = stepFluid(withHose, dt, &fs);
    } else {
        mFluid.stats = stepFluid(mFluid.settings, dt, &fs);
    }
    mFluid.volume.added += mFluid.stats.volumeAdded;
    mFluid.volume.drained += mFluid.stats.volumeDrained;
    mFluid.volume.outflow += mFluid.stats.volumeOutflow;
    mFluid.volume.corrected += mFluid.stats.volumeCorrected;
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
    if (!fs.coupling.bodies.empty()) pushBodies(dt);
    mFlags.fluidSubstepCapHit |= mFluid.stats.substepCapHit;
    mFlags.pressureNotConverged |= !mFluid.stats.pressureConverged;
    mFluid.surfaceMeshStale = true;  // meshed when read (liquidMesh)
}

void World::coupleBodies() {
    // Two-way coupling, the rigid fluid method (fluid/rigid_coupling.h): every dynamic body
    // awake in the fluid's box takes part in the projection as fluid of its own density, and
    // the liquid's pressure and viscous stress on it come back as a change of its velocity.
    RigidCouplingState& cs = mFluid.state.coupling;
    cs.bodies.clear();
    if (!mFluid.twoWay) return;
    const FluidState& fs = mFluid.state;
    const Transform frame = mFluid.config.pose;
    const Vec3 lo = frame.toWorld(fs.cells.origin), hi = frame.toWorld(fs.cells.origin + fs.cells.extent());
    const Mat3 toFluid = glm::mat3_cast(glm::inverse(frame.rotation));
    for (const Body& b : mBodies) {
        if (!b.dynamic() || b.rigid.sleeping) continue;
        const float m = b.rigid.mass();
        if (!(m > 0.0f) || !(b.mass.volume > 0.0)) continue;
        Vec3 blo, bhi;
        boxThroughPoses(b.localMin, b.localMax, b.pose(), Transform{}, &blo, &bhi);
        if (glm::any(glm::lessThan(bhi, glm::min(lo, hi))) || glm::any(glm::greaterThan(blo, glm::max(lo, hi))))
            continue;
        CoupledBody c;
        c.id = b.id;
        c.mass = m;
        c.density = float(b.mass.mass / b.mass.volume);
        c.com = frame.toLocal(b.rigid.worldCom());
        c.inverseInertia = toFluid * b.rigid.worldInverseInertia() * glm::transpose(toFluid);
        c.velocity = frame.dirToLocal(b.rigid.linearVelocity);
        c.angularVelocity = frame.dirToLocal(b.rigid.angularVelocity);
        cs.bodies.push_back(c);
    }
}

void World::pushBodies(float dt) {
    // The change of velocity the coupling gave each body (gravity excluded: stepRigid adds it),
    // and the damping of FluidPart::damping (0 by default), times the body's submerged fraction.
    const RigidCouplingState& cs = mFluid.state.coupling;
    const Transform frame = mFluid.config.pose;
    const float h = mFluid.state.cells.spacing * frame.scale;
    for (const CoupledBody& c : cs.bodies)
        for (Body& b : mBodies) {
            if (b.id != c.id) continue;
            b.rigid.linearVelocity += frame.dirToWorld(c.deltaVelocity);
            b.rigid.angularVelocity += frame.dirToWorld(c.deltaAngularVelocity);
            // The fluid box's walls hold the coupled bodies in (the liquid cannot follow a body
            // through them): a body whose box would pass a wall this step loses its velocity
            // through it (fluid frame).
            Vec3 flo, fhi;
            boxThroughPoses(b.localMin, b.localMax, b.pose(), frame, &flo, &fhi);
            Vec3 v = frame.dirToLocal(b.rigid.linearVelocity);
            const Vec3 wlo = mFluid.state.cells.origin, whi = wlo + mFluid.state.cells.extent();
            bool held = false;
            for (int a = 0; a < 3; ++a) {
                if (mFluid.settings.faces[2 * a].kind != FluidBoundary::Kind::Open && v[a] < 0.0f &&
                    flo[a] + v[a] * dt < wlo[a])
                    v[a] = 0.0f, held = true;
                if (mFluid.settings.faces[2 * a + 1].kind != FluidBoundary::Kind::Open && v[a] > 0.0f &&
                    fhi[a] + v[a] * dt > whi[a])
                    v[a] = 0.0f, held = true;
            }
            if (held) b.rigid.linearVelocity = frame.dirToWorld(v);
            if (mFluid.damping > 0.0f && b.mass.volume > 0.0) {
                const float wet = std::min(1.0f, float(double(c.submergedCells) * h * h * h / b.mass.volume));
                const float keep = std::exp(-mFluid.damping * wet * dt);
                const Vec3 liquid = frame.dirToWorld(c.liquidVelocity);
                b.rigid.linearVelocity = liquid + (b.rigid.linearVelocity - liquid) * keep;
                b.rigid.angularVelocity *= keep;
            }
            break;
        }
}

const TriMesh& World::liquidMesh() const {
    if (mFluid.surfaceMeshStale) meshLiquidSurface();
    return mFluid.surfaceMesh;
}

void World::meshLiquidSurface() const {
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
    if (!(mFluidScratch.meshPhi.shape() == padded)) mFluidScratch.meshPhi.reset(padded);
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
                    mFluidScratch.meshPhi.at(i, j, k) = v;
                }
    });
    marchingCubes(mFluidScratch.meshPhi, &mFluid.surfaceMesh);
    for (Vec3& q : mFluid.surfaceMesh.positions) q = fluidFrame.toWorld(q);
    for (Vec3& n : mFluid.surfaceMesh.normals) n = fluidFrame.dirToWorld(n);
    ++mFluid.surfaceVersion;
    mFluid.surfaceMeshStale = false;
}

}  // namespace corrode
