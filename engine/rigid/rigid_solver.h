#pragma once
// Rigid-body dynamics of the solids: gravity, contacts through the solids' signed distance fields
// (Wojtan et al. 2007, 4.1: the grids never move inside a body, the pose does), a static ground
// plane, sub-stepped sequential impulses with Coulomb friction, restitution and soft position
// correction, sleeping. The caller provides, per body, a RigidBody (pose, mass properties from
// body/measures, material) and a RigidShape borrowing its phi grid and thinned surface points.
//
// One step (RigidSolver::step), in this order:
//   1. detect    - pair overlap test on world boxes (all pairs, by index), then for each pair the
//                  surface points of one body against the other's phi (both ways) and against
//                  the ground plane; candidates within a speculative margin are reduced to at most
//                  maxContactsPerPair (deepest; farthest; largest triangle; largest area on the
//                  other side; then farthest-point spread, all weighted towards deep points).
//                  A sleeping body hit by a moving awake body wakes.
//   then `substeps` sub-steps of h = dt / substeps on those contacts (Box2D v3 "soft step",
//   Catto 2024), each:
//   2. velocity  - v += g h; angular velocity by the implicit gyroscopic step (Catto 2015,
//                  "Numerical Methods", GDC): one Newton step of I (w1 - w0) + h w1 x I w1 = 0 in
//                  body axes, stable for torque-free spin and exact about a principal axis.
//   3. solve     - warm start, then sequential impulses (Catto 2005) against the current gap s
//                  (detection gap plus the bodies' motion since): v_n >= -s/h for s > 0
//                  (speculative), a soft spring pushing out penetration beyond slop; Coulomb
//                  friction clamped to the disc |lambda_t| <= mu lambda_n.
//   4. position  - semi-implicit Euler: com += v h; q += h/2 (0, w) q, normalised.
//   5. relax     - the same sweeps without the push-out bias, so position correction leaves no
//                  velocity behind (resting bodies neither sink nor jitter).
//   after the sub-steps: restitution (v_n -> -e v_n0 where a contact approached faster than the
//   threshold and took an impulse), then
//   6. sleep     - a body slower than both sleep speeds for sleepTime sleeps (velocities zeroed).
// Impulses are warm-started from the last step's contact forces, matched to the nearest contact
// of the same pair (in A's frame), so they survive changes in which surface point is chosen.
// The cached forces are keyed by the pair's body ids (RigidShape::id), not by their indices, so
// they follow the bodies when one is removed and the list is compacted, or the list reordered.
//
// Conventions: bodies[i] uses shapes[i]; contacts address bodies by index (bodyA, bodyB), the
// warm-start cache by id. Contact normals point from B to A; bodyB == kGround is the plane
// y = groundHeight. Determinism: every loop runs in body /
// pair index order and the parallel narrow phase writes one buffer per pair, merged in pair
// order, so results are identical for any thread count and on repeated runs.

#include <cstdint>
#include <vector>

#include "core/math.h"
#include "rigid/rigid_body.h"
#include "rigid/rigid_shape.h"

