// The command lines of `corrode run` and `corrode list`.
#include <cstdio>
#include <string>
#include <vector>

#include "cli.h"
#include "core/parallel.h"
#include "headless.h"
#include "run.h"

namespace corrode {
namespace {

// ArgParser keeps one value per option; --set and --probe may repeat, so they are taken out of
// the arguments first (both `--set X` and `--set=X`).
std::string takeRepeated(const std::string& name, std::vector<std::string>* args, std::vector<std::string>* values) {
    std::vector<std::string> rest;
    const std::string flag = "--" + name, prefix = flag + "=";
    for (size_t i = 0; i < args->size(); ++i) {
        const std::string& a = (*args)[i];
        if (a == flag) {
            if (i + 1 >= args->size()) return "corrode run: option '" + flag + "' needs a value";
            values->push_back((*args)[++i]);
        } else if (a.rfind(prefix, 0) == 0) {
            values->push_back(a.substr(prefix.size()));
        } else {
            rest.push_back(a);
        }
    }
    *args = std::move(rest);
    return {};
}

int fail(const std::string& msg) {
    std::fprintf(stderr, "%s\n", msg.c_str());
    return kExitBadInput;
}

}  // namespace

int runCommand(int argc, char** argv) {
    ArgParser p("corrode run",
                "Run a scene headlessly (no window, no X server) and write its statistics, images, meshes, VDB\n"
                "volumes, probes and checkpoints into one folder (see README 'corrode run').");
    p.option("scene", "NAME|FILE", "bundled scene name ('corrode list') or a scene .json file", kDefaultSceneName);
    p.option("frames", "N", "frames to simulate (default: the scene's \"frames\")");
    p.option("fps", "F", "frames per simulated second (default: the scene's \"fps\")");
    p.option("out", "DIR", "output folder", "corrode-out");
    p.option("set", "KEY.PATH=VALUE", "override a scene value, e.g. solids[0].resolution=32 (repeatable)");
    p.option("render-every", "K", "write a PNG every K frames (and video.mp4 with ffmpeg), 0 for none", "1");
    p.option("size", "WxH", "image size in pixels", "960x540");
    p.option("mesh-every", "K", "write each body's world-space mesh every K frames, 0 for none", "0");
    p.option("mesh-format", "ply|obj", "mesh file format", "ply");
    p.option("vdb-every", "K", "write phi_<body> and density_<body> to a .vdb every K frames, 0 for none", "0");
    p.option("probe", "FIELD:x0,y0,z0:x1,y1,z1:N", "sample phi or density at N points along a world line into probe_<n>.csv (repeatable)");
    p.option("probe-every", "K", "sample the probes every K frames", "1");
    p.option("checkpoint-every", "K", "write a checkpoint every K frames, 0 for none", "0");
    p.option("resume", "FILE", "continue from a checkpoint (its scene and fps; --frames is the total)");
    p.option("replay", "FILE", "acid shots to fire from a replay file (the app records them), with the scene's own");
    p.option("threads", "T", "simulation threads (results do not depend on it)", "2");
    p.option("max-grid-memory", "GiB", "refuse scenes whose grids need more memory", "4");
    p.flag("no-progress", "no progress bar or progress lines on stderr");
    p.flag("no-video", "do not encode video.mp4 even when ffmpeg is on PATH");

    std::vector<std::string> args(argv, argv + argc);
    std::vector<std::string> sets, probes;
    if (std::string err = takeRepeated("set", &args, &sets); !err.empty()) return fail(err);
    if (std::string err = takeRepeated("probe", &args, &probes); !err.empty()) return fail(err);
    if (std::string err = p.parse(args); !err.empty()) return fail(err);
    if (p.has("help")) {
        std::printf("%s", p.usage().c_str());
        return kExitOk;
    }
    RunOptions o;
    std::string err;
    o.scene = p.get("scene");
    o.overrides = sets;
    if (p.has("frames")) o.frames = int(p.getInt("frames", 1, 10000000, &err));
    if (err.empty() && p.has("fps")) o.fps = p.getDouble("fps", 0.01, 10000.0, &err);
    if (err.empty()) o.renderEvery = int(p.getInt("render-every", 0, 10000000, &err));
    if (err.empty()) p.getSize("size", 8192, &o.width, &o.height, &err);
    if (err.empty()) o.meshEvery = int(p.getInt("mesh-every", 0, 10000000, &err));
    if (err.empty()) o.vdbEvery = int(p.getInt("vdb-every", 0, 10000000, &err));
    if (err.empty()) o.probeEvery = int(p.getInt("probe-every", 1, 10000000, &err));
    if (err.empty()) o.checkpointEvery = int(p.getInt("checkpoint-every", 0, 10000000, &err));
    int threads = 2;
    if (err.empty()) threads = int(p.getInt("threads", 1, 64, &err));
    double gib = 4;
    if (err.empty()) gib = p.getDouble("max-grid-memory", 0.001, 1024.0, &err);
    if (!err.empty()) return fail(err);
    o.maxGridBytes = int64_t(gib * double(int64_t(1) << 30));
    const std::string format = p.get("mesh-format");
    if (format == "ply") o.meshFormat = MeshFormat::Ply;
    else if (format == "obj") o.meshFormat = MeshFormat::Obj;
    else return fail("corrode run: --mesh-format expects ply or obj, got '" + format + "'");
    for (const std::string& text : probes) {
        ProbeSpec spec;
        if (std::string perr = parseProbe(text, &spec); !perr.empty()) return fail("corrode run: " + perr);
        o.probes.push_back(spec);
    }
    o.outDir = p.get("out");
    o.resume = p.get("resume");
    o.replay = p.get("replay");
    if (!o.resume.empty() && (p.has("scene") || !sets.empty()))
        return fail("corrode run: --resume takes the scene from the checkpoint; drop --scene and --set");
    o.progress = !p.has("no-progress");
    o.video = !p.has("no-video");
    setThreadCount(threads);
    return runScene(o);
}

int listCommand(int argc, char** argv) {
    ArgParser p("corrode list", "List the bundled scenes (" + sceneDirectory() + ") with a one-line description.");
    if (std::string err = p.parse(std::vector<std::string>(argv, argv + argc)); !err.empty()) return fail(err);
    if (p.has("help")) {
        std::printf("%s", p.usage().c_str());
        return kExitOk;
    }
    for (const SceneInfo& s : listScenes()) std::printf("%-16s %s\n", s.name.c_str(), s.description.c_str());
    return kExitOk;
}

}  // namespace corrode
