#include "run.h"

#include <glad/gl.h>

#include <algorithm>
#include <cerrno>
#include <chrono>
#include <cmath>
#include <csignal>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <limits>
#include <sstream>
#include <spawn.h>
#include <sys/wait.h>
#include <unistd.h>

#include "cli.h"
#include "core/file_check.h"
#include "io/stats_json.h"
#include "io/vdb_io.h"
#include "render/camera.h"
#include "render/framebuffer.h"
#include "render/gl_context_egl.h"
#include "render/image.h"
#include "render/renderer.h"
#include "scene/checkpoint.h"
#include "scene/scene_load.h"

extern char** environ;

namespace corrode {
namespace fs = std::filesystem;

namespace {

volatile std::sig_atomic_t gStopSignal = 0;

void onStopSignal(int sig) {
    if (gStopSignal != 0) {  // a second signal: stop now
        std::signal(sig, SIG_DFL);
        std::raise(sig);
        return;
    }
    gStopSignal = sig;
}

// Installs the handlers for the run's lifetime and restores the previous ones after.
class SignalGuard {
public:
    SignalGuard() {
        gStopSignal = 0;
        struct sigaction sa {};
        sa.sa_handler = onStopSignal;
        sigemptyset(&sa.sa_mask);
        sigaction(SIGINT, &sa, &mOldInt);
        sigaction(SIGTERM, &sa, &mOldTerm);
    }
    ~SignalGuard() {
        sigaction(SIGINT, &mOldInt, nullptr);
        sigaction(SIGTERM, &mOldTerm, nullptr);
    }

private:
    struct sigaction mOldInt {}, mOldTerm {};
};

std::string frameName(const char* prefix, int64_t frame, const char* suffix) {
    char buf[64];
    std::snprintf(buf, sizeof buf, "%s%05lld%s", prefix, static_cast<long long>(frame), suffix);
    return buf;
}

std::string writeTextAtomically(const std::string& path, const std::string& text) {
    const std::string tmp = path + ".tmp";
    {
        std::ofstream out(tmp, std::ios::binary | std::ios::trunc);
        out << text;
        out.flush();
        out.close();
        if (out.fail()) {
            std::remove(tmp.c_str());
            return "cannot write " + path + " (disk full?)";
        }
    }
    std::error_code ec;
    fs::rename(tmp, path, ec);
    if (ec) {
        std::remove(tmp.c_str());
        return "cannot rename " + tmp + " to " + path + ": " + ec.message();
    }
    return {};
}

// An append-only log (stats.jsonl, probe CSVs): each record written whole and flushed.
class AppendLog {
public:
    ~AppendLog() { close(); }
    // Opens `path`; with keepBefore >= 0, first keeps only the existing lines whose frame (read
    // by frameOf) is below keepBefore, plus the header lines (frameOf < -1 means header).
    std::string open(const std::string& path, const std::string& header, int64_t keepBefore,
                     int64_t (*frameOf)(const std::string&)) {
        mPath = path;
        std::string kept = header;
        std::error_code ec;
        if (keepBefore >= 0 && fs::exists(path, ec)) {
            std::ifstream in(path);
            std::string line;
            bool first = true;
            while (std::getline(in, line)) {
                const bool isHeader = first && !header.empty();
                first = false;
                if (isHeader) continue;
                const int64_t f = frameOf(line);
                if (f >= 0 && f < keepBefore) kept += line + "\n";
            }
        }
        if (std::string err = writeTextAtomically(path, kept); !err.empty()) return err;
        mFile = std::fopen(path.c_str(), "ab");
        if (!mFile) return "cannot open " + path + " for appending";
        return {};
    }
    // On a failed write (a full disk) the file is cut back to its last whole record, so it never
    // ends in half a line (issue 28).
    std::string append(const std::string& text) {
        const long before = std::ftell(mFile);
        if (std::fwrite(text.data(), 1, text.size(), mFile) != text.size() || std::fflush(mFile) != 0) {
            const int err = errno;
            std::clearerr(mFile);
            if (before >= 0 && ::ftruncate(fileno(mFile), off_t(before)) == 0) std::fseek(mFile, before, SEEK_SET);
            return "cannot append to " + mPath + ": " + std::strerror(err) + " (the file keeps its whole lines)";
        }
        return {};
    }
    void close() {
        if (mFile) std::fclose(mFile);
        mFile = nullptr;
    }

private:
    std::string mPath;
    FILE* mFile = nullptr;
};

int64_t csvLineFrame(const std::string& line) {
    if (line.empty() || !std::isdigit(static_cast<unsigned char>(line[0]))) return -1;
    return std::strtoll(line.c_str(), nullptr, 10);
}

std::string findOnPath(const std::string& program) {
    const char* path = std::getenv("PATH");
    if (!path) return {};
    std::stringstream ss(path);
    std::string dir;
    while (std::getline(ss, dir, ':')) {
        if (dir.empty()) continue;
        const fs::path p = fs::path(dir) / program;
        if (::access(p.c_str(), X_OK) == 0) return p.string();
    }
    return {};
}

// Encodes frame_*.png of `dir` into video.mp4 with ffmpeg. Returns "" or what went wrong.
std::string encodeVideo(const std::string& ffmpeg, const std::string& dir, double rate, std::string* out) {
    const std::string tmp = (fs::path(dir) / "video.mp4.tmp").string();
    const std::string dst = (fs::path(dir) / "video.mp4").string();
    const std::string pattern = (fs::path(dir) / "frame_*.png").string();
    char rateText[32];
    std::snprintf(rateText, sizeof rateText, "%.6g", rate);
    std::vector<std::string> args = {ffmpeg, "-nostdin", "-y", "-loglevel", "error", "-framerate", rateText,
                                     "-pattern_type", "glob", "-i", pattern, "-vf",
                                     "pad=ceil(iw/2)*2:ceil(ih/2)*2", "-c:v", "libx264", "-pix_fmt", "yuv420p",
                                     "-f", "mp4", tmp};
    std::vector<char*> argv;
    for (std::string& a : args) argv.push_back(a.data());
    argv.push_back(nullptr);
    pid_t pid = 0;
    if (posix_spawn(&pid, ffmpeg.c_str(), nullptr, nullptr, argv.data(), environ) != 0) return "cannot start ffmpeg";
    int status = 0;
    waitpid(pid, &status, 0);
    if (!WIFEXITED(status) || WEXITSTATUS(status) != 0) {
        std::remove(tmp.c_str());
        return "ffmpeg failed (status " + std::to_string(status) + ")";
    }
    std::error_code ec;
    fs::rename(tmp, dst, ec);
    if (ec) return "cannot rename " + tmp + ": " + ec.message();
    *out = dst;
    return {};
}

// What in the world's reported state is not finite ("" when all is): each body's pose, velocities,
// volume and mass, and the world's totals, the values stats.jsonl reports.
std::string nonFiniteState(const World& world) {
    auto finite3 = [](const Vec3& v) { return std::isfinite(v.x) && std::isfinite(v.y) && std::isfinite(v.z); };
    for (const Body& b : world.bodies()) {
        const RigidBody& r = b.rigid;
        const char* what = !finite3(r.pose.translation) || !std::isfinite(r.pose.rotation.w) ||
                                   !std::isfinite(r.pose.rotation.x) || !std::isfinite(r.pose.rotation.y) ||
                                   !std::isfinite(r.pose.rotation.z)
                               ? "pose"
                           : !finite3(r.linearVelocity) || !finite3(r.angularVelocity) ? "velocity"
                           : !std::isfinite(b.mass.volume) || !std::isfinite(b.mass.mass) ? "volume or mass"
                           : !finite3(r.worldCom())                                        ? "centre of mass"
                                                                                           : nullptr;
        if (what) return "body " + std::to_string(b.id) + " ('" + b.name + "') has a non-finite " + what;
    }
    const WorldTotals t = world.totals();
    for (double v : {t.solidVolume, t.solidMass, t.acid, t.acidInFlight, t.acidConsumed, t.metalRemoved, t.heat,
                     t.dissolvedMass, t.dissolvedAcid})
        if (!std::isfinite(v)) return "the world's totals are not finite";
    const FluidPart& fp = world.fluid();
    if (fp.present && fp.enabled &&
        !(std::isfinite(fp.stats.liquidVolume) && std::isfinite(fp.stats.kineticEnergy) && std::isfinite(fp.stats.maxSpeed)))
        return "the liquid's volume, kinetic energy or speed is not finite";
    return {};
}

struct Counts {
    int images = 0, meshes = 0, vdbs = 0, probes = 0, checkpoints = 0;
};

}  // namespace

int runScene(const RunOptions& o) {
    // ---- The scene and the world: fully loaded and checked before any output is written.
    SceneDef scene;
    World world;
    int64_t startFrame = 0;
    double fps = o.fps;
    std::string scenePath;
    size_t shotCount = 0;  // shots to fire: the scene's and --replay's (none listed on resume)
    if (!o.replay.empty()) {
        std::error_code ec;
        if (!fs::is_regular_file(o.replay, ec) || ::access(o.replay.c_str(), R_OK) != 0) {
            const std::string kind = describePathKind(o.replay);
            if (!kind.empty() && kind != "a regular file")
                std::fprintf(stderr, "corrode run: --replay %s: is %s, not a replay file\n", o.replay.c_str(), kind.c_str());
            else
                std::fprintf(stderr, "corrode run: --replay %s: no such readable file\n", o.replay.c_str());
            return kExitBadInput;
        }
    }
    if (!o.resume.empty() && !o.replay.empty()) {
        std::fprintf(stderr, "corrode run: --replay cannot be combined with --resume: the checkpoint holds the run's "
                             "shots (fired, in flight and still to fire)\n");
        return kExitBadInput;
    }
    if (!o.resume.empty()) {
        CheckpointMeta meta;
        std::vector<Body> bodies;
        World::State state;
        if (std::string err = readCheckpoint(o.resume, &meta, &bodies, &state); !err.empty()) {
            std::fprintf(stderr, "corrode run: %s\n", err.c_str());
            return kExitBadInput;
        }
        SceneLoadOptions lo;
        lo.loadMeshes = false;  // the bodies come from the checkpoint
        const std::string label = "checkpoint " + o.resume + " (scene '" + meta.sceneName + "')";
        if (std::string err = parseSceneText(meta.sceneJson, label, fs::path(meta.scenePath).parent_path().string(),
                                             meta.sceneName, lo, &scene);
            !err.empty()) {
            std::fprintf(stderr, "corrode run: %s\n", err.c_str());
            return kExitBadInput;
        }
        scene.path = meta.scenePath;
        if (fps > 0.0 && fps != meta.fps) {
            std::fprintf(stderr, "corrode run: --fps %g differs from the checkpoint's %g; a resumed run keeps its fps\n",
                         fps, meta.fps);
            return kExitBadInput;
        }
        fps = meta.fps;
        applySceneSettings(scene, &world);
        std::string err = restoreCheckpoint(std::move(bodies), std::move(state), &world, [&](World* w) {
            return applySceneFluid(scene, w);
        });
        if (!err.empty()) {
            std::fprintf(stderr, "corrode run: %s: %s\n", o.resume.c_str(), err.c_str());
            return kExitBadInput;
        }
        startFrame = meta.frame;
        scenePath = meta.scenePath;
    } else {
        // The scene's shots and those of --replay, in time order. (A resumed run has them in its
        // checkpoint: World::State holds the replay and its position.)
        SceneBuildOptions build;
        if (!o.replay.empty()) {
            Replay file;
            if (std::string err = file.load(o.replay); !err.empty()) {
                std::fprintf(stderr, "corrode run: --replay: %s\n", err.c_str());
                return kExitBadInput;
            }
            build.extraShots = std::move(file.shots);
        }
        SceneLoadOptions lo;
        lo.overrides = o.overrides;
        lo.maxGridBytes = o.maxGridBytes;
        if (std::string err = loadNamedScene(o.scene, lo, build, &scene, &world); !err.empty()) {
            std::fprintf(stderr, "corrode run: %s\n", err.c_str());
            return kExitBadInput;
        }
        scenePath = scene.path;
        if (fps <= 0.0) fps = scene.fps;
        for (const AcidSourceDef& a : scene.acid) shotCount += a.kind == AcidSourceKind::Shot ? 1 : 0;
        shotCount += build.extraShots.size();
    }
    const int64_t frames = o.frames > 0 ? o.frames : scene.frames;
    if (frames <= startFrame) {
        std::fprintf(stderr, "corrode run: the checkpoint is at frame %lld; --frames %lld must be larger to run on\n",
                     static_cast<long long>(startFrame), static_cast<long long>(frames));
        return kExitBadInput;
    }
    if (stepsPerFrame(1.0 / fps, double(scene.timeStep)) > kMaxStepsPerFrame) {
        std::fprintf(stderr, "corrode run: --fps %g with the scene's time_step %g s needs more than %d steps a frame\n",
                     fps, double(scene.timeStep), kMaxStepsPerFrame);
        return kExitBadInput;
    }
    const FrameSteps stepping = frameSteps(scene, fps);
    const int steps = stepping.steps;
    const float dt = stepping.dt;

    // ---- The output folder.
    const fs::path out(o.outDir);
    std::error_code ec;
    fs::create_directories(out, ec);
    if (!ec && o.meshEvery > 0) fs::create_directories(out / "meshes", ec);
    if (!ec && o.vdbEvery > 0) fs::create_directories(out / "vdb", ec);
    if (!ec && o.checkpointEvery > 0) fs::create_directories(out / "checkpoints", ec);
    if (ec) {
        std::fprintf(stderr, "corrode run: cannot create output folder '%s': %s\n", o.outDir.c_str(), ec.message().c_str());
        return kExitBadInput;
    }
    auto internal = [](const std::string& msg) {
        std::fprintf(stderr, "corrode run: %s\n", msg.c_str());
        return kExitInternal;
    };
    if (std::string err = writeTextAtomically((out / "scene.json").string(), scene.resolvedJson + "\n"); !err.empty())
        return internal(err);
    const int64_t keep = o.resume.empty() ? -1 : startFrame;
    AppendLog stats;
    if (std::string err = stats.open((out / "stats.jsonl").string(), "", keep, statsLineFrame); !err.empty())
        return internal(err);
    std::vector<AppendLog> probeLogs(o.probes.size());
    for (size_t n = 0; n < o.probes.size(); ++n) {
        const std::string header = std::string("frame,time,sample,x,y,z,body,") + probeFieldName(o.probes[n].field) + "\n";
        const std::string path = (out / ("probe_" + std::to_string(n) + ".csv")).string();
        if (std::string err = probeLogs[n].open(path, header, keep, csvLineFrame); !err.empty()) return internal(err);
    }
    if (shotCount > 0)
        std::printf("corrode run: %zu acid shot%s to fire (scene%s)\n", shotCount, shotCount == 1 ? "" : "s",
                    o.replay.empty() ? "" : " and --replay");

    // ---- Rendering.
    EglContext gl;
    Framebuffer fbo;
    Renderer renderer;
    const bool rendering = o.renderEvery > 0;
    if (rendering) {
        if (std::string err = gl.create(); !err.empty()) return internal("headless OpenGL context failed: " + err);
        if (!fbo.create(o.width, o.height))
            return internal("cannot create a " + std::to_string(o.width) + "x" + std::to_string(o.height) + " framebuffer");
        if (std::string err = renderer.init(); !err.empty()) return internal("renderer: " + err);
    }
    const OrbitCamera camera =
        OrbitCamera::lookAt(world.camera.eye, world.camera.target, glm::radians(world.camera.fovDegrees));

    // ---- The frames.
    SignalGuard signals;
    CheckpointMeta meta;
    meta.fps = fps;
    meta.sceneName = scene.name;
    meta.scenePath = scenePath;
    meta.sceneJson = scene.resolvedJson;
    std::string lastCheckpoint;
    auto checkpoint = [&](int64_t f) -> std::string {
        meta.frame = f + 1;
        const std::string path = (out / "checkpoints" / frameName("frame_", f, ".ckpt")).string();
        if (std::string err = writeCheckpoint(path, meta, world); !err.empty()) return err;
        lastCheckpoint = path;
        return {};
    };
    Counts counts;
    std::vector<ProbeSample> samples;
    const bool tty = isatty(fileno(stderr));
    const auto start = std::chrono::steady_clock::now();
    int lastDecile = -1;
    int64_t f = startFrame;
    bool checkpointedLast = false;
    for (; f < frames; ++f) {
        FrameRecord rec;
        rec.frame = f;
        for (int s = 0; s < steps; ++s) {
            world.step(dt);
            rec.add(world);
        }
        // Test hook (tests/app/hostile_run_test.sh): CORRODE_TEST_POISON_FRAME=N makes the first
        // body's mass NaN after frame N's steps, standing in for any state gone non-finite.
        if (const char* poison = std::getenv("CORRODE_TEST_POISON_FRAME");
            poison && std::atoll(poison) == f && !world.bodies().empty())
            world.bodies()[0].mass.mass = std::numeric_limits<double>::quiet_NaN();
        // A non-finite state ends the run (issue 28): nothing after it would mean anything, and
        // stats.jsonl would hold nulls. The frame's line is not written.
        if (const std::string bad = nonFiniteState(world); !bad.empty())
            return internal("frame " + std::to_string(f) + " (t = " + std::to_string(world.time()) + " s): " + bad +
                            "; the simulation went non-finite, so the run stops (the files in " + o.outDir +
                            " hold the frames before)");
        if (std::string err = stats.append(frameStatsLine(world, rec) + "\n"); !err.empty()) return internal(err);
        if (rendering && f % o.renderEvery == 0) {
            fbo.bind();
            renderer.render(world, camera, o.width, o.height);
            const std::string path = (out / frameName("frame_", f, ".png")).string();
            if (std::string err = writePng(path, readPixels(o.width, o.height)); !err.empty()) return internal(err);
            ++counts.images;
        }
        if (o.meshEvery > 0 && f % o.meshEvery == 0) {
            const char* ext = o.meshFormat == MeshFormat::Ply ? ".ply" : ".obj";
            for (const Body& b : world.bodies()) {
                const std::string name = frameName("frame_", f, ("_" + safeFileName(b.name) + ext).c_str());
                if (std::string err = writeBodyMesh(b, o.meshFormat, (out / "meshes" / name).string()); !err.empty())
                    return internal(err);
                ++counts.meshes;
            }
            if (world.fluid().enabled) {
                const std::string name = frameName("frame_", f, (std::string("_liquid") + ext).c_str());
                if (std::string err = writeLiquidMesh(world, o.meshFormat, (out / "meshes" / name).string()); !err.empty())
                    return internal(err);
                ++counts.meshes;
            }
        }
        if (o.vdbEvery > 0 && f % o.vdbEvery == 0) {
            if (std::string err = writeWorldVdb(world, (out / "vdb" / frameName("frame_", f, ".vdb")).string()); !err.empty())
                return internal(err);
            ++counts.vdbs;
        }
        if (!o.probes.empty() && f % o.probeEvery == 0) {
            for (size_t n = 0; n < o.probes.size(); ++n) {
                sampleProbe(o.probes[n], world, &samples);
                std::string rows;
                char buf[256];
                for (size_t i = 0; i < samples.size(); ++i) {
                    const ProbeSample& s = samples[i];
                    std::snprintf(buf, sizeof buf, "%lld,%.9g,%zu,%.9g,%.9g,%.9g,%d,%.9g\n", static_cast<long long>(f),
                                  world.time(), i, double(s.position.x), double(s.position.y), double(s.position.z),
                                  s.body, double(s.value));
                    rows += buf;
                }
                if (std::string err = probeLogs[n].append(rows); !err.empty()) return internal(err);
            }
            ++counts.probes;
        }
        checkpointedLast = false;
        if (o.checkpointEvery > 0 && (f + 1) % o.checkpointEvery == 0) {
            if (std::string err = checkpoint(f); !err.empty()) return internal(err);
            ++counts.checkpoints;
            checkpointedLast = true;
        }
        if (o.progress) {
            const int64_t done = f + 1 - startFrame, total = frames - startFrame;
            const double elapsed = std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
            const double rate = double(done) / std::max(elapsed, 1e-9);
            const double eta = double(total - done) / rate;
            const int decile = int(done * 10 / total);
            if (tty) {
                const int bar = int(done * 30 / total);
                std::fprintf(stderr, "\r[%-30s] %lld/%lld  %.1f frames/s  ETA %.0fs", std::string(size_t(bar), '#').c_str(),
                             static_cast<long long>(f + 1), static_cast<long long>(frames), rate, eta);
                if (f + 1 == frames) std::fprintf(stderr, "\n");
            } else if (decile != lastDecile) {
                std::fprintf(stderr, "corrode: %d%% (%lld/%lld frames, %.1f frames/s, ETA %.0fs)\n", decile * 10,
                             static_cast<long long>(f + 1), static_cast<long long>(frames), rate, eta);
            }
            lastDecile = decile;
        }
        if (gStopSignal != 0) break;
    }
    stats.close();
    for (AppendLog& l : probeLogs) l.close();

    const std::string where = fs::absolute(out).lexically_normal().string();
    if (gStopSignal != 0 && f < frames) {
        const int sig = gStopSignal;
        if (tty && o.progress) std::fprintf(stderr, "\n");
        if (o.checkpointEvery > 0 && !checkpointedLast) {
            if (std::string err = checkpoint(f); !err.empty()) return internal(err);
        }
        std::fprintf(stderr, "corrode run: interrupted by %s after frame %lld of %lld; the files in %s are complete\n",
                     sig == SIGINT ? "SIGINT" : "SIGTERM", static_cast<long long>(f), static_cast<long long>(frames),
                     where.c_str());
        if (!lastCheckpoint.empty())
            std::fprintf(stderr, "corrode run: resume with: corrode run --resume %s --frames %lld --out %s\n",
                         lastCheckpoint.c_str(), static_cast<long long>(frames), o.outDir.c_str());
        return sig == SIGINT ? 130 : 143;
    }

    std::string video;
    if (rendering && o.video && counts.images > 0) {
        const std::string ffmpeg = findOnPath("ffmpeg");
        if (ffmpeg.empty()) {
            std::printf("corrode run: ffmpeg is not on PATH, so no video.mp4 (the PNG frames are there)\n");
        } else if (std::string err = encodeVideo(ffmpeg, o.outDir, fps / o.renderEvery, &video); !err.empty()) {
            std::printf("corrode run: no video.mp4: %s\n", err.c_str());
        }
    }
    const int64_t ran = frames - startFrame;
    std::printf("corrode: wrote %lld frame%s of scene '%s' to %s\n", static_cast<long long>(ran), ran == 1 ? "" : "s",
                scene.name.c_str(), where.c_str());
    std::printf("corrode: stats.jsonl, %d image%s%s, %d mesh file%s, %d VDB file%s, %zu probe%s, %d checkpoint%s\n",
                counts.images, counts.images == 1 ? "" : "s", video.empty() ? "" : " + video.mp4", counts.meshes,
                counts.meshes == 1 ? "" : "s", counts.vdbs, counts.vdbs == 1 ? "" : "s", o.probes.size(),
                o.probes.size() == 1 ? "" : "s", counts.checkpoints, counts.checkpoints == 1 ? "" : "s");
    return kExitOk;
}

}  // namespace corrode