namespace corrode {

// Runtime settings: read every step.
struct RigidSettings {
    int substeps = 4;                   // sub-steps per step, [1, 16]; more: stiffer stacks
    int velocityIterations = 2;         // biased sweeps per sub-step, [1, 8]
    int relaxIterations = 4;            // unbiased sweeps per sub-step, [0, 8]; impacts that close
                                        // a speculative gap during the sub-step are resolved here,
                                        // so fewer than ~4 leave spurious spin after a flat landing
    int restitutionIterations = 4;      // bounce sweeps per step, [0, 8]
    float contactHertz = 30.0f;         // Hz, stiffness of the push-out spring (capped at a
                                        // quarter of the sub-step rate), [10, 60]
    float contactDampingRatio = 10.0f;  // push-out spring damping ratio, [1, 20]
    float maxPushOutSpeed = 3.0f;       // m/s, caps the push-out of deep penetrations
    float slop = 0.002f;                // m, penetration left alone, [0, 0.01]; ~0.1 voxel
    float speculativeDistance = 0.01f;  // m, gap within which contacts are kept, plus dt*speed
    float restitutionThreshold = 0.5f;  // m/s, slower approaches do not bounce
    int maxContactsPerPair = 8;         // [1, 64]
    bool warmStarting = true;
    float warmStartDistance = 0.005f;   // m, a contact inherits the force of last step's contact
                                        // of the same pair within this distance (in A's frame)
    bool gyroscopic = true;             // implicit gyroscopic step; false: w kept constant
    float maxAngularSpeed = 100.0f;     // rad/s, clamp for stability
    float linearDamping = 0.0f;         // 1/s, v *= 1 / (1 + h c)
    float angularDamping = 0.0f;        // 1/s
    // Sleeping.
    bool allowSleep = true;
    float sleepLinearSpeed = 0.05f;     // m/s
    float sleepAngularSpeed = 0.05f;    // rad/s
    float sleepTime = 0.5f;             // s below both speeds before sleeping
    // Ground: the static plane y = groundHeight, normal +Y.
    bool ground = true;
    float groundHeight = 0.0f;          // m
    float groundFriction = 0.6f;        // Coulomb coefficient, combined as sqrt(mu_body mu_ground)
    float groundRestitution = 0.0f;     // combined as max(e_body, e_ground)
};

// What a step did; reset by every step.
struct RigidStats {
    int awakeBodies = 0;        // dynamic bodies integrated this step
    int sleepingBodies = 0;     // dynamic bodies asleep after the step
    int pairsTested = 0;        // box overlap tests (ground included)
    int pairsOverlapping = 0;   // pairs whose boxes overlap (narrow phase run)
    int candidatePoints = 0;    // surface points within the speculative margin, before reduction
    int contacts = 0;           // contacts solved after reduction
    int warmStarted = 0;        // contacts that inherited last step's impulses
    int wokenByContact = 0;     // sleeping bodies woken by a moving body this step
    float maxPenetration = 0;   // m, deepest contact at detection
    bool nonFinite = false;     // a body's state went non-finite; it was restored and stopped
    double detectMs = 0;        // milliseconds in detection
    double solveMs = 0;         // milliseconds in integration, solving and correction
};

// One contact point between body A and body B (or the ground).
struct RigidContact {
    int bodyA = -1;
    int bodyB = -1;           // kGround for the ground plane
    uint32_t feature = 0;     // surface point index; top bit set when it is a point of B
    Vec3 point{0.0f};         // m, world, at detection
    Vec3 localPointA{0.0f};   // the same point in A's local frame (warm-start matching)
    Vec3 normal{0.0f, 1.0f, 0.0f};  // world, unit, from B to A
    float separation = 0.0f;  // m at detection; < 0 penetrating
    float normalImpulse = 0.0f;    // N s, accumulated over the last sub-step (and restitution)
    float maxNormalImpulse = 0.0f; // N s, largest normalImpulse during the step
    Vec3 tangentImpulse{0.0f};     // N s, world, accumulated over the last sub-step
    // Solver data.
    Vec3 armA{0.0f}, armB{0.0f};        // m, point - COM, world, at detection
    Vec3 localArmA{0.0f}, localArmB{0.0f};  // the same arms in body axes (scaled)
    Vec3 tangent1{0.0f}, tangent2{0.0f};
    float normalMass = 0.0f, tangentMass1 = 0.0f, tangentMass2 = 0.0f;
    float friction = 0.0f, restitution = 0.0f;
    float biasRate = 0.0f, massScale = 1.0f, impulseScale = 0.0f;  // soft push-out
    float approachSpeed = 0.0f;  // m/s, v_n before the step
};

class RigidSolver {
public:
    static constexpr int kGround = -1;  // bodyB of a ground contact

    // Advances `bodies` by dt seconds (dt > 0) under gravity (m/s^2, world). shapes.size() must
    // equal bodies->size(). stats may be null. Never throws; problems are flags in stats.
    void step(const RigidSettings& settings, float dt, const Vec3& gravity,
              const std::vector<RigidShape>& shapes, std::vector<RigidBody>* bodies,
              RigidStats* stats);

