#include "play.h"

#include <glad/gl.h>
#define GLFW_INCLUDE_NONE
#include <GLFW/glfw3.h>
#include <imgui.h>
#include <imgui_impl_glfw.h>
#include <imgui_impl_opengl3.h>

#include <chrono>
#include <cstdio>
#include <cstdlib>
#include <algorithm>
#include <filesystem>

#include "cli.h"
#include "core/parallel.h"
#include "headless.h"
#include "render/camera.h"
#include "render/framebuffer.h"
#include "render/image.h"
#include "render/renderer.h"
#include "scene/scene_load.h"
#include "scene/scene_registry.h"
#include "shoot/aim.h"
#include "ui/panels.h"

namespace corrode {
namespace {

struct Options {
    std::string scene = kDefaultSceneName;
    int width = 1280, height = 720;
    int maxFrames = 0;            // 0: run until closed
    std::string screenshotPath;   // written after the last frame when --frames is given
};

struct Input {
    OrbitCamera* camera = nullptr;
    AppState* app = nullptr;
    bool takeScreenshot = false;
    bool leftWasDown = false;
    bool ground = true;           // the scene's ground plane, which the camera stays above
    float groundHeight = 0.0f;
    int pendingClicks = 0;        // left presses since the last frame (the press callback counts
                                  // them, so a click shorter than a frame still fires one ball)
    double lastX = 0, lastY = 0;
};

void onMouseButton(GLFWwindow* window, int button, int action, int) {
    auto* in = static_cast<Input*>(glfwGetWindowUserPointer(window));
    if (button == GLFW_MOUSE_BUTTON_LEFT && action == GLFW_PRESS && !ImGui::GetIO().WantCaptureMouse)
        ++in->pendingClicks;
}

void onKey(GLFWwindow* window, int key, int, int action, int) {
    auto* in = static_cast<Input*>(glfwGetWindowUserPointer(window));
    if (action != GLFW_PRESS || ImGui::GetIO().WantCaptureKeyboard) return;
    switch (key) {
        case GLFW_KEY_SPACE: in->app->paused = !in->app->paused; break;
        case GLFW_KEY_N: in->app->stepOnce = true; break;
        case GLFW_KEY_R: in->app->resetRequested = true; break;
        case GLFW_KEY_F12: in->takeScreenshot = true; break;
        case GLFW_KEY_F: in->app->fluidToggleRequested = true; break;
        case GLFW_KEY_H: in->app->tool = in->app->tool == Tool::Hose ? Tool::AcidGun : Tool::Hose; break;
        case GLFW_KEY_W: in->app->waveRequested = true; break;
        case GLFW_KEY_ESCAPE: glfwSetWindowShouldClose(window, GLFW_TRUE); break;
        default: break;
    }
}

void onScroll(GLFWwindow* window, double, double dy) {
    auto* in = static_cast<Input*>(glfwGetWindowUserPointer(window));
    if (ImGui::GetIO().WantCaptureMouse) return;
    in->camera->zoom(dy > 0 ? 0.9f : 1.0f / 0.9f);
    if (in->ground) in->camera->keepAbove(in->groundHeight);
}

// Mouse: left button shoots (a click fires one ball, holding fires a stream), right drag orbits,
// middle drag pans. Nothing reaches the camera or the gun while ImGui wants the mouse.
void updateMouse(GLFWwindow* window, Input* in, World* world, double realDt) {
    in->ground = world->settings.rigid.ground;
    in->groundHeight = world->settings.rigid.groundHeight;
    double x, y;
    glfwGetCursorPos(window, &x, &y);
    const double dx = x - in->lastX, dy = y - in->lastY;
    in->lastX = x;
    in->lastY = y;
    AppState& app = *in->app;
    const bool left = glfwGetMouseButton(window, GLFW_MOUSE_BUTTON_LEFT) == GLFW_PRESS;
    if (ImGui::GetIO().WantCaptureMouse) {
        in->leftWasDown = left;
        return;
    }
    if (glfwGetMouseButton(window, GLFW_MOUSE_BUTTON_RIGHT) == GLFW_PRESS)
        in->camera->orbit(float(-dx) * 0.008f, float(dy) * 0.008f);
    else if (glfwGetMouseButton(window, GLFW_MOUSE_BUTTON_MIDDLE) == GLFW_PRESS)
        in->camera->pan(float(dx) * 0.0015f, float(dy) * 0.0015f);
    if (in->ground) in->camera->keepAbove(in->groundHeight);  // never under the ground

    app.fireCooldown -= realDt;
    const bool pressed = left && !in->leftWasDown;
    in->leftWasDown = left;
    if (app.tool == Tool::Hose) {
        // The hose pours from just in front of the eye along the cursor's ray while held.
        app.hoseOn = left;
        if (left) {
            int w, h;
            glfwGetWindowSize(window, &w, &h);
            Vec3 origin, dir;
            in->camera->ray(float(x), float(y), float(w), float(h), &origin, &dir);
            app.hosePoint = origin + dir * 0.3f;
            app.hoseDir = dir;
        }
        return;
    }
    app.hoseOn = false;
    // One ball per click (counted by the press callback, however short the click), and a stream
    // while the button is held.
    const int clicks = in->pendingClicks;
    in->pendingClicks = 0;
    (void)pressed;
    const bool stream = left && !clicks && app.fireCooldown <= 0.0;
    for (int n = 0; n < (stream ? 1 : clicks); ++n) {
        int w, h;
        glfwGetWindowSize(window, &w, &h);
        Vec3 origin, dir;
        in->camera->ray(float(x), float(y), float(w), float(h), &origin, &dir);
        // The muzzle sits to the right of and below the eye, so the balls arc across the view
        // instead of hiding the spot they hit; the launch follows the ballistic arc to the point
        // under the cursor (engine/shoot/aim.h).
        const Vec3 eye = in->camera->eye();
        const Vec3 forward = glm::normalize(in->camera->target - eye);
        const Vec3 right = glm::normalize(glm::cross(forward, Vec3(0, 1, 0)));
        const Vec3 muzzle = eye + right * 0.12f - Vec3(0.0f, 0.08f, 0.0f);
        std::vector<ProjectileTarget> targets;
        for (const Body& b : world->bodies()) targets.push_back({&b.levelSet.phi, b.pose(), b.levelSet.bandWidth()});
        const RigidSettings& rs = world->settings.rigid;
        Shot shot;
        RayHit hit;
        const bool reach = aimShot(targets, rs.ground, rs.groundHeight, origin, dir, muzzle, app.shot, world->gravity,
                                   &shot, &hit);
        if (hit.hit && !reach)
            app.status = "out of reach at " + std::to_string(int(app.shot.speed)) + " m/s: raise the ball speed";
        app.lastAim = hit.point;
        app.lastAimValid = hit.hit;
        world->fire(shot);
        app.fireCooldown = 1.0 / std::max(app.fireRate, 0.1f);
    }
}

// The preset name of a scene argument (the file stem of a bundled scene, also when given by its
// path), so the Scene panel can highlight it; other files keep their path.
std::string presetName(const std::string& nameOrPath) {
    std::string path;
    if (!resolveScene(nameOrPath, &path).empty()) return nameOrPath;
    std::error_code ec;
    for (const SceneInfo& s : listScenes())
        if (std::filesystem::equivalent(s.path, path, ec)) return s.name;
    return nameOrPath;
}

// Loads a preset or scene file (scene_registry.h), with the first solid's grid at `resolution`
// cells (0: the file's; other solids scale with it). On failure prints why and keeps *world.
bool loadPlayScene(const std::string& name, int resolution, World* world, OrbitCamera* camera, AppState* app) {
    std::string path;
    std::string err = resolveScene(name, &path);
    SceneDef def;
    if (err.empty()) err = loadSceneFile(path, SceneLoadOptions{}, &def);
    const int fileResolution = def.solids.empty() ? 0 : def.solids[0].body.resolution;
    if (err.empty() && resolution > 0 && !def.solids.empty() && def.solids[0].body.resolution != resolution) {
        // Again with the resolutions overridden, so they are validated like the file's.
        SceneLoadOptions opts;
        const float f = float(resolution) / float(def.solids[0].body.resolution);
        for (size_t i = 0; i < def.solids.size(); ++i) {
            const int r = std::clamp(int(std::lround(float(def.solids[i].body.resolution) * f)), 16, 512);
            opts.overrides.push_back("solids[" + std::to_string(i) + "].resolution=" + std::to_string(r));
        }
        SceneDef scaled;
        err = loadSceneFile(path, opts, &scaled);
        if (err.empty()) def = std::move(scaled);
    }
    // The scene as `corrode run` loads it (scene_load.h): settings, solids, scripted shots; on
    // failure *world is kept.
    if (err.empty()) err = loadScene(def, world);
    if (!err.empty()) {
        std::fprintf(stderr, "corrode play: %s\n", err.c_str());
        app->status = err;
        return false;
    }
    // The scene's steps, as `corrode run` takes them (the Parameters panel may change the rate).
    app->fixedDt = frameSteps(def).dt;
    *camera = OrbitCamera::lookAt(world->camera.eye, world->camera.target,
                                  glm::radians(world->camera.fovDegrees));
    app->sceneResolution = fileResolution;  // the file's, also after a rebuild at another
    app->gridResolution = def.solids.empty() ? 0 : def.solids[0].body.resolution;
    // The plots restart with the new world (its step count starts again at 0).
    app->volumeHistory = History{};
    app->acidHistory = History{};
    app->lastPlottedStep = -1;
    app->status.clear();
    return true;
}

// After the headless fallback: what was rendered, where, and how to watch it in a window.
void printHeadlessSummary(const HeadlessOptions& h) {
    std::string path, description, error;
    const std::string name = presetName(h.scene);
    if (resolveScene(h.scene, &path).empty()) readSceneDescription(path, &description, &error);
    const std::string mark = " (default)";  // what `corrode list` shows; not needed here
    if (description.size() > mark.size() && description.compare(description.size() - mark.size(), mark.size(), mark) == 0)
        description.resize(description.size() - mark.size());
    const std::string where = std::filesystem::absolute(h.outDir).lexically_normal().string();
    std::printf("\ncorrode play: rendered %d frames of the scene '%s'%s%s\n", h.frames, name.c_str(),
                description.empty() ? "" : ": ", description.c_str());
    std::printf("corrode play: the pictures are %s/frame_00000.png to frame_%05d.png (and video.mp4 there when "
                "ffmpeg is on PATH)\n",
                where.c_str(), h.frames - 1);
    std::printf("corrode play: to play it interactively (shoot acid with the left mouse button, orbit with the "
                "right), run where there is a display:\n    corrode play --scene %s    (or ./scripts/demo.sh --scene %s)\n",
                name.c_str(), name.c_str());
}

int runWindow(const Options& o) {
    glfwSetErrorCallback([](int code, const char* msg) { std::fprintf(stderr, "GLFW error %d: %s\n", code, msg); });
    if (!glfwInit()) {
        std::fprintf(stderr, "corrode play: cannot initialise GLFW (is there a display?)\n");
        return kExitInternal;
    }
    glfwWindowHint(GLFW_CONTEXT_VERSION_MAJOR, 4);
    glfwWindowHint(GLFW_CONTEXT_VERSION_MINOR, 5);
    glfwWindowHint(GLFW_OPENGL_PROFILE, GLFW_OPENGL_CORE_PROFILE);
    glfwWindowHint(GLFW_OPENGL_FORWARD_COMPAT, GLFW_TRUE);
    GLFWwindow* window = glfwCreateWindow(o.width, o.height, "Corrode", nullptr, nullptr);
    if (!window) {
        std::fprintf(stderr, "corrode play: cannot create an OpenGL 4.5 core window\n");
        glfwTerminate();
        return kExitInternal;
    }
    glfwMakeContextCurrent(window);
    glfwSwapInterval(1);
    if (!gladLoadGL(glfwGetProcAddress)) {
        std::fprintf(stderr, "corrode play: cannot load OpenGL functions\n");
        return kExitInternal;
    }

    IMGUI_CHECKVERSION();
    ImGui::CreateContext();
    ImGui::StyleColorsDark();
    ImGui_ImplGlfw_InitForOpenGL(window, true);  // installs its callbacks, chaining ours below
    ImGui_ImplOpenGL3_Init("#version 450");

    World world;
    AppState app;
    app.sceneName = presetName(o.scene);
    OrbitCamera camera;
    if (!loadPlayScene(o.scene, 0, &world, &camera, &app)) {
        return kExitBadInput;
    }
    Renderer renderer;
    if (std::string err = renderer.init(); !err.empty()) {
        std::fprintf(stderr, "corrode play: renderer: %s\n", err.c_str());
        return kExitInternal;
    }

    Input input;
    input.camera = &camera;
    input.app = &app;
    glfwSetWindowUserPointer(window, &input);
    // GLFW keeps one callback per event: ours run after ImGui's (installed above) by chaining.
    static GLFWkeyfun imguiKey = nullptr;
    static GLFWscrollfun imguiScroll = nullptr;
    imguiKey = glfwSetKeyCallback(window, [](GLFWwindow* w, int k, int s, int a, int m) {
        if (imguiKey) imguiKey(w, k, s, a, m);
        onKey(w, k, s, a, m);
    });
    static GLFWmousebuttonfun imguiButton = nullptr;
    imguiButton = glfwSetMouseButtonCallback(window, [](GLFWwindow* w, int b, int a, int m) {
        if (imguiButton) imguiButton(w, b, a, m);
        onMouseButton(w, b, a, m);
    });
    imguiScroll = glfwSetScrollCallback(window, [](GLFWwindow* w, double x, double y) {
        if (imguiScroll) imguiScroll(w, x, y);
        onScroll(w, x, y);
    });

    const auto start = std::chrono::steady_clock::now();
    auto last = start;
    double accumulator = 0.0;
    int frame = 0;
    while (!glfwWindowShouldClose(window)) {
        glfwPollEvents();
        const auto now = std::chrono::steady_clock::now();
        const double realDt = std::chrono::duration<double>(now - last).count();
        last = now;
        app.lastFrameMs = realDt * 1000.0;
        app.frameMs.push(float(app.lastFrameMs));
        const double t = std::chrono::duration<double>(now - start).count();

        updateMouse(window, &input, &world, realDt);
        if (!app.requestedScene.empty()) {
            if (loadPlayScene(app.requestedScene, 0, &world, &camera, &app)) {
                app.sceneName = app.requestedScene;
                renderer.forgetWorld();
            }
            app.requestedScene.clear();
            accumulator = 0.0;
        }
        if (app.resetRequested || app.rebuildRequested) {
            // Reset keeps the grid resolution chosen in the Scene panel; so does a rebuild.
            const int res = app.gridResolution;
            const OrbitCamera keep = camera;
            if (loadPlayScene(app.sceneName, res, &world, &camera, &app)) {
                renderer.forgetWorld();
                app.gridResolution = res;
                if (app.rebuildRequested)
                    app.status = "rebuilt at " + std::to_string(res) + " cells along the first solid's longest axis";
            }
            if (app.rebuildRequested) camera = keep;  // same view at another resolution
            app.resetRequested = app.rebuildRequested = false;
            accumulator = 0.0;
        }
        // The liquid: switched on or off (a scene without one gets an empty tank), the hose, the
        // paddles, and a rebuild at another resolution.
        if (app.fluidToggleRequested || (app.hoseOn && !world.fluid().enabled)) {
            const bool on = app.fluidToggleRequested ? !world.fluid().enabled : true;
            std::string err = on ? world.ensureFluidDomain() : std::string();
            if (err.empty()) world.setFluidEnabled(on);
            app.status = err.empty() ? std::string("liquid ") + (world.fluid().enabled ? "on" : "off") : "fluid: " + err;
            if (world.fluid().enabled) {
                const Vec3i r = world.fluid().config.resolution;
                app.status += " (" + std::to_string(r.x) + "x" + std::to_string(r.y) + "x" + std::to_string(r.z) + " cells)";
            }
            std::printf("corrode play: %s\n", app.status.c_str());
            std::fflush(stdout);
            app.fluidToggleRequested = false;
        }
        if (app.waveRequested) {
            bool any = false;
            for (const FluidKinematicSolid& k : world.fluid().settings.kinematicSolids) any |= k.enabled;
            for (FluidKinematicSolid& k : world.fluid().settings.kinematicSolids) k.enabled = !any;
            app.waveRequested = false;
        }
        if (app.fluidRebuildRequested && world.fluid().present) {
            FluidConfig c = world.fluid().config;
            const Vec3 extent = Vec3(c.resolution) * c.spacing;
            fitFluidCells(extent, std::max(app.fluidResolution, 8), &c);
            FluidPart& f = world.fluid();
            std::string err = validate(c, f.settings);
            if (err.empty()) {
                f.config = c;
                err = world.rebuildFluid();
            }
            app.status = err.empty() ? "fluid rebuilt at " + std::to_string(app.fluidResolution) + " cells" : "fluid: " + err;
            app.fluidRebuildRequested = false;
        }
        world.setHose(app.hoseOn && world.fluid().enabled, app.hosePoint, app.hoseDir, app.hoseSpeed, app.hoseRadius);
        // Fixed steps; at most 4 per frame so a slow frame does not spiral.
        if (!app.paused) accumulator += std::min(realDt, 0.1) * app.timeScale;
        int steps = 0;
        while (accumulator >= app.fixedDt && steps < 4) {
            world.step(app.fixedDt);
            accumulator -= app.fixedDt;
            ++steps;
        }
        if (steps == 4) accumulator = 0.0;
        if (app.stepOnce) {
            world.step(app.fixedDt);
            app.stepOnce = false;
        }

        ImGui_ImplOpenGL3_NewFrame();
        ImGui_ImplGlfw_NewFrame();
        ImGui::NewFrame();
        drawAllPanels(&world, &renderer.settings, &app, t);
        ImGui::Render();

        int fbw, fbh;
        glfwGetFramebufferSize(window, &fbw, &fbh);
        glBindFramebuffer(GL_FRAMEBUFFER, 0);
        renderer.render(world, camera, fbw, fbh);
        ImGui_ImplOpenGL3_RenderDrawData(ImGui::GetDrawData());

        ++frame;
        const bool last_frame = o.maxFrames > 0 && frame >= o.maxFrames;
        if (input.takeScreenshot || (last_frame && !o.screenshotPath.empty())) {
            const std::string path = input.takeScreenshot ? timestampedName("corrode") : o.screenshotPath;
            glReadBuffer(GL_BACK);
            const std::string err = writePng(path, readPixels(fbw, fbh));
            app.status = err.empty() ? "saved screenshot " + path : err;
            std::printf("corrode: %s\n", app.status.c_str());
            input.takeScreenshot = false;
        }
        glfwSwapBuffers(window);
        if (last_frame) break;
    }
    if (o.maxFrames > 0) {
        // What was simulated, measured on the world: the length of its steps is the scene's
        // (frameSteps), as in `corrode run`.
        const int64_t steps = world.stepCount();
        std::printf("corrode play: %d frames, %lld steps of %.6g s, %.6g s simulated\n", frame,
                    static_cast<long long>(steps), steps > 0 ? world.time() / double(steps) : 0.0, world.time());
    }

    ImGui_ImplOpenGL3_Shutdown();
    ImGui_ImplGlfw_Shutdown();
    ImGui::DestroyContext();
    glfwDestroyWindow(window);
    glfwTerminate();
    return kExitOk;
}

}  // namespace

int playCommand(const PlayArgs& args) {
    Options o;
    o.scene = args.scene;
    o.width = args.width;
    o.height = args.height;
    o.maxFrames = args.frames;
    o.screenshotPath = args.screenshot;

    const char* display = std::getenv("DISPLAY");
    const char* wayland = std::getenv("WAYLAND_DISPLAY");
    const bool hasDisplay = (display && *display) || (wayland && *wayland);
    if (args.headless || !hasDisplay) {
        if (!args.headless)
            std::printf("corrode play: no display found; rendering scene '%s' headlessly instead\n", o.scene.c_str());
        HeadlessOptions h;
        h.scene = o.scene;
        h.frames = o.maxFrames > 0 ? o.maxFrames : 90;
        h.fps = 0.0;  // the scene's, as `corrode run` (its frames are split into the scene's steps)
        h.outDir = args.outDir;
        h.width = std::min(o.width, 1280);
        h.height = std::min(o.height, 720);
        h.renderEvery = 1;
        const int rc = runHeadless(h);
        if (rc == kExitOk) printHeadlessSummary(h);
        return rc;
    }
    return runWindow(o);
}

}  // namespace corrode
