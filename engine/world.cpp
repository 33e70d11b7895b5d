#include "world.h"

#include <algorithm>
#include <cmath>
#include <limits>

#include "body/components.h"
#include "body_fields.h"
#include "levelset/reinit.h"
#include "model/build.h"
#include "model/obj_import.h"
#include "rigid/rigid_shape.h"

namespace corrode {

namespace {

// Grids a piece of this body is cropped onto: phi and its co-located fields that it has.
int pieceGridCount(const Body& b) {
    int n = 1;
    for (const BodyField& f : kBodyFields) n += f.in(b).cellCount() > 0 ? 1 : 0;
    return n;
}

}  // namespace

std::string World::addBody(const BodyDef& def, BodyId* id) {
    // The same ranges the scene format documents (docs/scene-format.md), so that a body built
    // from code gets an error, not an assertion.
    if (!(def.bandCells >= 3.0f && def.bandCells <= 8.0f))
        return "body '" + def.name + "': band_cells " + std::to_string(def.bandCells) +
               " is outside [3, 8]";
    const int minRes = minResolution(def.bandCells);
    if (def.resolution < minRes || def.resolution > 512)
        return "body '" + def.name + "': resolution " + std::to_string(def.resolution) +
               " is outside [" + std::to_string(minRes) + ", 512] (twice the padding of " +
               std::to_string(paddingCells(def.bandCells)) + " cells, plus 2)";
    if (std::string err = validateDensity(def.density); !err.empty())
        return "body '" + def.name + "': density: " + err;

    Body body;
    body.name = def.name;
    body.color = def.color;
    if (!def.objPath.empty()) {
        ObjMesh obj;
        ObjResult r = loadObj(def.objPath, &obj);
        if (!r.ok) return r.error;
        const GridShape shape = fitGridShape(obj.bounds, def.resolution, def.bandCells);
        meshToLevelSet(obj, shape, def.bandCells, &body.levelSet, &r);
        if (!r.ok) return r.error;
    } else {
        if (def.shape.empty()) return "body '" + def.name + "': no shape";
        const GridShape shape = fitGridShape(def.shape.bounds(), def.resolution, def.bandCells);
        buildLevelSet(def.shape, shape, def.bandCells, &body.levelSet);
    }
    if (std::string err = validateMaterial(def.material); !err.empty())
        return "body '" + def.name + "': material: " + err;
    fillDensity(def.density, body.levelSet.shape(), &body.density);
    body.material = def.material;
    if (std::string err = validateErosionMaterial(def.erosion); !err.empty())
        return "body '" + def.name + "': erosion: " + err;
    body.erosion.erodible = def.erodible;
    body.erosion.acceptsDeposits = def.acceptsDeposits;
    body.erosion.material = def.erosion;
    body.erosion.depositDensity = def.depositDensity;
    if (def.criticalShearMap) {
        if (std::string err = validateCriticalShear(def.criticalShear); !err.empty())
            return "body '" + def.name + "': critical shear map: " + err;
        buildCriticalShearMap(def.criticalShear, body.levelSet.shape(), &body.erosion.criticalShear);
    }
    resetChemGrids(body.levelSet.shape(), settings.chemistry, settings.trackGas, &body.chem);
    // The chemistry's buffers are mapped now, not in the body's first step.
    prepareChemScratch(body.levelSet, &body.corrosionScratch.speed, &body.corrosionScratch.chem);

    body.rigid.pose = def.pose;
    body.rigid.dynamic = def.dynamic;
    body.rigid.friction = def.friction;
    body.rigid.restitution = def.restitution;
    updateMassProperties(&body);
    body.rigid.linearVelocity = def.velocity;
    body.rigid.angularVelocity = def.angularVelocity;
    remesh(&body);
    // Erosion's speed sites are found now, with the memory their next updates and samples write
    // mapped (written once), not in the first steps that sample: those first-touch page faults
    // made the sand castle's first two frames 81-91 ms against ~13. The same sites as a first
    // sample finds (phi is unchanged until then; a changed brick is found again by the update).
    if ((body.erosion.erodible && settings.erosion) || (body.erosion.acceptsDeposits && settings.deposition)) {
        findSpeedSites(&body);
        reserveSpeedSites(1.5f, &body.erosion.sites);
        BodyErosion::Accumulated& acc = body.erosion.accumulated;
        const size_t n = body.erosion.sites.cells.capacity();
        acc.cells.reserve(n);
        acc.sum.resize(n);
        acc.sum.clear();
        const size_t cells = acc.cells.size();
        acc.cells.resize(n);
        acc.cells.resize(cells);
        // So are the buffers the surface moves, the mesher and a split grow as the erosion
        // spreads (the first redistancing's slots, the moving sites, the mesher's record of the
        // cells it meshed, the components' labels): in the castle's first second of erosion they
        // were ~1600 page faults (~14 ms of CPU on these machines) in two frames. The labels are
        // kept for grids up to kReservedLabelBytes (a 512^3 wall would map 512 MiB for them).
        reserveSurfaceMove(body.levelSet, 1.5f, &body.erosion.scratch);
        int64_t active = 0;
        for (int64_t b = 0; b < body.levelSet.bricks.brickCount(); ++b) active += body.levelSet.bricks.active(b) ? 1 : 0;
        body.mesher.reserveSeen(std::min(body.levelSet.bricks.brickCount(), active + active / 2));
        constexpr size_t kReservedLabelBytes = size_t(32) << 20;
        LabelGrid& labels = mSplit.components.labels;
        const size_t cellCount = size_t(body.levelSet.phi.cellCount());
        if (cellCount * sizeof(int32_t) <= kReservedLabelBytes && labels.data().capacity() < cellCount)
            labels.reset(body.levelSet.shape(), -1);
    }

    mSplit.reserveCells = std::max(mSplit.reserveCells, size_t(body.levelSet.phi.cellCount()));
    mSplit.reserveGrids = std::max(mSplit.reserveGrids, pieceGridCount(body));
    reservePieceStorage(size_t(-1));

    body.id = mClock.nextId++;
    if (id) *id = body.id;
    mBodies.push_back(std::move(body));
    return {};
}

void World::reservePieceStorage(size_t mapBytes) {
    // A split keeps its largest piece on the body's grids and copies the others out (separate):
    // storage for one piece the size of the largest body (one buffer per grid of a piece) is
    // mapped when a body is added, rather than in the frame it breaks, and made again a little
    // each step once a split has taken it.
    // One buffer for phi and one per co-located field (body_fields.h) a body has or will have
    // (the gas once tracked).
    if (settings.reservePieceStorage && mSplit.reserveCells > 0)
        mSplit.pool.reserve(mSplit.reserveCells, std::max(mSplit.reserveGrids, settings.trackGas ? 5 : 4), mapBytes);
}

void World::addBuiltBody(Body body) {
    mSplit.reserveCells = std::max(mSplit.reserveCells, size_t(body.levelSet.phi.cellCount()));
    mSplit.reserveGrids = std::max(mSplit.reserveGrids, pieceGridCount(body));
    reservePieceStorage(size_t(-1));
    body.mesher.clear();
    body.levelSet.bricks.setAll(BrickMask::Dirty);
    body.meshVersion = 0;
    remesh(&body);
    mClock.nextId = std::max(mClock.nextId, body.id + 1);
    if (SplitTrack* t = splitTrack(body.id)) t->valid = false;  // a new body (a load) under that id
    mBodies.push_back(std::move(body));
}

void World::restoreClock(const Clock& c) {
    mClock.time = c.time;
    mClock.steps = c.steps;
    mClock.nextId = std::max(c.nextId, mClock.nextId);
    mLedger.dissolvedMass = c.dissolvedMass;
}

Body* World::findBody(BodyId id) {
    for (auto& b : mBodies)
        if (b.id == id) return &b;
    return nullptr;
}

void World::remesh(Body* body) {
    // The bricks whose phi changed are Dirty until the mesher has seen them: the mass sums of
    // exactly those are redone (step 5).
    const BrickMask& mask = body->levelSet.bricks;
    for (int64_t b = 0; b < mask.brickCount(); ++b)
        if (mask.dirty(b)) body->massDirty.push_back(b);
    noteFluidChanges(*body);
    // The erosion speed's sites: those of the changed bricks found again at the next sample.
    noteSpeedSitesChanged(mask, &body->erosion.sites);
    body->mesher.update(&body->levelSet);
    if (body->mesher.remeshedBrickCount() == 0 && body->meshVersion > 0) return;
    ++body->meshVersion;
    // Contact points are thinned from the mesh when a contact may need them (stepRigid).
    body->contactPointsStale = true;
    body->mesher.bounds(&body->localMin, &body->localMax);
}

void World::refreshContactPoints(float dt) {
    // Points on a body's surface are tested against the other body's SDF (and a dynamic body's
    // against the ground), so only pairs with a dynamic body ever use them. A dynamic body always
    // may (the ground); a static one only while a dynamic body's box comes within a few cells of
    // its own. Thinning is a sort of every mesh vertex, a large part of a re-mesh, and a static
    // wall being corroded needs none of it.
    auto thin = [this](Body& b) {
        decimateSurfacePoints(b.mesh().positions, b.levelSet.spacing(), &b.contactPoints, &mRigid.decimate);
        b.contactPointsStale = false;
    };
    bool anyDynamic = false;
    for (Body& b : mBodies) {
        anyDynamic |= b.dynamic();
        if (b.dynamic() && b.contactPointsStale) thin(b);
    }
    if (!anyDynamic) return;
    for (Body& b : mBodies) {
        if (b.dynamic() || !b.contactPointsStale) continue;
        Vec3 lo, hi;
        b.view().worldBounds(&lo, &hi);
        bool near = false;
        for (size_t j = 0; j < mBodies.size() && !near; ++j) {
            const Body& d = mBodies[j];
            if (!d.dynamic()) continue;
            Vec3 dlo, dhi;
            d.view().worldBounds(&dlo, &dhi);
            // How far the dynamic body's surface may travel this step, plus the speculative gap
            // and a few cells of either grid.
            const float reach = dt * (glm::length(d.rigid.linearVelocity) +
                                      glm::length(d.rigid.angularVelocity) * glm::length(dhi - dlo));
            const float margin = settings.rigid.speculativeDistance + reach +
                                 4.0f * std::max(b.levelSet.spacing(), d.levelSet.spacing());
            near = glm::all(glm::lessThanEqual(lo - margin, dhi)) &&
                   glm::all(glm::lessThanEqual(dlo, hi + margin));
        }
        if (near) thin(b);
    }
}

void World::updateMassProperties(Body* body) {
    body->mass = measure(*body);
    setRigidMass(body);
}

MassProperties World::measure(Body& body) {
    // Every brick when the cache is new or the body was edited from outside (massDirty cannot
    // know what changed), else the bricks collected since the last sum: each once (the mesher's
    // Dirty bricks and the surface step's changed list name most of them twice; a brick's sums
    // do not depend on the order, their total is in brick order).
    std::sort(body.massDirty.begin(), body.massDirty.end());
    body.massDirty.erase(std::unique(body.massDirty.begin(), body.massDirty.end()), body.massDirty.end());
    noteSplitChanges(body);
    const MassProperties m = corrode::updateMassProperties(
        body.levelSet, body.density, settings.volumeMethod, &body.massDirty, &body.massCache);
    body.massDirty.clear();
    return m;
}

SplitTrack* World::splitTrack(BodyId id) {
    for (SplitTrack& t : mSplit.tracks)
        if (t.id == id) return &t;
    return nullptr;
}

void World::noteSplitChanges(const Body& body) {
    // What measure() is about to sum again is every brick whose phi changed since the last
    // measure, unless the sums start over (a new body, an edit from outside, another grid): then
    // what changed is not known.
    SplitTrack* t = splitTrack(body.id);
    if (!t || !t->valid) return;
    const MassCache& c = body.massCache;
    if (body.meshVersion == 0 || !c.valid || !(c.shape == body.levelSet.shape()) || c.method != settings.volumeMethod) {
        t->valid = false;
        return;
    }
    t->bricks.insert(t->bricks.end(), body.massDirty.begin(), body.massDirty.end());
    if (t->bricks.size() > size_t(body.levelSet.bricks.brickCount())) t->valid = false;  // the whole check is cheaper
}

void World::setRigidMass(Body* body) {
    const Mat3 inertia(body->mass.inertia);
    body->rigid.setMassProperties(float(body->mass.mass), Vec3(body->mass.centerOfMass), inertia);
}

void World::fire(Shot shot) {
    shot.time = mClock.time;
    mShots.pending.push_back(shot);
    mShots.recorded.shots.push_back(shot);
}

void World::markShapeChanged(BodyId id) { mEdited.push_back(id); }

void World::restoreLevelSet(Body* body) {
    // An edit from outside may leave values past the band and a surface in bricks not flagged
    // Active (the mesher and the solvers skip those: a stale flag breaks the mesh). Put the
    // level set's conventions back (level_set.h): clamp to the band, flag, re-mesh everything.
    // Neither changes a cell's occupancy, so the body's mass is what the edit made it. The
    // field is not redistanced here (that would move mass a little, ~1e-5); the corrosion
    // step redistances once the surface moves.
    LevelSet& ls = body->levelSet;
    const float w = ls.bandWidth();
    for (float& v : ls.phi.data()) v = std::clamp(v, -w, w);
    ls.updateActiveBricks();
    ls.bricks.setAll(BrickMask::Dirty);
    body->massCache.valid = false;  // sum every brick
    body->contactPointsStale = true;
}

void World::playReplay(const Replay& replay) {
    mShots.playback = replay;
    mShots.player.reset();
}

void World::stepProjectiles(float dt) {
    // Shots due from a replay: those timed before the middle of this step, so a replay recorded
    // at this step rate fires each shot on the very step it was fired on.
    mShots.player.due(mShots.playback, mClock.time + 0.5 * dt, &mShots.pending);
    for (const Shot& s : mShots.pending) {
        mShots.balls.fire(s);
        mLedger.acidFired += s.params.acid;
    }
    mShots.pending.clear();
    mShots.targets.resize(mBodies.size());
    for (size_t i = 0; i < mBodies.size(); ++i)
        mShots.targets[i] = mBodies[i].view().projectileTarget();
    mShots.hits.clear();
    ProjectileSettings ps = settings.projectiles;  // balls land on the rigid ground (a splash, no film)
    ps.ground = settings.rigid.ground;
    ps.groundHeight = settings.rigid.groundHeight;
    mLedger.acidMissed += mShots.balls.step(dt, gravity, ps, mShots.targets, &mShots.hits);
    mFlags.projectileHits = 0;
    for (const ProjectileHit& h : mShots.hits) {
        // The display's log of impacts (splashes and ground stains; nothing here reads it).
        ProjectileImpact im;
        im.sequence = mImpactCount++;
        im.time = mClock.time + dt;
        im.point = h.worldPoint;
        im.normal = h.worldNormal;
        im.radius = h.radius;
        im.acid = h.acid;
        im.body = h.ground ? -1 : mBodies[size_t(h.body)].id;
        if (mImpacts.size() >= kImpactLog) mImpacts.erase(mImpacts.begin());
        mImpacts.push_back(im);
        if (h.ground) continue;
        ++mFlags.projectileHits;
        Body& b = mBodies[size_t(h.body)];
        // The ball's radius in the body's frame, as pours do; acid that finds no film cell
        // (a ball grazing the grid's edge) is spilled, not lost.
        const double landed =
            depositAcid(h.localPoint, h.radius / b.pose().scale, h.acid, b.levelSet, &b.chem, &b.ledger);
        if (!(landed > 0.0)) mLedger.acidSpilled += h.acid;
        b.rigid.wake();
    }
}

void World::step(float dt) {
    mProfile = StepProfile{};
    mFlags = StepFlags{};
    ScopedTimer total(&mProfile.total);
    applyEdits();               // level sets edited from outside (markShapeChanged)
    // 0. Acid balls fly and land on the films (section 6); baths and pours (acid_sources.h).
    stepProjectiles(dt);
    applyAcidSources(dt);
    //    The liquid (section 3): the solids through their poses (4.1), then its step (eq 1).
    //    With the acid in the liquid (world_liquid_chem.cpp): pours as emitters, the outflow
    //    booked, balls inside the liquid dissolve into it.
    beginLiquidAcid(dt);
    stepFluidStage(dt);
    endLiquidAcid(dt);
    dissolveBallsInLiquid();
    //    Erosion and deposition (5.1-5.2, world_erosion.cpp): the sediment settles (eq 10) and
    //    the liquid's shear and settling are sampled for this step's speeds.
    beginErosion(dt);
    //    The liquid's acid: films under it dissolve, the reaction draws from it.
    reactWithLiquid(dt);
    // 1-3. The surface step, per solid (stepSurfaces): the speed sources write F on the interface
    //      cells, erosion and deposition (eqs 7-11) and the acid (eqs 13-17); ONE surface move
    //      (eq 2: extend, advect, redistance when due, the measured mass change); the exchanges
    //      after it: eroded mass into the liquid's sediment, deposited mass out of it, the acid
    //      follows the surface (section 6).
    stepSurfaces(dt);
    // 4. Marching cubes of the changed bricks.
    remeshChanged();
    // 5. Volume, mass, centre of mass and inertia (eqs 3-5); moving bodies eaten away dissolve.
    measureChanged();
    // 6. Pieces that broke apart become bodies of their own (section 4.3, eq 6).
    splitPieces();
    removeDissolvedBodies();
    // 7. Rigid dynamics with contacts through the signed distance fields.
    stepRigid(dt);
    // 8. The piece reserve a split took is made again, a few pages a step.
    reservePieceStorage(kReserveBytesPerStep);
    // 9. The films' gas vents: bubbles under the liquid (figure 1), the air elsewhere.
    stepBubbles(dt);
    mClock.time += dt;
    ++mClock.steps;
}

void World::applyEdits() {
    mShapeChanged.assign(mBodies.size(), 0);
    for (BodyId id : mEdited)
        for (size_t i = 0; i < mBodies.size(); ++i)
            if (mBodies[i].id == id && !mShapeChanged[i]) {
                mShapeChanged[i] = 1;
                restoreLevelSet(&mBodies[i]);
            }
    mEdited.clear();
}

void World::stepSurfaces(float dt) {
    // Per body: the speed sources write F on the interface cells (erosion and deposition, then
    // the acid), ONE surface move with their F, the exchanges after the motion (issue 22). The
    // acid's chemistry (eqs 13-17) and its mass normalisation and debt apply to the acid's share
    // of F alone (chem/corrosion.h); erosion's share is the liquid's shear and settling (eqs
    // 7-11, world_erosion.cpp), its measured mass goes to the sediment. The surface moves along
    // its normal, phi_t = F |grad phi| with F > 0 removing material (eq 2 with V = -F n). A body
    // with one source this step moves as that source alone would move it (moveAcidSurface or
    // moveSurface, chem/corrosion.h and erosion/surface_move.h); one with both moves once with
    // their sum (moveSharedSurface), the measured mass split between the two ledgers. A solid
    // with no speed is left bitwise untouched. With gas tracked, the films keep their gas here
    // and stepBubbles vents it (step 9).
    ChemistrySettings filmChemistry = settings.chemistry;
    if (settings.trackGas) filmChemistry.gasVentRate = 0.0f;
    for (size_t i = 0; i < mBodies.size(); ++i) {
        Body& b = mBodies[i];
        BodyErosion& e = b.erosion;
        // 1. The speed sources: erosion and deposition (sampled when due, summed until the
        //    surface moves: e.speed), the acid (corrosionScratch).
        sampleErosion(&b);
        // ChemistrySettings::acidSubsteps (issue 23's experiment, off by default): the acid's
        // stage in n sub-steps of dt / n when its fastest cell outran the cells clamp last step.
        int subs = 1;
        if (filmChemistry.acidSubsteps > 1 && b.acidClampRatio > 1.0f)
            subs = std::min(filmChemistry.acidSubsteps, int(std::ceil(b.acidClampRatio)));
        const float sdt = subs > 1 ? dt / float(subs) : dt;
        CorrosionStepResult r;
        r.chemistry = acidSpeed(b.material, filmChemistry, b.density, sdt, b.levelSet, &b.chem,
                                &b.corrosionScratch, &b.ledger, &mProfile);
        float fastest = r.chemistry.maxSpeed;
        const bool acid = r.chemistry.maxSpeed > 0.0f;
        const bool eroding = erosionSpeed(&b, acid);
        // 2. One surface move: extend, (the acid's share normalised), advect, redistance when
        //    due, the measured mass change.
        SurfaceMoveResult er;
        if (eroding && acid &&
            interfaceSpeedMax(b.levelSet, e.speed, &e.speedScratch.sources) > 0.0f) {
            SecondSpeedSource second;
            second.speed = &e.speed;
            second.timeScale = float(e.accumulated.time / double(sdt));
            second.redistanceCells = settings.erosionRedistanceCells;
            second.state = &e.move;
            second.scratch = &e.scratch;
            moveSharedSurface(b.material, filmChemistry, settings.advect, b.density, sdt, second,
                              &b.levelSet, &b.corrosionScratch, &b.ledger, &mProfile, &r, &er);
        } else {
            // One source at most moves: the other's F is 0 everywhere (both return at once).
            if (eroding) er = moveErodingSurface(&b);
            moveAcidSurface(b.material, filmChemistry, settings.advect, b.density, sdt, &b.levelSet,
                            &b.corrosionScratch, &b.ledger, &mProfile, &r);
        }
        mFlags.surfaceMoves += int(r.moved || er.moved);
        mFlags.redistancings += int(r.redistanced || er.redistanced);
        // 3. After the motion: the acid follows the surface; the eroded mass goes into the
        //    liquid's sediment, the deposited mass comes out of it.
        if (r.moved) r.strandedAcid = carryAcid(filmChemistry, b.levelSet, &b.chem, &b.corrosionScratch, &mProfile);
        exchangeSediment(i, er);
        // The sums moved the surface (or were all 0): the next move starts from none.
        if (eroding) {
            e.accumulated.samples = 0;
            e.accumulated.time = 0.0;
        }
        mFlags.substepCapHit |= r.advect.capHit;
        mFlags.nonFinite |= r.chemistry.nonFinite;
        if (r.moved) mShapeChanged[i] = 1;
        // The acid's further sub-steps (acidSubsteps), the acid alone: erosion moved with its
        // whole accumulated time in the first.
        for (int sub = 1; sub < subs; ++sub) {
            CorrosionStepResult rs;
            rs.chemistry = acidSpeed(b.material, filmChemistry, b.density, sdt, b.levelSet, &b.chem,
                                     &b.corrosionScratch, &b.ledger, &mProfile);
            fastest = std::max(fastest, rs.chemistry.maxSpeed);
            moveAcidSurface(b.material, filmChemistry, settings.advect, b.density, sdt, &b.levelSet,
                            &b.corrosionScratch, &b.ledger, &mProfile, &rs);
            mFlags.surfaceMoves += int(rs.moved);
            mFlags.redistancings += int(rs.redistanced);
            if (rs.moved) rs.strandedAcid = carryAcid(filmChemistry, b.levelSet, &b.chem, &b.corrosionScratch, &mProfile);
            mFlags.substepCapHit |= rs.advect.capHit;
            mFlags.nonFinite |= rs.chemistry.nonFinite;
            if (rs.moved) mShapeChanged[i] = 1;
        }
        // Against the clamp a whole step's move applies (moveAcidSurface's, acidStepClampCells).
        if (filmChemistry.acidSubsteps > 1)
            b.acidClampRatio = fastest * dt /
                               (acidStepClampCells(filmChemistry, settings.advect, b.levelSet, dt) * b.levelSet.spacing());
    }
}

void World::remeshChanged() {
    ScopedTimer t(&mProfile.mesh);
    for (size_t i = 0; i < mBodies.size(); ++i)
        if (mShapeChanged[i]) remesh(&mBodies[i]);
}

namespace {

// A moving piece dissolves below WorldSettings::minPieceVolume, with no mass, or under one cell of
// its own grid (h^3): a piece that small is a few samples of its level set, whose smoothed mass
// can sit well off its mesh (the soak's 0.4-cell octahedron on a 5.5 cm grid had its centre of
// mass 5.7 mm below its mesh's and lay with it 2.4 mm under the ground).
bool pieceTooSmall(const MassProperties& m, float spacing, double minVolume) {
    const double h = double(spacing);
    return m.volume < minVolume || m.volume < h * h * h || !(m.mass > 0.0);
}

}  // namespace

void World::measureChanged() {
    // A moving body that the acid has eaten down below the piece threshold dissolves (it could
    // have no mass left).
    mRemoved.assign(mBodies.size(), 0);
    ScopedTimer t(&mProfile.measures);
    for (size_t i = 0; i < mBodies.size(); ++i)
        if (mShapeChanged[i]) {
            Body& b = mBodies[i];
            b.mass = measure(b);
            if (b.dynamic() && pieceTooSmall(b.mass, b.levelSet.spacing(), settings.minPieceVolume)) {
                dissolve(b);
                accumulateTally(b.ledger.total, &mLedger.retired.total);
                mRemoved[i] = 1;
                mShapeChanged[i] = 0;
                continue;
            }
            setRigidMass(&b);
            b.rigid.wake();
        }
}

void World::splitPieces() {
    if (!settings.separatePieces) return;
    ScopedTimer t(&mProfile.pieces);
    const size_t n = mBodies.size();
    for (size_t i = 0; i < n; ++i)
        if (mShapeChanged[i]) separate(i);
}

namespace {

// A dissolving sliver's acid (its cropped grid `acid`, whose cell (0,0,0) is the parent's cell
// cellOffset) that lies within ceil(bandCells) + 1 cells of a cell of the kept component goes
// back onto the parent's acid grid (World::separate); what it moved is zeroed in `acid`, so
// dissolve() books only the rest. A chip farther off takes its acid with it.
void returnSliverAcid(const Components& comps, int keep, const Vec3i& cellOffset, ScalarGrid* acid,
                      Body* parent) {
    ScalarGrid& to = parent->chem.acid;
    if (acid->cellCount() == 0 || to.cellCount() == 0) return;
    const Vec3i n = acid->size(), m = to.size();
    const int reach = int(std::ceil(parent->levelSet.bandCells)) + 1;
    auto nearKept = [&](const Vec3i& c) {
        const Vec3i lo = glm::max(c - reach, Vec3i(0)), hi = glm::min(c + reach, m - 1);
        for (int z = lo.z; z <= hi.z; ++z)
            for (int y = lo.y; y <= hi.y; ++y)
                for (int x = lo.x; x <= hi.x; ++x)
                    if (comps.labels.at(x, y, z) == keep) return true;
        return false;
    };
    Vec3i lo(std::numeric_limits<int>::max()), hi(std::numeric_limits<int>::min());
    for (int k = 0; k < n.z; ++k)
        for (int j = 0; j < n.y; ++j)
            for (int i = 0; i < n.x; ++i) {
                float& a = acid->at(i, j, k);
                if (!(a > 0.0f)) continue;
                const Vec3i c = Vec3i(i, j, k) + cellOffset;
                if (c.x < 0 || c.y < 0 || c.z < 0 || c.x >= m.x || c.y >= m.y || c.z >= m.z) continue;
                if (!nearKept(c)) continue;
                to.at(c.x, c.y, c.z) += a;
                a = 0.0f;
                lo = glm::min(lo, c);
                hi = glm::max(hi, c);
            }
    if (lo.x <= hi.x) noteListedWrite(parent->levelSet.bricks, lo, hi, &parent->chem);
}

}  // namespace

void World::separate(size_t index) {
    // Scratch kept across steps: allocating tens of MB per split would be a visible hitch.
    Components& comps = mSplit.components;
    {
        // One piece at the last check and every change since listed: a check of the boxes
        // around the changed bricks proves most steps that nothing broke off (stillConnected);
        // else the whole grid is labelled.
        const BodyId id = mBodies[index].id;
        SplitTrack* t = splitTrack(id);
        if (!t) {
            mSplit.tracks.push_back({id, false, {}});
            t = &mSplit.tracks.back();
        }
        const bool proven = t->valid && stillConnected(mBodies[index].levelSet, t->bricks, &mSplit.connectivity);
        t->bricks.clear();
        if (proven) return;
        findComponents(mBodies[index].levelSet, &comps, /*labelOne=*/false);
        t->valid = comps.count == 1;
        if (comps.count <= 1) return;
        t->valid = false;  // the kept piece is checked whole next time
    }

    // The largest piece stays on the body's own grids and keeps its id (and stays static if the
    // body was): only the other pieces are copied out (a chunk cut from a wall costs the chunk's
    // size, not the wall's).
    int largest = 0;
    for (int c = 1; c < comps.count; ++c)
        if (comps.cellCounts[size_t(c)] > comps.cellCounts[size_t(largest)]) largest = c;

    std::vector<Piece>& pieces = mSplit.pieces;
    Body& parent = mBodies[index];
    // Every co-located field the parent has (body_fields.h) is cropped onto the pieces: density
    // with phi (the pieces are measured from it), the others as carried fields, in list order.
    std::vector<size_t> carried;  // kBodyFields indices of the carried fields
    {
        std::vector<const ScalarGrid*> fields;
        PieceOptions options;
        for (size_t f = 0; f < kBodyFields.size(); ++f) {
            const ScalarGrid& g = kBodyFields[f].in(parent);
            if (f == kDensityField || g.cellCount() == 0) continue;
            // Amounts (acid, gas): each cell's goes to one piece; the others (temperature, tau_c)
            // are copied.
            if (kBodyFields[f].amount) options.amountFields |= 1u << fields.size();
            carried.push_back(f);
            fields.push_back(&g);
        }
        // The pieces' grids go on storage that the World reserved or that bodies gone before gave
        // back, and each piece is measured (eqs 3-5, per brick) as it is cropped.
        options.pool = &mSplit.pool;
        options.measure = true;
        options.method = settings.volumeMethod;
        options.keep = largest;
        extractPieces(parent.levelSet, parent.density, fields, comps, &pieces, options);
    }
    std::vector<ScalarGrid*> amounts;
    for (size_t f : carried)
        if (kBodyFields[f].amount) amounts.push_back(&kBodyFields[f].in(parent));
    const MassProperties keptMass = keepPieceInPlace(comps, largest, parent.density, amounts,
                                                     settings.volumeMethod, &parent.levelSet,
                                                     &parent.massCache);
    // Acid and gas left with the other pieces: keepPieceInPlace wrote only within 2 cells
    // (its owner search) of their boxes.
    for (int c = 0; c < comps.count; ++c)
        if (c != largest)
            noteListedWrite(parent.levelSet.bricks, comps.boxMin[size_t(c)] - 2, comps.boxMax[size_t(c)] + 2,
                            &parent.chem);

    const RigidBody parentRigid = parent.rigid;
    // The parent's totals are kept whole (in the world's retired totals) and every piece's start
    // afresh. The kept piece goes on owing the parent's mass debt (repaid as it corrodes) and
    // counting its motion since the last redistancing: it is the same solid, less the pieces.
    accumulateTally(parent.ledger.total, &mLedger.retired.total);
    parent.ledger.total = ChemTally{};
    std::vector<Body> created;
    for (int p = 0; p < comps.count; ++p) {
        const bool kept = p == largest;
        Body fresh;
        Body& piece = kept ? mBodies[index] : fresh;
        if (kept) {
            // Its mass sums were brought up to date in place; its mesh is redone where it changed.
            piece.mass = keptMass;
        } else {
            Piece& src = pieces[size_t(p)];
            piece.name = parent.name;
            piece.color = parent.color;
            piece.material = parent.material;
            piece.erosion.erodible = parent.erosion.erodible;
            piece.erosion.acceptsDeposits = parent.erosion.acceptsDeposits;
            piece.erosion.material = parent.erosion.material;
            piece.erosion.depositDensity = parent.erosion.depositDensity;
            piece.levelSet = std::move(src.levelSet);
            piece.density = std::move(src.density);
            for (size_t k = 0; k < carried.size(); ++k) kBodyFields[carried[k]].in(piece) = std::move(src.fields[k]);
            // The per-brick sums were made during the crop: measure() only adds them up (bitwise
            // what summing every brick again would give).
            piece.massCache = std::move(src.massCache);
            piece.mass = measure(piece);
        }
        // Small pieces dissolve; the largest too if it would move (a static body stays, however
        // little is left of it).
        const bool small = pieceTooSmall(piece.mass, piece.levelSet.spacing(), settings.minPieceVolume);
        if (small && (!kept || parentRigid.dynamic)) {
            // A sliver's acid is liquid on the surfaces around it, and stays there when the
            // sliver dissolves: what lies within a band of the kept piece goes back to the
            // parent's grid, at the same cells (the carry takes it to the kept piece's film from
            // there), instead of leaving with the sliver
            // (issue 23: the cut through the wall converges with the grid; the finer grid shed
            // more slivers, and with them 392 mol of the wall's 1350 mol by 1.5 s, against 189
            // at 128 cells). Not when the parent itself goes (a dynamic parent's kept piece).
            if (!kept && !(parentRigid.dynamic &&
                           pieceTooSmall(keptMass, parent.levelSet.spacing(), settings.minPieceVolume)))
                returnSliverAcid(comps, largest, pieces[size_t(p)].cellOffset, &piece.chem.acid, &parent);
            dissolve(piece);
            if (kept) mRemoved[index] = 1;  // the body is gone (removeDissolvedBodies recycles it)
            else recycleGrids(&piece);
            continue;
        }
        piece.rigid = makePieceBody(parentRigid, float(piece.mass.mass), Vec3(piece.mass.centerOfMass),
                                    Mat3(piece.mass.inertia));
        // Pieces cut from a static body fall, except the largest, which stays anchored.
        piece.rigid.dynamic = parentRigid.dynamic || !kept;
        remesh(&piece);
        // The mesher's Dirty bricks are those whose phi changed, but the mass sums were just made
        // from these very grids: the next measure need only redo the bricks that change after this.
        piece.massDirty.clear();
        if (kept) {
            ++piece.meshVersion;  // a new body for the renderer even where no brick was re-meshed
        } else {
            piece.id = mClock.nextId++;
            piece.name = parent.name + "." + std::to_string(piece.id);
            ++mFlags.piecesCreated;
            created.push_back(std::move(piece));
        }
    }
    for (Body& b : created) {
        mBodies.push_back(std::move(b));
        mShapeChanged.push_back(0);
        mRemoved.push_back(0);
    }
}

void World::dissolve(const Body& body) {
#ifndef CORRODE_MUTANT_LEDGER_TERM_DROPPED  // mutant: the dissolved mass left out of the ledger
    if (!dissolveIntoSediment(body)) mLedger.dissolvedMass += body.mass.mass;  // counted, not lost
#endif
    mLedger.dissolvedAcid += computeMoles(body.chem.acid);  // its acid goes with it, counted
    mBubbles.gasDissolved += computeMoles(body.chem.gas);  // and its gas
    ++mFlags.piecesDissolved;
}

void World::recycleGrids(Body* body) {
    mSplit.pool.give(&body->levelSet.phi);
    for (const BodyField& f : kBodyFields) mSplit.pool.give(&f.in(*body));
    // A body that has been stepped also holds grids of its size in its corrosion scratch
    // (chem/corrosion.h: three, four once acid has worked on it): the body is gone, so they are
    // free too. (Only given here; the scratch of a live body is never taken from the pool.)
    CorrosionScratch& scratch = body->corrosionScratch;
    mSplit.pool.give(&scratch.before.phi);
    mSplit.pool.give(&scratch.speed);
    mSplit.pool.give(&scratch.chem.tmp);
    mSplit.pool.give(&scratch.chem.reacted);
}

void World::removeDissolvedBodies() {
    size_t keep = 0;
    for (size_t i = 0; i < mBodies.size(); ++i) {
        if (mRemoved[i]) {
            recycleGrids(&mBodies[i]);
            for (size_t t = 0; t < mSplit.tracks.size(); ++t)
                if (mSplit.tracks[t].id == mBodies[i].id) {
                    mSplit.tracks.erase(mSplit.tracks.begin() + std::ptrdiff_t(t));
                    break;
                }
            continue;
        }
        if (keep != i) {
            mBodies[keep] = std::move(mBodies[i]);
            mShapeChanged[keep] = mShapeChanged[i];
        }
        ++keep;
    }
    mBodies.resize(keep);
    mShapeChanged.resize(keep);
    mRemoved.assign(keep, 0);
}

void World::stepRigid(float dt) {
    ScopedTimer t(&mProfile.rigid);
    refreshContactPoints(dt);
    mRigid.bodies.resize(mBodies.size());
    mRigid.shapes.resize(mBodies.size());
    for (size_t i = 0; i < mBodies.size(); ++i) {
        const Body& b = mBodies[i];
        mRigid.bodies[i] = b.rigid;
        mRigid.shapes[i] = b.view().rigidShape();
    }
    // Bodies whose shape changed may have lost what held up their neighbours.
    for (size_t i = 0; i < mShapeChanged.size() && i < mBodies.size(); ++i)
        if (mShapeChanged[i])
            RigidSolver::wakeTouching(mRigid.shapes, int(i), mBodies[i].levelSet.spacing(), &mRigid.bodies);
    RigidStats& stats = mRigid.stats;
    mRigid.solver.step(settings.rigid, dt, gravity, mRigid.shapes, &mRigid.bodies, &stats);
    mFlags.nonFinite |= stats.nonFinite;
    for (size_t i = 0; i < mBodies.size(); ++i) mBodies[i].rigid = mRigid.bodies[i];
}

WorldTotals World::totals() const {
    WorldTotals t;
    for (const Body& b : mBodies) {
        t.solidVolume += b.mass.volume;
        t.solidMass += b.mass.mass;
    }
    t.dissolvedMass = mLedger.dissolvedMass;
    t.dissolvedAcid = mLedger.dissolvedAcid;
    ChemTally all = mLedger.retired.total;
    for (const Body& b : mBodies) {
        t.acid += computeMoles(b.chem.acid);
        accumulateTally(b.ledger.total, &all);
    }
    t.acidInFlight = mShots.balls.acidInFlight();
    t.acidDeposited = all.acidDeposited;
    t.acidFromBaths = all.acidFromBath;
    t.acidFired = mLedger.acidFired;
    t.acidMissed = mLedger.acidMissed;
    t.acidPoured = mLedger.acidPoured;
    t.acidSpilled = mLedger.acidSpilled;
    t.acidConsumed = all.acidConsumed;
    t.metalRemoved = all.metalRemovedMass;
    t.geometryRemoved = all.geometryMassRemoved;
    t.massDebt = all.metalRemovedMass - all.geometryMassRemoved;
    t.heat = all.heatReleased;
    if (mFluid.built) {
        t.erodedMass = mFluid.sediment.eroded;
        t.depositedMass = mFluid.sediment.deposited;
        t.suspendedMass = suspendedSediment(mFluid.state);
        t.sedimentInitial = mFluid.sediment.initial;
        t.outflowMass = mFluid.sediment.outflow;
        t.sedimentCorrected = mFluid.sediment.corrected;
    }
    addGasTotals(all, &t);
    const FluidPart::LiquidAcidLedger& la = mFluid.liquidAcid;
    t.acidInLiquid = liquidAcidMoles(mFluid);
    t.acidLiquidInitial = la.initial;
    t.acidOutflow = la.outflow;
    t.acidDiscarded = la.discarded;
    t.acidFromLiquid = all.acidFromLiquid;
    t.acidBallsDissolved = la.fromBalls;
    t.acidFilmsDissolved = la.fromFilms;
    t.acidCorrected = la.corrected;
    // (In the film mode the liquid's acid, which only a scene's emitters or the hose can put
    // there, takes no part in the chemistry and stays out of the ledger.)
    const double inLiquid = settings.acidInLiquid ? t.acidInLiquid : 0.0;
    t.acidLedgerError = (t.acidFired + t.acidPoured + t.acidFromBaths + t.acidLiquidInitial) -
                        (t.acidInFlight + inLiquid + t.acid + t.acidConsumed + t.acidOutflow + t.acidMissed +
                         t.acidSpilled + t.dissolvedAcid + t.acidDiscarded);
    return t;
}

size_t World::triangleCount() const {
    size_t n = 0;
    for (const auto& b : mBodies) n += b.mesh().triangleCount();
    return n;
}

}  // namespace corrode
