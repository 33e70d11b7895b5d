#pragma once
// Dear ImGui panels, one function per panel. They read and write AppState, the World's runtime
// values and the renderer's settings; configuration changes (scene) are requested, not applied.

#include "ui/app_state.h"

namespace corrode {

void drawScenePanel(AppState* app);
void drawParametersPanel(World* world, RenderSettings* render, AppState* app);
void drawStatsPanel(const World& world, AppState* app);
void drawControlsHint(double timeSinceStart, AppState* app);
// All of the above, laid out for a window of the given size.
void drawAllPanels(World* world, RenderSettings* render, AppState* app, double timeSinceStart);

// A "(?)" marker whose tooltip explains the previous item (unit and effect).
void helpMarker(const char* text);

}  // namespace corrode
