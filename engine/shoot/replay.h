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

    // Returns an empty string on success, else a message naming the path (and line).
    std::string save(const std::string& path) const;
    std::string load(const std::string& path);
};

// Fires, in order, the shots whose time falls before `time` (s) and after the last one fired.
class ReplayPlayer {
public:
    explicit ReplayPlayer(const Replay* replay = nullptr) : mReplay(replay) {}
    void reset() { mNext = 0; }
    // Shots due by `time` (exclusive of those already returned).
    void due(double time, std::vector<Shot>* out);
    bool finished() const { return !mReplay || mNext >= mReplay->shots.size(); }

private:
    const Replay* mReplay = nullptr;
    size_t mNext = 0;
};

}  // namespace corrode
