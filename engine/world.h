#pragma once
// The World owns all simulation state: bodies (each with its pose and, once meshed, its surface
// mesh) and the clock. World::step(dt) runs the paper's pipeline as named, timed stages.

#include <string>
#include <vector>

#include "core/math.h"
#include "core/profile.h"
#include "grid/transform.h"
#include "mesh/tri_mesh.h"

namespace corrode {

using BodyId = int;

struct Body {
    BodyId id = -1;
    std::string name;
    Transform pose;          // local -> world
    bool dynamic = false;    // static bodies never move (pillars, ground)
    Vec3 color{0.55f, 0.57f, 0.6f};  // linear RGB albedo
    TriMesh mesh;            // surface in the body's local frame
    uint64_t meshVersion = 0;  // bumped whenever `mesh` changes (renderers re-upload on change)
};

struct CameraDef {
    Vec3 eye{3.0f, 2.0f, 4.0f};
    Vec3 target{0.0f, 0.5f, 0.0f};
    float fovDegrees = 45.0f;
};

class World {
public:
    BodyId addBody(Body body);
    const std::vector<Body>& bodies() const { return mBodies; }
    Body* findBody(BodyId id);

    // Advances the simulation by dt seconds.
    void step(float dt);

    double time() const { return mTime; }
    int64_t stepCount() const { return mSteps; }
    const StepProfile& profile() const { return mProfile; }
    size_t triangleCount() const;

    CameraDef camera;
    Vec3 gravity{0.0f, -9.81f, 0.0f};  // m/s^2

private:
    std::vector<Body> mBodies;
    BodyId mNextId = 0;
    double mTime = 0.0;
    int64_t mSteps = 0;
    StepProfile mProfile;
};

}  // namespace corrode
