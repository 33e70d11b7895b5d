#pragma once
// Shot replays: every shot the player fires is recorded (time, origin, direction, parameters)
// and can be saved, loaded and played back deterministically, in the app and the headless
// runner, at any grid resolution (shots are in world coordinates).
//
// File format (text, one shot per line after a header):
//   corrode-replay 1
//   <time s> <origin x y z m> <direction x y z> <speed m/s> <radius m> <acid mol>

#include <string>
#include <vector>

#include "shoot/projectiles.h"

namespace corrode {

struct Replay {
    std::vector<Shot> shots;  // in firing order (non-decreasing time)

    // Returns an empty string on success, else a message naming the path (and line). load reads
    // only a regular file of at most 64 MiB and checks each shot with validateShot.
    std::string save(const std::string& path) const;
    std::string load(const std::string& path);
};

// Empty when the shot is within the limits a scene's shots have (scene_json.cpp "shot": time in
// [0, 1e7] s, origin within 1e4 m, a non-zero direction, speed (0, 100] m/s, radius (0, 1] m,
// acid (0, 100] mol), all finite; otherwise what is wrong. Replay files and checkpoints check
// their shots with it (issue 28: a replay shot of 3e38 mol was accepted).
std::string validateShot(const Shot& shot);

// Fires, in order, the shots whose time falls before `time` (s) and after the last one fired.
// Holds only its position, so the owner of the Replay may move (a World is movable).
class ReplayPlayer {
public:
    void reset() { mNext = 0; }
    // Appends to *out the shots of `replay` due by `time` that were not returned before.
    void due(const Replay& replay, double time, std::vector<Shot>* out);
    bool finished(const Replay& replay) const { return mNext >= replay.shots.size(); }
    size_t next() const { return mNext; }
    // Continues from shot `next` (a restored checkpoint).
    void seek(size_t next) { mNext = next; }

private:
    size_t mNext = 0;
};

}  // namespace corrode