    // Contacts of the last step, with their impulses (for debug drawing and tests).
    const std::vector<RigidContact>& contacts() const { return mContacts; }
    // Forgets the impulses used to warm-start the next step.
    void resetWarmStart() { mCache.clear(); }

    // The contact forces of the last step that warm-start the next one: the solver's only state
    // carried between steps (checkpoints save and restore it). Sorted by pair (a, b).
    struct CachedImpulse {
        int a, b;           // body ids (RigidShape::id) of the contact's A and B; b = kGround
        Vec3 localPointA;
        float normalForce;  // N: impulse per sub-step / h, so a change of h keeps the force
        Vec3 tangentForce;  // N, world
    };
    const std::vector<CachedImpulse>& warmStartCache() const { return mCache; }
    void restoreWarmStart(std::vector<CachedImpulse> cache) { mCache = std::move(cache); }

    // Wakes every sleeping dynamic body whose world box, grown by margin (m), overlaps body
    // `index`'s. Call it when acid changes a body (static ones too): what rests on it may lose
    // its support.
    static void wakeTouching(const std::vector<RigidShape>& shapes, int index, float margin,
                             std::vector<RigidBody>* bodies);

private:
    struct SolverBody {
        Vec3 com{0.0f};     // m, world
        Quat rotation{1.0f, 0.0f, 0.0f, 0.0f};
        Vec3 v{0.0f}, w{0.0f};
        float invMass = 0.0f;
        Mat3 invInertia{0.0f};  // world, fixed during the step
        bool active = false;    // integrated this step (dynamic and awake)
    };
    struct Pair {
        int a = -1, b = -1;
        float margin = 0.0f;
    };
    struct Candidate {
        Vec3 point;
        Vec3 normal;
        float separation;
        uint32_t feature;
    };
    void detect(const RigidSettings& settings, float dt, const std::vector<RigidShape>& shapes,
                std::vector<RigidBody>* bodies, RigidStats* stats);
    struct PairScratch {  // reused between steps: no allocation once warmed up
        std::vector<Candidate> candidates;
        std::vector<float> dist2;
        std::vector<size_t> kept;
    };
    void detectPair(const RigidSettings& settings, const std::vector<RigidShape>& shapes,
                    const std::vector<RigidBody>& bodies, const Pair& pair, PairScratch* scratch,
                    std::vector<RigidContact>* out) const;
    void prepareContacts(const RigidSettings& settings, float h, const std::vector<RigidShape>& shapes,
                         const std::vector<RigidBody>& bodies, RigidStats* stats);
    void integrateVelocities(const RigidSettings& settings, float h, const Vec3& gravity,
                             const std::vector<RigidBody>& bodies);
    void integratePositions(float h);
    void warmStart();
    void solveContacts(const RigidSettings& settings, float h, bool useBias);
    void applyRestitution(const RigidSettings& settings);
    void applyImpulse(const RigidContact& c, const Vec3& impulse);
    Vec3 relativeVelocity(const RigidContact& c) const;
    // The id of the body at `index` (kGround stays kGround): the warm-start key.
    static int idOf(const std::vector<RigidShape>& shapes, int index) {
        if (index == kGround) return kGround;
        const int id = shapes[size_t(index)].id;
        return id >= 0 ? id : index;
    }

    std::vector<SolverBody> mSolverBodies;
    std::vector<Vec3> mWorldMin, mWorldMax;  // per body, m
    std::vector<Pair> mPairs;
    std::vector<PairScratch> mPairScratch;                 // per pair
    std::vector<std::vector<RigidContact>> mPairContacts;  // per pair, reduced
    std::vector<RigidContact> mContacts;
    std::vector<CachedImpulse> mCache;  // last step's impulses, sorted by pair of ids (a, b)
    std::vector<uint8_t> mCacheUsed;    // per cached impulse: already inherited this step
    std::vector<RigidBody> mBackup;     // pre-step state, restored for non-finite bodies
};

}  // namespace corrode
