#pragma once
// Rigid-body state of one solid (Wojtan et al. 2007, sections 4.1-4.3).
//
// Frames. Every solid carries its own grids (level set, density) in its LOCAL frame; the grids
// never move inside the body (paper 4.1: rigid motion changes the pose, never the grids).
// - pose: local -> world similarity (grid/transform.h). pose.translation is the world position
//   of the LOCAL ORIGIN (the grids' frame), not of the centre of mass.
// - The centre of mass is a separate local-frame point (comLocal). When corrosion removes
//   material the local COM moves; setMassProperties() then keeps the pose and adjusts the COM
//   velocity, so no material point jumps or changes velocity.
// - linearVelocity is the velocity of the centre of mass; angularVelocity is in world axes.
//
// Units: SI (m, kg, s, rad). mass and inertia are physical values: the body/measures functions
// integrate over the grid in local metres, so for a pose with scale s != 1 multiply their mass
// by s^3 and inertia by s^5 before calling setMassProperties. Dynamics assume scale is constant.

#include <cstdint>

#include "core/math.h"
#include "grid/transform.h"

namespace corrode {

struct RigidBody {
    Transform pose;              // local -> world; translation = world position of local origin
    Vec3 linearVelocity{0.0f};   // m/s, of the centre of mass, world
    Vec3 angularVelocity{0.0f};  // rad/s, world axes
    bool dynamic = true;         // false: static (never moves, infinite mass), e.g. a pillar
    bool sleeping = false;       // sleeping bodies are not integrated and act as static
    float sleepTimer = 0.0f;     // s the body has stayed below the sleep speeds
    float restitution = 0.1f;    // [0, 1]; pairs use the larger of the two
    float friction = 0.6f;       // Coulomb coefficient, [0, ~1.5]; pairs use sqrt(fA fB)

    RigidBody() = default;

    // Mass properties. `inertiaLocal` is about the centre of mass in local axes (kg m^2).
    // Mass must be > 0 for a dynamic body. When the COM moves (comLocal changes), the pose is
    // kept and the COM velocity becomes v + w x (newCom - oldCom) (world), so the velocity field
    // of the material that remains is unchanged. Does not wake the body (call wake()).
    void setMassProperties(float mass, const Vec3& comLocal, const Mat3& inertiaLocal);
    float mass() const { return mMass; }                  // kg
    const Vec3& comLocal() const { return mComLocal; }    // m, local frame
    const Mat3& inertiaLocal() const { return mInertia; }  // kg m^2, about COM, local axes
    const Mat3& inverseInertiaLocal() const { return mInvInertia; }  // 1/(kg m^2)

    // 1/kg, or 0 for a static body (sleeping is handled by the solver, not here).
    float inverseMass() const { return dynamic && mMass > 0.0f ? 1.0f / mMass : 0.0f; }
    // Centre of mass in the world (m).
    Vec3 worldCom() const { return pose.toWorld(mComLocal); }
    // Moves the body (keeping its rotation) so that its centre of mass is at `com` (m, world).
    void setWorldCom(const Vec3& com);
    // R I R^T and R I^-1 R^T in world axes (kg m^2 and its inverse); zero inverse when static.
    Mat3 worldInertia() const;
    Mat3 worldInverseInertia() const;
    // Angular momentum about the centre of mass, world (kg m^2/s): R I R^T w.
    Vec3 angularMomentum() const { return worldInertia() * angularVelocity; }
    // Kinetic energy (J): m |v|^2 / 2 + w . (I w) / 2.
    float kineticEnergy() const;

    // Velocity of the material point at `worldPoint` (m/s): v + w x (p - com).
    Vec3 velocityAt(const Vec3& worldPoint) const {
        return linearVelocity + glm::cross(angularVelocity, worldPoint - worldCom());
    }
    // Applies an impulse (N s, world) at a world point; no effect on a static body.
    void applyImpulse(const Vec3& impulse, const Vec3& worldPoint);

    // Clears the sleeping state (the caller calls this whenever acid changes the body).
    void wake() {
        sleeping = false;
        sleepTimer = 0.0f;
    }

private:
    friend void checkpointNamedMembers(const RigidBody&);  // scene/checkpoint.cpp names every member
    float mMass = 1.0f;            // kg
    Vec3 mComLocal{0.0f};          // m, local frame
    Mat3 mInertia{1.0f};           // kg m^2, about COM, local axes
    Mat3 mInvInertia{1.0f};        // 1/(kg m^2); pseudo-inverse where the inertia is singular
};

// Paper eq 6: a piece that separates from a body moves with the material it was made of.
struct SeparationVelocity {
    Vec3 linear{0.0f};   // m/s, of the piece's centre of mass: v0 + w x d
    Vec3 angular{0.0f};  // rad/s: the parent's, unchanged
};

// v = v0 + w x d, d = pieceCom - parentCom (world, m). Same as body/components.h splitVelocity,
// returned together with the angular velocity.
inline SeparationVelocity separationVelocity(const Vec3& parentVelocity,
                                             const Vec3& parentAngularVelocity,
                                             const Vec3& parentWorldCom,
                                             const Vec3& pieceWorldCom) {
    SeparationVelocity s;
    s.linear = parentVelocity + glm::cross(parentAngularVelocity, pieceWorldCom - parentWorldCom);
    s.angular = parentAngularVelocity;
    return s;
}

// A new body for a piece whose grids sit in the parent's local frame (body/components.h
// extractPieces keeps pieces where they were): same pose, material and static flag as the
// parent, the piece's mass properties (local frame), eq 6 velocities, awake.
RigidBody makePieceBody(const RigidBody& parent, float mass, const Vec3& pieceComLocal,
                        const Mat3& pieceInertiaLocal);

}  // namespace corrode
