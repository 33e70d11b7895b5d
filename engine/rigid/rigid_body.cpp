#include "rigid/rigid_body.h"

#include <cmath>

#include "core/assert.h"

namespace corrode {

namespace {

// Inverse of a symmetric positive semi-definite inertia tensor. A degenerate tensor (a rod or a
// sheet thinner than a cell) is regularised by 1e-6 of its trace, so the inverse stays finite.
Mat3 invertInertia(const Mat3& inertia) {
    const Mat3d i(inertia);
    const double trace = i[0][0] + i[1][1] + i[2][2];
    if (!(trace > 0.0)) return Mat3(0.0f);
    const double scale = trace / 3.0;
    double det = glm::determinant(i);
    Mat3d m = i;
    if (!(det > 1e-9 * scale * scale * scale)) {
        m += Mat3d(1e-6 * trace);
        det = glm::determinant(m);
        if (!(det > 0.0)) return Mat3(0.0f);
    }
    return Mat3(glm::inverse(m));
}

}  // namespace

void RigidBody::setMassProperties(float mass, const Vec3& comLocal, const Mat3& inertiaLocal) {
    CORRODE_ASSERT(!dynamic || mass > 0.0f, "a dynamic body needs a positive mass");
    CORRODE_ASSERT(std::isfinite(mass), "mass must be finite");
    // The pose stays; the COM moves with the material, and its velocity is that of the material
    // point it now sits on (v + w x (c_new - c_old)), so the remaining material's motion is kept.
    const Vec3 oldCom = worldCom();
    mComLocal = comLocal;
    linearVelocity += glm::cross(angularVelocity, worldCom() - oldCom);
    mMass = mass;
    mInertia = inertiaLocal;
    mInvInertia = invertInertia(inertiaLocal);
}

void RigidBody::setWorldCom(const Vec3& com) {
    pose.translation += com - worldCom();
}

Mat3 RigidBody::worldInertia() const {
    const Mat3 r = glm::mat3_cast(pose.rotation);
    return r * mInertia * glm::transpose(r);
}

Mat3 RigidBody::worldInverseInertia() const {
    if (!dynamic) return Mat3(0.0f);
    const Mat3 r = glm::mat3_cast(pose.rotation);
    return r * mInvInertia * glm::transpose(r);
}

float RigidBody::kineticEnergy() const {
    return 0.5f * mMass * glm::dot(linearVelocity, linearVelocity) +
           0.5f * glm::dot(angularVelocity, worldInertia() * angularVelocity);
}

void RigidBody::applyImpulse(const Vec3& impulse, const Vec3& worldPoint) {
    if (!dynamic) return;
    linearVelocity += impulse * inverseMass();
    angularVelocity += worldInverseInertia() * glm::cross(worldPoint - worldCom(), impulse);
}

RigidBody makePieceBody(const RigidBody& parent, float mass, const Vec3& pieceComLocal,
                        const Mat3& pieceInertiaLocal) {
    RigidBody piece = parent;
    piece.wake();
    // Same pose: the piece's grids keep their place in the parent's local frame.
    const SeparationVelocity sv =
        separationVelocity(parent.linearVelocity, parent.angularVelocity, parent.worldCom(),
                           parent.pose.toWorld(pieceComLocal));
    // setMassProperties would add w x (c_new - c_old) itself; set velocities after it so eq 6
    // is stated once, here.
    piece.linearVelocity = Vec3(0.0f);
    piece.angularVelocity = Vec3(0.0f);
    piece.setMassProperties(mass, pieceComLocal, pieceInertiaLocal);
    piece.linearVelocity = sv.linear;
    piece.angularVelocity = sv.angular;
    return piece;
}

}  // namespace corrode
