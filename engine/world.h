#pragma once
// The World owns all simulation state: the bodies (each a solid level set with its co-located
// grids, its surface mesh and its rigid state) and the clock. World::step(dt) runs the paper's
// pipeline as named, timed stages (StepProfile):
//
//   chemistry -> advect -> reinit -> re-mesh -> measures (eqs 3-5) -> pieces (4.3, eq 6) -> rigid
//
// Bodies are addressed by BodyId, stable across steps; indices into bodies() are not.

#include <memory>
#include <string>
#include <vector>

#include "body/components.h"
#include "body/measures.h"
#include "chem/chemistry.h"
#include "chem/corrosion.h"
#include "core/math.h"
#include "core/profile.h"
#include "grid/transform.h"
#include "levelset/advect.h"
#include "levelset/level_set.h"
#include "mesh/marching_cubes.h"
#include "mesh/tri_mesh.h"
#include "model/density.h"
#include "model/sdf.h"
#include "rigid/rigid_body.h"
#include "rigid/rigid_solver.h"
#include "shoot/projectiles.h"
#include "shoot/replay.h"

namespace corrode {

using BodyId = int;

// How a solid is made: a shape (SDF tree or closed OBJ), its grid, density and rigid role.
struct BodyDef {
    std::string name = "solid";
    Sdf shape;                  // in the body's local frame (m); ignored when objPath is set
    std::string objPath;        // closed triangle mesh, local frame (m)
    Transform pose;             // local -> world
    int resolution = 64;        // cells along the longest axis of the shape's bounds, [8, 512]
    float bandCells = 4.0f;     // narrow-band half width (cells)
    DensityDef density;         // kg/m^3
    Material material;          // Arrhenius constants, heat (chem/chemistry.h); its density is
                                // informational: the density field above is the truth
    bool dynamic = false;       // static bodies never move (pillars, walls)
    Vec3 color{0.55f, 0.57f, 0.6f};  // linear RGB albedo
    Vec3 velocity{0.0f};        // m/s, initial
    Vec3 angularVelocity{0.0f}; // rad/s, initial
    float friction = 0.6f;      // Coulomb coefficient
    float restitution = 0.1f;   // [0, 1]
};

struct Body {
    BodyId id = -1;
    std::string name;
    Vec3 color{0.55f, 0.57f, 0.6f};

    // Grids in the body's local frame (paper 4.1): the level set and the co-located density.
    LevelSet levelSet;
    ScalarGrid density;          // kg/m^3 (the metal concentration of paper 5.3)
    ChemGrids chem;              // acid [HCl] mol/m^3, temperature K, gas mol/m^3
    Material material;
    ChemLedger ledger;           // acid consumed, metal removed, heat released
    CorrosionScratch corrosionScratch;  // buffers of the corrosion step, sized to this body

    RigidBody rigid;             // pose, velocities, mass properties
    MassProperties mass;         // from the grids (eqs 3-5), local frame

    BrickMesher mesher;          // marching cubes of the changed bricks
    uint64_t meshVersion = 0;    // bumped whenever mesh() changes
    std::vector<Vec3> contactPoints;  // thinned surface points (local) for SDF contacts
    Vec3 localMin{0.0f}, localMax{0.0f};  // bounds of the surface (local)

    const TriMesh& mesh() const { return mesher.mesh(); }
    const Transform& pose() const { return rigid.pose; }
    bool dynamic() const { return rigid.dynamic; }
};

struct WorldSettings {
    ChemistrySettings chemistry;            // diffusion, heat loss, ambient temperature
    ProjectileSettings projectiles;
    AdvectSettings advect;                  // level-set motion (scheme, CFL, sub-step cap)
    RigidSettings rigid;                    // contacts, sleeping, ground
    VolumeMethod volumeMethod = VolumeMethod::SubCell;
    float minPieceVolume = 1e-6f;           // m^3; smaller pieces dissolve (mass to the ledger)
    bool separatePieces = true;             // section 4.3
    bool trackGas = true;                   // keep the H2 field (bubbles, fumes)
};

// Problems found during a step; step() never throws.
struct StepFlags {
    bool substepCapHit = false;  // advection stopped at its sub-step cap
    bool nonFinite = false;      // a non-finite value was found and contained
    int piecesCreated = 0;       // bodies created by splitting this step
    int piecesDissolved = 0;     // pieces below minPieceVolume this step
    int projectileHits = 0;      // acid balls that landed this step
};

struct WorldTotals {
    double solidVolume = 0;    // m^3
    double solidMass = 0;      // kg
    double dissolvedMass = 0;  // kg, pieces that dissolved since the start
    double dissolvedAcid = 0;  // mol HCl that went with them
    double acid = 0;           // mol HCl on the solids' chemical grids
    double acidInFlight = 0;   // mol HCl in projectiles
    double acidConsumed = 0;   // mol HCl, since the start (eq 16)
    double metalRemoved = 0;   // kg of metal dissolved by the reaction (eq 15)
    double heat = 0;           // J released by the reaction since the start (eq 17)
};

class World {
public:
    World() = default;
    World(const World&) = delete;
    World& operator=(const World&) = delete;
    World(World&&) = default;
    World& operator=(World&&) = default;

