#include "cli.h"

#include <CLI/CLI.hpp>

#include <algorithm>
#include <cerrno>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <sstream>
#include <vector>

namespace corrode {
namespace {

// A value outside what an option accepts. Thrown by the validators below, it is not a
// CLI::ValidationError, so CLI11 does not wrap it and the message reaches the user as written.
struct BadValue : CLI::ParseError {
    explicit BadValue(const std::string& msg) : CLI::ParseError("BadValue", msg, kExitBadInput) {}
};

std::string inQuotes(const std::string& v) { return "'" + v + "'"; }

// An integer in [lo, hi].
CLI::Validator intIn(const std::string& option, long lo, long hi) {
    CLI::Validator v(
        [=](std::string& s) -> std::string {
            char* end = nullptr;
            errno = 0;
            const long x = std::strtol(s.c_str(), &end, 10);
            if (s.empty() || *end != '\0' || errno != 0 || x < lo || x > hi)
                throw BadValue(option + " expects an integer in [" + std::to_string(lo) + ", " +
                               std::to_string(hi) + "], got " + inQuotes(s));
            return {};
        },
        "");
    return v;
}

// A finite number in [lo, hi].
CLI::Validator numberIn(const std::string& option, double lo, double hi) {
    return CLI::Validator(
        [=](std::string& s) -> std::string {
            char* end = nullptr;
            const double x = std::strtod(s.c_str(), &end);
            if (s.empty() || *end != '\0' || !std::isfinite(x) || x < lo || x > hi) {
                std::ostringstream os;
                os << option << " expects a number in [" << lo << ", " << hi << "], got " << inQuotes(s);
                throw BadValue(os.str());
            }
            return {};
        },
        "");
}

// "WxH" with both sides in [1, maxSide].
bool splitSize(const std::string& v, int maxSide, int* w, int* h) {
    const size_t x = v.find('x');
    if (x == std::string::npos) return false;
    const std::string sa = v.substr(0, x), sb = v.substr(x + 1);
    char* e1 = nullptr;
    char* e2 = nullptr;
    const long a = std::strtol(sa.c_str(), &e1, 10);
    const long b = std::strtol(sb.c_str(), &e2, 10);
    if (sa.empty() || sb.empty() || *e1 || *e2 || a < 1 || b < 1 || a > maxSide || b > maxSide) return false;
    *w = int(a);
    *h = int(b);
    return true;
}

CLI::Validator sizeUpTo(const std::string& option, int maxSide) {
    return CLI::Validator(
        [=](std::string& s) -> std::string {
            int w = 0, h = 0;
            if (!splitSize(s, maxSide, &w, &h))
                throw BadValue(option + " expects WIDTHxHEIGHT with sides in [1, " + std::to_string(maxSide) +
                               "], got " + inQuotes(s));
            return {};
        },
        "");
}

// The help as the subcommands have always printed it:
//   usage: corrode run [options]
//   <summary>
//
//   options:
//     --name VALUE              help (default D)
class Help : public CLI::Formatter {
public:
    std::string make_help(const CLI::App* app, std::string name, CLI::AppFormatMode) const override {
        std::ostringstream os;
        os << "usage: " << name << " [options]\n" << app->get_description() << "\n\noptions:\n";
        std::vector<const CLI::Option*> opts = app->get_options();
        std::stable_partition(opts.begin(), opts.end(),
                              [&](const CLI::Option* o) { return o == app->get_help_ptr(); });
        for (const CLI::Option* o : opts) {
            const bool takesValue = o->get_type_size() != 0;
            std::string left = "  " + o->get_name() + (takesValue ? " " + o->get_type_name() : "");
            if (left.size() < 28) left.resize(28, ' ');
            else left += "  ";
            os << left << o->get_description();
            if (!o->get_default_str().empty()) os << " (default " << o->get_default_str() << ")";
            os << "\n";
        }
        return os.str();
    }
};

// A subcommand with the help flag and the formatter every subcommand shares.
CLI::App* subcommand(CLI::App* root, const std::string& name, const std::string& summary) {
    CLI::App* app = root->add_subcommand(name, summary);
    app->set_help_flag("--help", "print this help and exit");
    app->formatter(std::make_shared<Help>());
    app->allow_extras();  // reported by report() below, in our words
    return app;
}

// An option taking one value, with its value name (in the help), help and default (in the help).
template <typename T>
CLI::Option* option(CLI::App* app, const std::string& name, T* value, const std::string& valueName,
                    const std::string& help, const std::string& defaultValue = "") {
    CLI::Option* o = app->add_option("--" + name, *value, help);
    o->type_name(valueName);
    o->multi_option_policy(CLI::MultiOptionPolicy::TakeLast);  // given twice: the last one
    if (!defaultValue.empty()) o->default_str(defaultValue);
    return o;
}

// A repeatable option: each occurrence adds one value.
CLI::Option* repeated(CLI::App* app, const std::string& name, std::vector<std::string>* values,
                      const std::string& valueName, const std::string& help) {
    CLI::Option* o = app->add_option("--" + name, *values, help);
    o->type_name(valueName);
    o->expected(1);
    o->allow_extra_args(false);
    o->multi_option_policy(CLI::MultiOptionPolicy::TakeAll);
    return o;
}

int badInput(const std::string& msg) {
    std::fprintf(stderr, "%s\n", msg.c_str());
    return kExitBadInput;
}

// Arguments CLI11 left over: an unknown option or a stray argument.
int reportExtras(const CLI::App* app, const std::string& command) {
    const std::vector<std::string> rest = app->remaining();
    if (rest.empty()) return -1;
    std::string a = rest.front();
    if (a.rfind("--", 0) == 0) {
        const size_t eq = a.find('=');
        if (eq != std::string::npos) a = a.substr(0, eq);
        return badInput(command + ": unknown option '" + a + "' (see '" + command + " --help')");
    }
    return badInput(command + ": unexpected argument '" + a + "' (see '" + command + " --help')");
}

const char* const kTopUsage =
    "usage: corrode [SUBCOMMAND] [options]\n"
    "Animates acid corrosion, erosion and sedimentation of solids (Wojtan et al. 2007).\n\n"
    "subcommands:\n"
    "  play    the interactive demo (default); without a display, renders PNG frames\n"
    "  run     run a scene headlessly and write frames, meshes and statistics\n"
    "  list    list the bundled scenes\n\n"
    "'corrode SUBCOMMAND --help' describes each one.\n";

}  // namespace

int parseCommandLine(int argc, const char* const* argv, CommandLine* out) {
    // argv without the program; no subcommand, or options first, is `play`.
    std::vector<std::string> args(argv + std::min(argc, 1), argv + argc);
    if (args.empty() || (args[0].rfind("--", 0) == 0 && args[0] != "--help")) args.insert(args.begin(), "play");
    if (args[0] == "--help" || args[0] == "-h" || args[0] == "help") {
        std::printf("%s", kTopUsage);
        return kExitOk;
    }
    const std::string sub = args[0];
    if (sub != "play" && sub != "run" && sub != "list")
        return badInput("corrode: unknown subcommand '" + sub + "' (see 'corrode --help')");

    CLI::App root("", "corrode");
    root.set_help_flag();
    root.require_subcommand(1, 1);

    // corrode play
    PlayArgs& pl = out->play;
    std::string playSize = "1280x720";
    CLI::App* play = subcommand(&root, "play",
                                "The interactive demo. Without a display, renders the scene headlessly to PNG frames.");
    option(play, "scene", &pl.scene, "NAME", "scene to load; 'corrode list' shows them", kDefaultSceneName);
    option(play, "size", &playSize, "WxH", "window size in pixels", "1280x720")->check(sizeUpTo("--size", 8192));
    option(play, "frames", &pl.frames, "N", "quit after N frames (0: run until closed)", "0")
        ->check(intIn("--frames", 0, 100000000));
    option(play, "screenshot", &pl.screenshot, "FILE", "with --frames: save the last frame to FILE (PNG)");
    option(play, "out", &pl.outDir, "DIR", "headless fallback: folder for the PNG frames", "corrode-frames");
    option(play, "threads", &out->threads, "T", "simulation threads", "2")->check(intIn("--threads", 1, 64));
    play->add_flag("--headless", pl.headless, "render PNG frames even when a display is available")
        ->disable_flag_override();
    play->add_flag("--sandbox", pl.sandbox, "window: the scene's scripted shots are off (the Scene panel toggles it)")
        ->disable_flag_override();
    play->add_flag("--log-shots", pl.logShots, "window: print each shot's aim point and where its ball lands (for tests)")
        ->disable_flag_override();

    // corrode run
    RunOptions& o = out->run;
    std::string runSize = "960x540", meshFormat = "ply";
    double gib = 4;
    CLI::App* run = subcommand(
        &root, "run",
        "Run a scene headlessly (no window, no X server) and write its statistics, images, meshes, VDB\n"
        "volumes, probes and checkpoints into one folder (see README 'corrode run').");
    std::vector<std::string> probes;
    CLI::Option* sceneOpt = option(run, "scene", &o.scene, "NAME|FILE",
                                   "bundled scene name ('corrode list') or a scene .json file", kDefaultSceneName);
    option(run, "frames", &o.frames, "N", "frames to simulate (default: the scene's \"frames\")")
        ->check(intIn("--frames", 1, 10000000));
    option(run, "fps", &o.fps, "F", "frames per simulated second (default: the scene's \"fps\")")
        ->check(numberIn("--fps", 0.01, 10000.0));
    option(run, "out", &o.outDir, "DIR", "output folder", "corrode-out");
    CLI::Option* setOpt = repeated(run, "set", &o.overrides, "KEY.PATH=VALUE",
                                   "override a scene value, e.g. solids[0].resolution=32 (repeatable)");
    option(run, "render-every", &o.renderEvery, "K",
           "write a PNG every K frames (and video.mp4 with ffmpeg), 0 for none", "1")
        ->check(intIn("--render-every", 0, 10000000));
    option(run, "size", &runSize, "WxH", "image size in pixels", "960x540")->check(sizeUpTo("--size", 8192));
    option(run, "mesh-every", &o.meshEvery, "K", "write each body's world-space mesh every K frames, 0 for none", "0")
        ->check(intIn("--mesh-every", 0, 10000000));
    option(run, "mesh-format", &meshFormat, "ply|obj", "mesh file format", "ply");
    option(run, "vdb-every", &o.vdbEvery, "K",
           "write phi_<body> and density_<body> to a .vdb every K frames, 0 for none", "0")
        ->check(intIn("--vdb-every", 0, 10000000));
    repeated(run, "probe", &probes, "FIELD:x0,y0,z0:x1,y1,z1:N",
             "sample phi or density at N points along a world line into probe_<n>.csv (repeatable)");
    option(run, "probe-every", &o.probeEvery, "K", "sample the probes every K frames", "1")
        ->check(intIn("--probe-every", 1, 10000000));
    option(run, "checkpoint-every", &o.checkpointEvery, "K", "write a checkpoint every K frames, 0 for none", "0")
        ->check(intIn("--checkpoint-every", 0, 10000000));
    option(run, "resume", &o.resume, "FILE", "continue from a checkpoint (its scene and fps; --frames is the total)");
    option(run, "replay", &o.replay, "FILE",
           "acid shots to fire from a replay file (the app records them), with the scene's own");
    option(run, "threads", &out->threads, "T", "simulation threads (results do not depend on it)", "2")
        ->check(intIn("--threads", 1, 64));
    option(run, "max-grid-memory", &gib, "GiB", "refuse scenes whose grids need more memory", "4")
        ->check(numberIn("--max-grid-memory", 0.001, 1024.0));
    bool noProgress = false, noVideo = false;
    run->add_flag("--no-progress", noProgress, "no progress bar or progress lines on stderr")->disable_flag_override();
    run->add_flag("--no-video", noVideo, "do not encode video.mp4 even when ffmpeg is on PATH")->disable_flag_override();

    // corrode list
    CLI::App* list = subcommand(&root, "list",
                                "List the bundled scenes (" + sceneDirectory() + ") with a one-line description.");

    const std::string command = "corrode " + sub;
    CLI::App* chosen = sub == "play" ? play : sub == "run" ? run : list;
    std::vector<std::string> reversed(args.rbegin(), args.rend());  // CLI11 takes them last first
    try {
        root.parse(reversed);
    } catch (const CLI::CallForHelp&) {
        std::printf("%s", chosen->help("corrode").c_str());
        return kExitOk;
    } catch (const BadValue& e) {
        return badInput(command + ": " + e.what());
    } catch (const CLI::ArgumentMismatch& e) {
        // "--scene: 1 required NAME|FILE missing": an option at the end without its value; or a
        // flag given a value.
        const std::string what = e.what(), name = what.substr(0, what.find(':'));
        if (what.find("flag override") != std::string::npos)
            return badInput(command + ": flag '--" + what.substr(0, what.find(' ')) + "' takes no value");
        const CLI::Option* opt = chosen->get_option_no_throw(name);
        if (opt) return badInput(command + ": option '" + name + "' needs a value " + opt->get_type_name());
        return badInput(command + ": " + what);
    } catch (const CLI::ParseError& e) {
        return badInput(command + ": " + e.what() + " (see '" + command + " --help')");
    }
    if (int rc = reportExtras(chosen, command); rc >= 0) return rc;

    if (chosen == play) {
        out->command = Subcommand::Play;
        splitSize(playSize, 8192, &pl.width, &pl.height);
    } else if (chosen == run) {
        out->command = Subcommand::Run;
        splitSize(runSize, 8192, &o.width, &o.height);
        o.maxGridBytes = int64_t(gib * double(int64_t(1) << 30));
        if (meshFormat == "ply") o.meshFormat = MeshFormat::Ply;
        else if (meshFormat == "obj") o.meshFormat = MeshFormat::Obj;
        else return badInput(command + ": --mesh-format expects ply or obj, got '" + meshFormat + "'");
        for (const std::string& text : probes) {
            ProbeSpec spec;
            if (std::string err = parseProbe(text, &spec); !err.empty()) return badInput(command + ": " + err);
            o.probes.push_back(spec);
        }
        if (!o.resume.empty() && (sceneOpt->count() > 0 || setOpt->count() > 0))
            return badInput(command + ": --resume takes the scene from the checkpoint; drop --scene and --set");
        o.progress = !noProgress;
        o.video = !noVideo;
    } else {
        out->command = Subcommand::List;
    }
    return -1;
}

}  // namespace corrode
