#pragma once
// Headless runs: simulate a scene without a window and write its outputs (run.h). `corrode run`
// and the no-display fallback of `corrode play` use it.

#include <string>

#include "scene/scene_registry.h"

namespace corrode {

// What the no-display fallback of `corrode play` needs; runHeadless maps it onto RunOptions.
struct HeadlessOptions {
    std::string scene = kDefaultSceneName;
    int frames = 60;          // simulated frames
    double fps = 30.0;        // frames per simulated second; <= 0: the scene's
    int renderEvery = 1;      // write a PNG every K frames (0: none)
    int width = 960, height = 540;
    std::string outDir = "corrode-out";
    bool progress = true;     // progress lines on stderr
};

// Returns an exit code (kExitOk, kExitBadInput, kExitInternal) and prints its own messages.
int runHeadless(const HeadlessOptions& options);

}  // namespace corrode