    // Builds a body from its definition. Returns an empty string on success, else what is wrong
    // with the definition (for example the OBJ import's message).
    std::string addBody(const BodyDef& def, BodyId* id = nullptr);
    // Adds a fully built body (checkpoint restore); its id must be unused. Re-meshes it.
    void addBuiltBody(Body body);
    const std::vector<Body>& bodies() const { return mBodies; }
    std::vector<Body>& bodies() { return mBodies; }
    Body* findBody(BodyId id);

    // Advances the simulation by dt seconds.
    void step(float dt);

    // Tells the world that a body's level set was edited from outside (a tool, a test): the next
    // step re-meshes it, recomputes its measures and splits it into pieces if it broke apart.
    void markShapeChanged(BodyId id);

    // Fires an acid ball at the start of the next step (shot.time is set to the current time)
    // and records it in replay(). Shots of a loaded replay fire by themselves (playReplay).
    void fire(Shot shot);
    const ProjectileSystem& projectiles() const { return mProjectiles; }
    const Replay& replay() const { return mRecorded; }
    // Plays `replay` back: each shot fires at the first step starting at or after its time.
    void playReplay(const Replay& replay);

    double time() const { return mTime; }
    int64_t stepCount() const { return mSteps; }
    const StepProfile& profile() const { return mProfile; }
    const StepFlags& flags() const { return mFlags; }
    WorldTotals totals() const;
    size_t triangleCount() const;

    // Clock and counters, for checkpoints: what a restored world needs besides its bodies.
    struct Clock {
        double time = 0.0;
        int64_t steps = 0;
        BodyId nextId = 0;
        double dissolvedMass = 0.0;  // kg
    };
    Clock clock() const { return {mTime, mSteps, mNextId, mDissolvedMass}; }
    void restoreClock(const Clock& c);

    WorldSettings settings;
    struct Camera {
        Vec3 eye{3.0f, 2.0f, 4.0f};
        Vec3 target{0.0f, 0.5f, 0.0f};
        float fovDegrees = 45.0f;
    } camera;
    Vec3 gravity{0.0f, -9.81f, 0.0f};  // m/s^2
    // Constant acid baths (scene "bath" sources): each step first tops up the film of every solid
    // below the bath's level (chem/chemistry.h applyBath).
    std::vector<AcidBath> baths;

private:
    void remesh(Body* body);
    void updateMassProperties(Body* body);
    void separate(size_t index);
    void stepRigid(float dt);
    void stepProjectiles(float dt);

    std::vector<Body> mBodies;
    std::vector<uint8_t> mShapeChanged;  // per body index, this step
    std::vector<BodyId> mEdited;         // from markShapeChanged, for the next step
    BodyId mNextId = 0;
    double mTime = 0.0;
    int64_t mSteps = 0;
    double mDissolvedMass = 0.0;
    double mDissolvedAcid = 0.0;  // mol on pieces that dissolved
    StepProfile mProfile;
    StepFlags mFlags;
    AdvectScratch mAdvectScratch;
    ReinitScratch mReinitScratch;
    Components mComponents;     // connected-component scratch
    std::vector<Piece> mPieces; // piece-extraction scratch
    ChemLedger mRetiredLedger;  // totals of bodies that split or dissolved
    RigidSolver mRigidSolver;
    std::vector<RigidBody> mRigidScratch;
    std::vector<RigidShape> mShapeScratch;
    ProjectileSystem mProjectiles;
    std::vector<Shot> mPendingShots;
    Replay mRecorded;         // every shot fired, for saving
    Replay mPlayback;         // a loaded replay being played
    ReplayPlayer mPlayer;
    std::vector<ProjectileHit> mHits;
    std::vector<ProjectileTarget> mTargets;
};

}  // namespace corrode
