#include "headless.h"

#include <glad/gl.h>

#include <chrono>
#include <cstdio>
#include <filesystem>
#include <unistd.h>

#include "cli.h"
#include "core/parallel.h"
#include "render/camera.h"
#include "render/framebuffer.h"
#include "render/gl_context_egl.h"
#include "render/image.h"
#include "render/renderer.h"
#include "scene/builtin_scenes.h"

namespace corrode {
namespace fs = std::filesystem;

namespace {

std::string sceneNames() {
    std::string s;
    for (const SceneInfo& i : builtinScenes()) s += (s.empty() ? "" : ", ") + i.name;
    return s;
}

}  // namespace

int runHeadless(const HeadlessOptions& o) {
    World world;
    if (!buildScene(o.scene, &world)) {
        std::fprintf(stderr, "corrode: unknown scene '%s' (available: %s)\n", o.scene.c_str(),
                     sceneNames().c_str());
        return kExitBadInput;
    }
    std::error_code ec;
    fs::create_directories(o.outDir, ec);
    if (ec) {
        std::fprintf(stderr, "corrode: cannot create output folder '%s': %s\n", o.outDir.c_str(),
                     ec.message().c_str());
        return kExitBadInput;
    }

    EglContext gl;
    Framebuffer fbo;
    Renderer renderer;
    const bool rendering = o.renderEvery > 0;
    if (rendering) {
        if (std::string err = gl.create(); !err.empty()) {
            std::fprintf(stderr, "corrode: headless OpenGL context failed: %s\n", err.c_str());
            return kExitInternal;
        }
        if (!fbo.create(o.width, o.height)) {
            std::fprintf(stderr, "corrode: cannot create a %dx%d framebuffer\n", o.width, o.height);
            return kExitInternal;
        }
        if (std::string err = renderer.init(); !err.empty()) {
            std::fprintf(stderr, "corrode: renderer: %s\n", err.c_str());
            return kExitInternal;
        }
    }
    const OrbitCamera camera =
        OrbitCamera::lookAt(world.camera.eye, world.camera.target, glm::radians(world.camera.fovDegrees));

    const bool tty = isatty(fileno(stderr));
    const auto start = std::chrono::steady_clock::now();
    const float dt = float(1.0 / o.fps);
    int written = 0, lastDecile = -1;
    for (int f = 0; f < o.frames; ++f) {
        world.step(dt);
        if (rendering && f % o.renderEvery == 0) {
            fbo.bind();
            renderer.render(world, camera, o.width, o.height);
            char name[64];
            std::snprintf(name, sizeof name, "frame_%05d.png", f);
            const std::string path = (fs::path(o.outDir) / name).string();
            if (std::string err = writePng(path, readPixels(o.width, o.height)); !err.empty()) {
                std::fprintf(stderr, "corrode: %s\n", err.c_str());
                return kExitInternal;
            }
            ++written;
        }
        if (o.progress) {
            const double elapsed =
                std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
            const double rate = (f + 1) / std::max(elapsed, 1e-9);
            const double eta = (o.frames - f - 1) / rate;
            const int decile = (f + 1) * 10 / o.frames;
            if (tty) {
                const int bar = (f + 1) * 30 / o.frames;
                std::fprintf(stderr, "\r[%-30s] %d/%d  %.1f frames/s  ETA %.0fs", std::string(size_t(bar), '#').c_str(),
                             f + 1, o.frames, rate, eta);
                if (f + 1 == o.frames) std::fprintf(stderr, "\n");
            } else if (decile != lastDecile) {
                std::fprintf(stderr, "corrode: %d%% (%d/%d frames, %.1f frames/s, ETA %.0fs)\n",
                             decile * 10, f + 1, o.frames, rate, eta);
            }
            lastDecile = decile;
        }
    }
    std::printf("corrode: wrote %d frame%s of scene '%s' to %s\n", written, written == 1 ? "" : "s",
                o.scene.c_str(), fs::absolute(o.outDir).string().c_str());
    return kExitOk;
}

int runCommand(int argc, char** argv) {
    ArgParser p("corrode run", "Run a scene headlessly (no window, no X server) and write its output.");
    p.option("scene", "NAME", "scene to run; 'corrode list' shows them", "showcase");
    p.option("frames", "N", "frames to simulate", "60");
    p.option("fps", "F", "frames per simulated second", "30");
    p.option("out", "DIR", "output folder", "corrode-out");
    p.option("render-every", "K", "write a PNG every K frames, 0 for none", "1");
    p.option("size", "WxH", "image size in pixels", "960x540");
    p.option("threads", "T", "simulation threads", "2");
    const std::vector<std::string> args(argv, argv + argc);
    if (std::string err = p.parse(args); !err.empty()) {
        std::fprintf(stderr, "%s\n", err.c_str());
        return kExitBadInput;
    }
    if (p.has("help")) {
        std::printf("%s", p.usage().c_str());
        return kExitOk;
    }
    HeadlessOptions o;
    std::string err;
    o.scene = p.get("scene");
    o.frames = int(p.getInt("frames", 1, 10000000, &err));
    if (err.empty()) o.fps = p.getDouble("fps", 0.01, 10000.0, &err);
    if (err.empty()) o.renderEvery = int(p.getInt("render-every", 0, 10000000, &err));
    if (err.empty()) p.getSize("size", 8192, &o.width, &o.height, &err);
    int threads = 2;
    if (err.empty()) threads = int(p.getInt("threads", 1, 64, &err));
    if (!err.empty()) {
        std::fprintf(stderr, "%s\n", err.c_str());
        return kExitBadInput;
    }
    o.outDir = p.get("out");
    setThreadCount(threads);
    return runHeadless(o);
}

int listCommand(int argc, char** argv) {
    ArgParser p("corrode list", "List the bundled scenes with a one-line description.");
    if (std::string err = p.parse(std::vector<std::string>(argv, argv + argc)); !err.empty()) {
        std::fprintf(stderr, "%s\n", err.c_str());
        return kExitBadInput;
    }
    if (p.has("help")) {
        std::printf("%s", p.usage().c_str());
        return kExitOk;
    }
    for (const SceneInfo& s : builtinScenes()) std::printf("%-16s %s\n", s.name.c_str(), s.description.c_str());
    return kExitOk;
}

}  // namespace corrode
