#pragma once
// One body as the other systems see it: its level set (local frame), narrow band, pose, surface
// bounds and rigid state. The projectiles (and the pours), the rigid contacts and the fluid's
// solid sampling each build what they need from this one view (Body::view() in world.h), instead
// of reaching into the body's members each in its own way.

#include <cstdint>
#include <vector>

#include "fluid/fluid.h"
#include "grid/grid3.h"
#include "grid/transform.h"
#include "rigid/rigid_body.h"
#include "rigid/rigid_shape.h"
#include "shoot/projectiles.h"

namespace corrode {

struct BodyView {
    int id = -1;                                      // BodyId
    const ScalarGrid* phi = nullptr;                  // m, local frame, phi < 0 inside
    float band = 0.0f;                                // m, local: |phi| at or past it is a bound
    float spacing = 0.0f;                             // m, local: the grid's cell
    const RigidBody* rigid = nullptr;                 // pose (local -> world), velocities, mass
    const std::vector<Vec3>* surfacePoints = nullptr; // thinned surface points (local) for contacts
    Vec3 localMin{0.0f}, localMax{0.0f};              // surface bounds (local)
    uint64_t meshVersion = 0;                         // bumped whenever the surface changes

    const Transform& pose() const { return rigid->pose; }
    // World-space box around the surface bounds (the 8 corners through the pose).
    void worldBounds(Vec3* lo, Vec3* hi) const { boxToWorld(localMin, localMax, pose(), lo, hi); }

    // What a ball or a pour traces against (shoot/projectiles.h).
    ProjectileTarget projectileTarget() const { return {phi, pose(), band}; }

    // What the rigid solver's contacts test (rigid/rigid_shape.h), keyed by the body's id.
    RigidShape rigidShape() const {
        RigidShape s;
        s.phi = phi;
        s.band = band;
        s.surfacePoints = surfacePoints;
        s.localMin = localMin;
        s.localMax = localMax;
        s.id = id;  // the warm-start cache follows the bodies when the list is compacted
        s.version = meshVersion;  // reused contacts are dropped when the shape changes
        return s;
    }

    // The body as the fluid sees it in the frame `fluidFrame` (fluid/fluid.h): its level set and
    // rigid velocity (eq 6) at a fluid-frame point through both poses, its bounds in that frame.
    // The samplers read the body's grid and rigid state when called (they must outlive neither).
    // The version is left 0.
    FluidSolidView fluidSolid(const Transform& fluidFrame) const {
        FluidSolidView v;
        const ScalarGrid* grid = phi;
        const RigidBody* body = rigid;
        v.phi = [grid, body, fluidFrame](const Vec3& fp) {
            const Vec3 local = body->pose.toLocal(fluidFrame.toWorld(fp));
            return grid->sample(local) * body->pose.scale;
        };
        v.velocity = [body, fluidFrame](const Vec3& fp) {
            return fluidFrame.dirToLocal(body->velocityAt(fluidFrame.toWorld(fp)));
        };
        boxThroughPoses(localMin, localMax, pose(), fluidFrame, &v.boundsMin, &v.boundsMax);
        v.id = id;
        return v;
    }

    // The box (frame `fluidFrame`) outside which fluidSolid's phi reads none of the cells
    // [lo, hi) of the grid (FluidSolidView::changed): Grid3::sample reads the 8 cells around its
    // point, so those cells reach the points whose index coordinates lie in [lo - 1, hi), within
    // half a cell of their outer faces (half a cell more of margin for the rounding of the
    // frames). A side on the grid's border reaches every point past it (a sample there reads the
    // border cells): the box goes `reach` (m, local) further out there, past every fluid node.
    void fluidBoxOfCells(const Vec3i& lo, const Vec3i& hi, const Transform& fluidFrame, float reach, Vec3* outLo,
                         Vec3* outHi) const {
        const GridShape& g = phi->shape();
        Vec3 a = g.origin + (Vec3(lo) - 1.0f) * g.spacing, c = g.origin + (Vec3(hi) + 1.0f) * g.spacing;
        for (int k = 0; k < 3; ++k) {
            if (lo[k] <= 0) a[k] -= reach;
            if (hi[k] >= g.size[k]) c[k] += reach;
        }
        boxThroughPoses(a, c, pose(), fluidFrame, outLo, outHi);
    }
};

}  // namespace corrode
