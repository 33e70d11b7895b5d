#include "shoot/replay.h"

#include "core/file_check.h"

#include <cmath>
#include <cstdio>
#include <fstream>
#include <sstream>

namespace corrode {

std::string Replay::save(const std::string& path) const {
    const std::string tmp = path + ".tmp";
    {
        std::ofstream f(tmp);
        if (!f) return "cannot write replay " + path;
        f << "corrode-replay 1\n";
        char line[256];
        for (const Shot& s : shots) {
            std::snprintf(line, sizeof line, "%.17g %.9g %.9g %.9g %.9g %.9g %.9g %.9g %.9g %.9g\n",
                          s.time, s.origin.x, s.origin.y, s.origin.z, s.direction.x, s.direction.y,
                          s.direction.z, s.params.speed, s.params.radius, s.params.acid);
            f << line;
        }
        if (!f) return "cannot write replay " + path;
    }
    if (std::rename(tmp.c_str(), path.c_str()) != 0) return "cannot rename " + tmp + " to " + path;
    return {};
}

std::string validateShot(const Shot& s) {
    auto within = [](float v, float lim) { return std::isfinite(v) && std::abs(v) <= lim; };
    char buf[160];
    if (!(std::isfinite(s.time) && s.time >= 0.0 && s.time <= 1e7)) {
        std::snprintf(buf, sizeof buf, "time %g s is outside [0, 1e7]", s.time);
        return buf;
    }
    for (int a = 0; a < 3; ++a)
        if (!within(s.origin[a], 1e4f)) {
            std::snprintf(buf, sizeof buf, "origin %c = %g m is outside [-1e4, 1e4]", "xyz"[a], double(s.origin[a]));
            return buf;
        }
    const float len = glm::length(s.direction);
    if (!within(s.direction.x, 1e3f) || !within(s.direction.y, 1e3f) || !within(s.direction.z, 1e3f) ||
        !(len > 1e-6f))
        return "the direction is not a finite non-zero vector";
    if (!(s.params.speed > 0.0f && s.params.speed <= 100.0f)) {
        std::snprintf(buf, sizeof buf, "speed %g m/s is outside (0, 100]", double(s.params.speed));
        return buf;
    }
    if (!(s.params.radius > 0.0f && s.params.radius <= 1.0f)) {
        std::snprintf(buf, sizeof buf, "radius %g m is outside (0, 1]", double(s.params.radius));
        return buf;
    }
    if (!(s.params.acid > 0.0f && s.params.acid <= 100.0f)) {
        std::snprintf(buf, sizeof buf, "acid %g mol is outside (0, 100]", double(s.params.acid));
        return buf;
    }
    return {};
}

std::string Replay::load(const std::string& path) {
    std::string text, reason;
    if (!readRegularFile(path, int64_t(64) << 20, "a replay file", &text, &reason))
        return "cannot open replay " + path + ": " + reason;
    std::istringstream f(text);
    std::string header;
    std::getline(f, header);
    if (header != "corrode-replay 1")
        return path + ":1: not a Corrode replay (expected the header 'corrode-replay 1')";
    std::vector<Shot> loaded;
    std::string line;
    for (int n = 2; std::getline(f, line); ++n) {
        if (line.empty() || line[0] == '#') continue;
        std::istringstream is(line);
        Shot s;
        is >> s.time >> s.origin.x >> s.origin.y >> s.origin.z >> s.direction.x >> s.direction.y >>
            s.direction.z >> s.params.speed >> s.params.radius >> s.params.acid;
        std::string extra;
        if (!is || (is >> extra))
            return path + ":" + std::to_string(n) + ": expected 10 numbers (time, origin xyz, direction xyz, speed, radius, acid)";
        if (const std::string err = validateShot(s); !err.empty())
            return path + ":" + std::to_string(n) + ": values out of range: " + err +
                   " (time [0, 1e7] s, origin within 1e4 m, direction non-zero, speed (0, 100] m/s, radius (0, 1] m, "
                   "acid (0, 100] mol)";
        if (!loaded.empty() && s.time < loaded.back().time)
            return path + ":" + std::to_string(n) + ": shots must be in time order";
        loaded.push_back(s);
    }
    shots = std::move(loaded);
    return {};
}

void ReplayPlayer::due(const Replay& replay, double time, std::vector<Shot>* out) {
    while (mNext < replay.shots.size() && replay.shots[mNext].time < time)
        out->push_back(replay.shots[mNext++]);
}

}  // namespace corrode
