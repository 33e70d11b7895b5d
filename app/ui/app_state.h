#pragma once
// What the app's panels show and change, apart from the World itself.

#include <array>
#include <string>
#include <vector>

#include "render/renderer.h"
#include "shoot/projectiles.h"
#include "world.h"

namespace corrode {

// Rolling history for the Stats plots.
struct History {
    static constexpr int kSize = 240;
    std::array<float, kSize> values{};
    int head = 0, count = 0;
    void push(float v) {
        values[size_t(head)] = v;
        head = (head + 1) % kSize;
        if (count < kSize) ++count;
    }
    float latest() const { return count ? values[size_t((head + kSize - 1) % kSize)] : 0.0f; }
};

// What the left mouse button does.
enum class Tool {
    AcidGun,  // fires acid balls (section 6)
    Hose,     // pours liquid where the cursor points (switches the fluid on)
    Tablet,   // drops a baking-soda tablet into the liquid where the cursor aims (T)
};

// The acid gun's presets (keys 1-3 and the Scene panel's buttons).
struct AcidPreset {
    const char* name;
    ShotParams shot;  // speed m/s, radius m, acid mol
    const char* what;
};
inline constexpr AcidPreset kAcidPresets[3] = {
    {"drip", {5.0f, 0.015f, 0.6f}, "small slow drops: a faint etch that spreads"},
    {"splash", {8.0f, 0.04f, 5.0f}, "the default: a pit you can see from the default camera"},
    {"strong", {12.0f, 0.06f, 25.0f}, "a big dose: a deep crater, glowing, that cuts thin parts loose"},
};

struct AppState {
    // Simulation control
    bool paused = false;
    bool stepOnce = false;
    bool resetRequested = false;
    float timeScale = 1.0f;        // simulated seconds per real second
    float fixedDt = 1.0f / 60.0f;  // s, one simulation step
    // Shooting
    ShotParams shot{8.0f, 0.04f, 5.0f};  // speed m/s, radius m, acid mol per ball: the "splash"
                                         // preset, whose pit shows from the default camera
    float fireRate = 10.0f;        // balls per second while the button is held
    double fireCooldown = 0.0;     // s until the next ball of a stream
    Tool tool = Tool::AcidGun;
    Vec3 lastAim{0.0f};            // world: where the last ball was aimed (the impact marker)
    bool lastAimValid = false;
    float hoseSpeed = 2.0f;        // m/s, speed of the water leaving the hose
    float hoseRadius = 0.04f;      // m, radius of the hose's jet
    bool hoseOn = false;           // the hose is pouring this frame
    Vec3 hosePoint{0.0f}, hoseDir{0.0f, -1.0f, 0.0f};  // world: nozzle and direction
    // The tablet tool: the scene's solid named "tablet" if it has one, else the tablet scene's
    // (assets/scenes/tablet.json); a click drops a copy at tabletPoint (world).
    BodyDef tabletDef;
    bool tabletValid = false;
    bool tabletRequested = false;
    Vec3 tabletPoint{0.0f};
    int tabletsDropped = 0;
    bool fluidToggleRequested = false;   // F key
    bool waveRequested = false;          // W key / Wave button: start or stop the paddles
    int fluidResolution = 0;       // cells along the fluid box's longest axis (configuration)
    bool fluidRebuildRequested = false;
    History liquidVolumeHistory;   // m^3
    History kineticHistory;        // J
    int64_t lastFluidPlottedStep = -1;
    History erodedHistory;         // kg
    History suspendedHistory;      // kg
    int64_t lastErosionPlottedStep = -1;
    bool showCriticalShear = false;  // the tau_c overlay (RenderSettings::showCriticalShear)
    // Scene (configuration: changing it rebuilds the world)
    std::string sceneName = "showcase";  // preset name (file stem), or the path of another file
    std::string requestedScene;    // set by the Scene panel; the app rebuilds the world
    int sceneResolution = 0;       // cells along the longest axis of the scene's first solid, as
                                   // the file says (0: no solid)
    int gridResolution = 0;        // cells, what the Grid control asks for; 0: the file's
    bool rebuildRequested = false; // gridResolution changed: rebuild the scene at it
    float scenePanelBottom = 0.0f; // px, where the Scene panel ends (the Parameters panel goes below)
    // Timing
    History frameMs;
    History volumeHistory;       // m^3, one sample per simulation step
    History acidHistory;         // mol
    int64_t lastPlottedStep = -1;
    double lastFrameMs = 0.0;
    // The simulation thread of `corrode play` (its World is stepped there; the panels see a
    // snapshot): the last step's profile and rigid statistics (null: the World's own), and how
    // fast simulated time advanced over the last second against what was asked.
    const StepProfile* simProfile = nullptr;
    const RigidStats* simRigid = nullptr;
    bool simThreaded = false;
    double simSpeed = 1.0;          // simulated s per real s, measured over about 1 s
    double simWanted = 1.0;         // what the time scale asked for (0 while paused)
    double simStepMs = 0.0;         // ms of wall-clock time of the last step
    bool fluidResetRequested = false;  // the Fluid panel's "reset water" (applied to the sim world)
    // Material sliders: once changed, kept across reset and rebuild (the scene file's values
    // otherwise come back with the rebuilt bodies).
    bool materialEdited = false;
    Material material;
    bool sandbox = false;           // the scene's scripted shots are off (the player alone)
    bool sandboxChanged = false;
    bool uiHidden = false;
    int acidPreset = 1;             // the gun's preset last picked (kAcidPresets; -1: sliders edited)          // U: the panels, the hint and the crosshair are hidden
    // Display
    bool showHint = true;
    double hintUntil = 8.0;         // seconds since start the controls hint stays up
    std::string status;             // last message (e.g. "saved screenshot ...")
};

}  // namespace corrode
