#include "shoot/replay.h"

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

std::string Replay::load(const std::string& path) {
    std::ifstream f(path);
    if (!f) return "cannot open replay " + path;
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
        const bool finite = std::isfinite(s.time) && std::isfinite(s.params.speed) &&
                            std::isfinite(s.params.radius) && std::isfinite(s.params.acid) &&
                            std::isfinite(glm::length(s.origin)) && std::isfinite(glm::length(s.direction));
        if (!finite || s.time < 0 || s.params.speed <= 0 || s.params.radius <= 0 ||
            s.params.acid < 0 || glm::length(s.direction) == 0.0f)
            return path + ":" + std::to_string(n) +
                   ": values out of range (time >= 0, speed > 0, radius > 0, acid >= 0, direction non-zero)";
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
