#include "scene/scene_load.h"

#include <algorithm>
#include <cstdio>

#include "chem/chemistry.h"
#include "model/build.h"
#include "model/obj_import.h"
#include "scene/scene_registry.h"

namespace corrode {
namespace {

// True when some cell centre of `shape` is inside the SDF (phi < 0), so the solid has mass.
bool hasInsideCell(const Sdf& sdf, const GridShape& shape) {
    for (int k = 0; k < shape.size.z; ++k)
        for (int j = 0; j < shape.size.y; ++j)
            for (int i = 0; i < shape.size.x; ++i)
                if (sdf.eval(shape.cellCenter(i, j, k)) < 0.0f) return true;
    return false;
}

// A dynamic body the rigid solver can move: 1 mg to 1e20 kg and 1e-15 to 1e30 kg m^2 about every
// axis, so its mass, inertia and their inverses stay finite in float (issue 28).
std::string checkDynamicMass(const SolidDef& s, const Body& b) {
    if (!b.dynamic()) return {};
    const Mat3& I = b.rigid.inertiaLocal();
    const double m = b.mass.mass;
    auto inRange = [](double v, double lo, double hi) { return v >= lo && v <= hi; };  // false for NaN, inf
    if (inRange(m, 1e-6, 1e20) && inRange(I[0][0], 1e-15, 1e30) && inRange(I[1][1], 1e-15, 1e30) &&
        inRange(I[2][2], 1e-15, 1e30))
        return {};
    const bool light = !(m >= 1e-6) || !(I[0][0] >= 1e-15f) || !(I[1][1] >= 1e-15f) || !(I[2][2] >= 1e-15f);
    char buf[260];
    std::snprintf(buf, sizeof buf, "the dynamic solid '%s' weighs %.3g kg (inertia %.3g, %.3g, %.3g kg m^2): too %s "
                  "for the rigid solver (from 1e-6 to 1e20 kg, inertia 1e-15 to 1e30 kg m^2); %s its density or size, "
                  "or make it static",
                  s.body.name.c_str(), m, double(I[0][0]), double(I[1][1]), double(I[2][2]), light ? "light" : "heavy",
                  light ? "raise" : "lower");
    return s.jsonPath + ": " + buf;
}

std::string addObjSolid(const SolidDef& s, World* world) {
    const BodyDef& def = s.body;
    ObjMesh obj;
    ObjResult r = loadObj(def.objPath, &obj);
    if (!r.ok) return s.jsonPath + ".mesh: " + r.error;
    if (s.objScale != 1.0f) {
        for (Vec3& p : obj.positions) p *= s.objScale;
        obj.bounds = Aabb{obj.bounds.min * s.objScale, obj.bounds.max * s.objScale};
    }
    const GridShape shape = fitGridShape(obj.bounds, def.resolution, def.bandCells);
    Body body;
    body.name = def.name;
    body.color = def.color;
    meshToLevelSet(obj, shape, def.bandCells, &body.levelSet, &r);
    fillDensity(def.density, shape, &body.density);
    body.material = def.material;
    resetChemGrids(shape, world->settings.chemistry, world->settings.trackGas, &body.chem);
    body.rigid.pose = def.pose;
    body.rigid.dynamic = def.dynamic;
    body.rigid.friction = def.friction;
    body.rigid.restitution = def.restitution;
    body.mass = computeMassProperties(body.levelSet, body.density, world->settings.volumeMethod);
    // Static solids too (issue 28): a mesh with no cell inside would be an invisible body with
    // mass (no surface to mesh, a smeared volume from the band).
    if (!(body.mass.mass > 0.0) || body.mass.insideCells == 0)
        return s.jsonPath + ": the " + (def.dynamic ? "dynamic " : "") + "solid '" + def.name +
               "' has no cell inside its mesh at resolution " + std::to_string(def.resolution) +
               "; raise the resolution";
    body.rigid.setMassProperties(float(body.mass.mass), Vec3(body.mass.centerOfMass), Mat3(body.mass.inertia));
    body.rigid.linearVelocity = def.velocity;
    body.rigid.angularVelocity = def.angularVelocity;
    if (std::string err = checkDynamicMass(s, body); !err.empty()) return err;
    body.id = world->clock().nextId;
    world->addBuiltBody(std::move(body));
    return {};
}

// The scene's baths and pours (acid sources of type "bath" and "pour"), in file order.
AcidSources sceneAcidSources(const SceneDef& scene) {
    AcidSources out;
    for (const AcidSourceDef& a : scene.acid) {
        if (a.kind == AcidSourceKind::Bath) {
            AcidBath b;
            b.level = a.level;
            b.concentration = a.concentration;
            b.temperature = a.temperature;
            b.stirred = a.stirred;
            out.baths.push_back(b);
        } else if (a.kind == AcidSourceKind::Pour) {
            AcidPour p;
            p.position = a.position;
            p.direction = a.direction;
            p.radius = a.radius;
            p.rate = a.rate;
            p.concentration = a.concentration;
            p.temperature = a.temperature;
            p.start = a.start;
            p.end = a.end;
            out.pours.push_back(p);
        }
    }
    return out;
}

// The scene's scripted shots (acid sources of type "shot") as a replay, in time order.
Replay sceneShots(const SceneDef& scene) {
    Replay r;
    for (const AcidSourceDef& a : scene.acid) {
        if (a.kind != AcidSourceKind::Shot) continue;
        Shot s;
        s.time = a.time;
        s.origin = a.position;
        const float speed = glm::length(a.velocity);
        s.direction = speed > 0.0f ? a.velocity / speed : Vec3(0, -1, 0);
        s.params.speed = speed;
        s.params.radius = a.radius;
        s.params.acid = a.moles;
        r.shots.push_back(s);
    }
    std::stable_sort(r.shots.begin(), r.shots.end(), [](const Shot& x, const Shot& y) { return x.time < y.time; });
    return r;
}

// The scene's solids on a fresh World with its settings: "" or the message.
std::string buildBodies(const SceneDef& scene, World* fresh) {
    applySceneSettings(scene, fresh);
    for (const SolidDef& s : scene.solids) {
        if (!s.body.objPath.empty()) {
            if (std::string err = addObjSolid(s, fresh); !err.empty()) return err;
            continue;
        }
        if (s.body.dynamic && !hasInsideCell(s.body.shape, s.gridShape))
            return s.jsonPath + ": the dynamic solid '" + s.body.name + "' has no cell inside its shape at resolution " +
                   std::to_string(s.body.resolution) + "; raise the resolution";
        if (std::string err = fresh->addBody(s.body); !err.empty()) return s.jsonPath + ": " + err;
        if (std::string err = checkDynamicMass(s, fresh->bodies().back()); !err.empty()) return err;
    }
    return {};
}

}  // namespace

void applySceneSettings(const SceneDef& scene, World* world) {
    world->settings = scene.settings;
    world->settings.sources = sceneAcidSources(scene);
    world->gravity = scene.gravity;
    world->camera = scene.camera;
}

std::string loadScene(const SceneDef& scene, World* world, const SceneBuildOptions& options) {
    World fresh;
    if (std::string err = buildBodies(scene, &fresh); !err.empty()) return err;
    Replay shots;
    if (options.playShots) shots = sceneShots(scene);
    if (!options.extraShots.empty()) {
        shots.shots.insert(shots.shots.end(), options.extraShots.begin(), options.extraShots.end());
        std::stable_sort(shots.shots.begin(), shots.shots.end(),
                         [](const Shot& a, const Shot& b) { return a.time < b.time; });
    }
    if (!shots.shots.empty()) fresh.playReplay(shots);  // World keeps its own copy: fresh may move
    if (std::string err = applySceneFluid(scene, &fresh); !err.empty()) return err;
    *world = std::move(fresh);
    return {};
}

std::string applySceneFluid(const SceneDef& scene, World* world) {
    if (!scene.fluid.present) return {};
    FluidSettings fs = scene.fluid.settings;
    fs.gravity = scene.gravity;
    if (std::string err = world->configureFluid(scene.fluid.config, fs, scene.fluid.liquid, scene.fluid.enabled);
        !err.empty())
        return "fluid: " + err;
    world->fluid().twoWay = scene.fluid.twoWay;
    world->fluid().damping = scene.fluid.damping;
    return {};
}

std::string loadNamedScene(const std::string& nameOrPath, const SceneLoadOptions& parse,
                           const SceneBuildOptions& build, SceneDef* def, World* world) {
    std::string path;
    if (std::string err = resolveScene(nameOrPath, &path); !err.empty()) return err;
    if (std::string err = loadSceneFile(path, parse, def); !err.empty()) return err;
    if (std::string err = loadScene(*def, world, build); !err.empty()) return path + ": " + err;
    return {};
}

FrameSteps frameSteps(const SceneDef& scene, double fps) {
    const double frameDt = 1.0 / (fps > 0.0 ? fps : scene.fps);
    FrameSteps f;
    f.steps = stepsPerFrame(frameDt, scene.timeStep);
    f.dt = float(frameDt / f.steps);
    return f;
}

}  // namespace corrode
