#pragma once
// A scene as plain data: what a scene file (assets/scenes/*.json, docs/scene-format.md) says,
// fully parsed and validated, before any grid is allocated. Loading is two-phase so a bad file
// never half-loads: scene_json.h turns a file into a SceneDef (or an error naming the file and
// the JSON path), then scene_load.h loads a SceneDef into a World (into a fresh World that
// replaces the caller's only on success).
//
// Units: SI throughout (m, s, kg, K, mol); angles in the file are degrees, here radians are
// already folded into quaternions. Every field's default is the file format's default.

#include <cmath>
#include <cstdint>
#include <string>
#include <vector>

#include "core/math.h"
#include "world.h"

namespace corrode {

// Current scene-file format version (the "format" key). Files with a larger number are rejected.
constexpr int kSceneFormatVersion = 1;

// One solid: a BodyDef ready for World::addBody plus what the world does not hold yet.
struct SolidDef {
    BodyDef body;                // shape (SDF) or body.objPath (absolute), pose, grid, density,
                                 // material (Arrhenius A and B, molar mass, heat: chem/chemistry.h)
    float objScale = 1.0f;       // OBJ only: uniform scale applied to the mesh's vertices
    float criticalShearStress = 0.0f;  // Pa, [0, 1e9]: erosion threshold (section 5.1; kept for
                                       // the erosion issue, unused yet)
    std::string jsonPath;        // "solids[2]", for messages
    GridShape gridShape;         // the grid addBody will allocate (for the memory estimate)
};

enum class AcidSourceKind : uint8_t {
    Bath,  // a constant bath: every surface point below `level` (world y) sees `concentration`
    Pour,  // a stream from `position` along `direction` between `start` and `end`
    Shot,  // one acid ball fired at `time` from `position` with `velocity` (scene_load.h
           // loadScene: played through World::playReplay)
};

// Acid sources. Shots are fired (scene_load.h loadScene); baths and pours become
// WorldSettings::sources (scene_load.h applySceneSettings, chem/acid_sources.h).
struct AcidSourceDef {
    AcidSourceKind kind = AcidSourceKind::Bath;
    std::string jsonPath;             // "acid[1]"
    float concentration = 1000.0f;    // mol/m^3 (1 mol/L = 1000), (0, 2e4]; bath and pour
    float temperature = 293.15f;      // K, [1, 1e4]; temperature of the acid
    // Bath
    float level = 0.0f;               // m, world y of the bath's free surface
    bool stirred = true;              // held at concentration and temperature (true), or
                                      // still: only tops the film up to concentration (false)
    // Pour and shot
    Vec3 position{0.0f};              // m, world
    Vec3 direction{0.0f, -1.0f, 0.0f};  // pour: unit, world (normalised on load)
    float radius = 0.05f;             // m: pour (0, 10] stream radius; shot (0, 1] ball radius
                                      // (default 0.03)
    float rate = 1.0f;                // pour: mol/s, (0, 1e6]
    float start = 0.0f;               // pour: s, >= 0
    float end = 1e30f;                // pour: s, > start (default: forever)
    // Shot
    float time = 0.0f;                // s, >= 0
    Vec3 velocity{0.0f, 0.0f, -8.0f}; // m/s, world; speed (0, 100]
    float moles = 0.02f;              // mol of HCl in the ball, (0, 100]
};

// The liquid (the file's "fluid" section, docs/scene-format.md): a box in the world, its
// resolution, the liquid's constants and boundaries, and the liquid regions at the start.
struct FluidDef {
    bool present = false;        // the file has a fluid section
    bool enabled = true;         // the fluid runs from the start (false: the app can switch it on)
    FluidConfig config;          // resolution, spacing, pose (the box's min corner in the world)
    FluidSettings settings;      // gravity is set from the scene's at load
    std::vector<Sdf> liquid;     // initial liquid regions, fluid frame (m)
    bool twoWay = true;          // the liquid pushes dynamic bodies (FluidPart::twoWay)
    float damping = 0.0f;        // 1/s (FluidPart::damping)
};

struct SceneDef {
    std::string name;           // the file's stem ("showcase")
    std::string description;    // one line
    std::string path;           // the file it came from ("" for scenes made in code)
    std::string resolvedJson;   // the document after --set overrides (checkpoints keep it)

    std::vector<SolidDef> solids;
    std::vector<AcidSourceDef> acid;
    FluidDef fluid;

    Vec3 gravity{0.0f, -9.81f, 0.0f};  // m/s^2
    float timeStep = 1.0f / 60.0f;     // s, (0, 1]: the longest World::step; a frame of 1/fps is
                                       // split into ceil((1/fps) / timeStep) equal steps
    int frames = 90;                   // default frame count of `corrode run`, [1, 1e7]
    double fps = 30.0;                 // default frames per simulated second, [0.01, 1e4]
    World::Camera camera;
    WorldSettings settings;            // ground, rigid solver, pieces, chemistry
};

// The most World::step calls one frame may take: the scene loader rejects a time_step (and
// `corrode run` an --fps) that would need more (issue 28: a tiny time_step overflowed the count).
constexpr int kMaxStepsPerFrame = 100000;

// Number of World::step calls per frame and their length, so frames stay exact in time.
// Saturates at kMaxStepsPerFrame + 1 (never overflows), so callers can tell "too many".
inline int stepsPerFrame(double frameDt, double timeStep) {
    const double n = std::ceil(frameDt / timeStep - 1e-9);
    if (!(n < double(kMaxStepsPerFrame) + 1.0)) return kMaxStepsPerFrame + 1;  // also NaN
    return n < 1.0 ? 1 : int(n);
}

}  // namespace corrode
