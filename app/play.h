#pragma once
// `corrode play`: the interactive demo in a GLFW window with Dear ImGui panels. With no display
// it falls back to rendering the scene headlessly to PNG frames.

#include <string>

#include "scene/scene_registry.h"

namespace corrode {

// `corrode play`'s command line (cli.h parses it).
struct PlayArgs {
    std::string scene = kDefaultSceneName;
    int width = 1280, height = 720;     // window size in pixels
    int frames = 0;                     // quit after this many frames; 0: run until closed
    std::string screenshot;             // with frames: the last frame saved here (PNG)
    std::string outDir = "corrode-frames";  // headless fallback: folder for the PNG frames
    bool headless = false;              // render PNG frames even when a display is available
    bool sandbox = false;               // window: the scene's scripted shots are off
    bool logShots = false;              // window: print each shot's aim point and landing (tests)
};

int playCommand(const PlayArgs& args);

}  // namespace corrode
