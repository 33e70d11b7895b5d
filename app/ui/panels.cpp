#include "ui/panels.h"

#include <imgui.h>

#include "scene/scene_registry.h"

namespace corrode {

void helpMarker(const char* text) {
    ImGui::SameLine();
    ImGui::TextDisabled("(?)");
    if (ImGui::IsItemHovered()) {
        ImGui::BeginTooltip();
        ImGui::PushTextWrapPos(ImGui::GetFontSize() * 30.0f);
        ImGui::TextUnformatted(text);
        ImGui::PopTextWrapPos();
        ImGui::EndTooltip();
    }
}

void drawScenePanel(AppState* app) {
    ImGui::SetNextWindowPos(ImVec2(10, 10), ImGuiCond_FirstUseEver);
    ImGui::SetNextWindowSize(ImVec2(300, 0), ImGuiCond_FirstUseEver);
    if (!ImGui::Begin("Scene")) {
        ImGui::End();
        return;
    }
    static const std::vector<SceneInfo> scenes = listScenes();  // assets/scenes/*.json, read once
    for (const SceneInfo& s : scenes) {
        if (ImGui::RadioButton(s.name.c_str(), app->sceneName == s.name)) app->requestedScene = s.name;
        if (ImGui::IsItemHovered()) ImGui::SetTooltip("%s", s.description.c_str());
    }
    ImGui::Separator();
    if (ImGui::Button(app->paused ? "Play (Space)" : "Pause (Space)")) app->paused = !app->paused;
    ImGui::SameLine();
    if (ImGui::Button("Step (N)")) app->stepOnce = true;
    ImGui::SameLine();
    if (ImGui::Button("Reset (R)")) app->resetRequested = true;
    if (!app->status.empty()) ImGui::TextWrapped("%s", app->status.c_str());
    ImGui::End();
}

void drawParametersPanel(World* world, RenderSettings* render, AppState* app) {
    ImGui::SetNextWindowPos(ImVec2(10, 190), ImGuiCond_FirstUseEver);
    ImGui::SetNextWindowSize(ImVec2(300, 0), ImGuiCond_FirstUseEver);
    if (!ImGui::Begin("Parameters")) {
        ImGui::End();
        return;
    }
    if (ImGui::CollapsingHeader("Time", ImGuiTreeNodeFlags_DefaultOpen)) {
        ImGui::SliderFloat("time scale", &app->timeScale, 0.01f, 10.0f, "%.2fx",
                           ImGuiSliderFlags_Logarithmic);
        helpMarker("Simulated seconds per real second (dimensionless). 1 = real time.");
        float hz = 1.0f / app->fixedDt;
        if (ImGui::SliderFloat("step rate", &hz, 10.0f, 240.0f, "%.0f Hz")) app->fixedDt = 1.0f / hz;
        helpMarker("Fixed simulation steps per simulated second (Hz). Higher is more accurate and slower.");
    }
    if (ImGui::CollapsingHeader("World", ImGuiTreeNodeFlags_DefaultOpen)) {
        ImGui::SliderFloat("gravity", &world->gravity.y, -20.0f, 0.0f, "%.2f m/s^2");
        helpMarker("Vertical gravitational acceleration (m/s^2). Earth: -9.81.");
    }
    if (ImGui::CollapsingHeader("Display", ImGuiTreeNodeFlags_DefaultOpen)) {
        ImGui::Checkbox("ground", &render->drawGround);
        helpMarker("Draw the ground plane.");
        ImGui::Checkbox("wireframe", &render->wireframe);
        helpMarker("Draw triangle edges instead of filled surfaces.");
        ImGui::SliderFloat3("light direction", &render->lightDir.x, -1.0f, 1.0f);
        helpMarker("Direction towards the key light (world axes, normalized when used).");
    }
    ImGui::End();
}

void drawStatsPanel(const World& world, AppState* app) {
    const ImVec2 size = ImGui::GetIO().DisplaySize;
    ImGui::SetNextWindowPos(ImVec2(size.x - 310, 10), ImGuiCond_FirstUseEver);
    ImGui::SetNextWindowSize(ImVec2(300, 0), ImGuiCond_FirstUseEver);
    if (!ImGui::Begin("Stats")) {
        ImGui::End();
        return;
    }
    ImGui::Text("frame    %6.2f ms (%4.0f fps)", app->lastFrameMs,
                app->lastFrameMs > 0 ? 1000.0 / app->lastFrameMs : 0.0);
    ImGui::PlotLines("##frame", app->frameMs.values.data(), app->frameMs.count, app->frameMs.head,
                     "frame time (ms)", 0.0f, 50.0f, ImVec2(0, 40));
    ImGui::Text("sim time %8.3f s   steps %lld", world.time(), (long long)world.stepCount());
    ImGui::Text("bodies   %zu   triangles %zu", world.bodies().size(), world.triangleCount());
    const StepProfile& p = world.profile();
    if (ImGui::BeginTable("stages", 2, ImGuiTableFlags_RowBg)) {
        auto row = [](const char* name, double ms) {
            ImGui::TableNextRow();
            ImGui::TableSetColumnIndex(0);
            ImGui::TextUnformatted(name);
            ImGui::TableSetColumnIndex(1);
            ImGui::Text("%7.3f ms", ms);
        };
        row("step total", p.total);
        row("chemistry", p.chemistry);
        row("advect", p.advect);
        row("reinit", p.reinit);
        row("re-mesh", p.mesh);
        row("measures", p.measures);
        row("pieces", p.pieces);
        row("rigid", p.rigid);
        ImGui::EndTable();
    }
    ImGui::End();
}

void drawControlsHint(double t, AppState* app) {
    if (!app->showHint || t > app->hintUntil) return;
    const ImVec2 size = ImGui::GetIO().DisplaySize;
    ImGui::SetNextWindowPos(ImVec2(size.x * 0.5f, size.y - 20), ImGuiCond_Always, ImVec2(0.5f, 1.0f));
    ImGui::SetNextWindowBgAlpha(0.6f);
    ImGui::Begin("##hint", nullptr,
                 ImGuiWindowFlags_NoDecoration | ImGuiWindowFlags_AlwaysAutoResize |
                     ImGuiWindowFlags_NoInputs | ImGuiWindowFlags_NoFocusOnAppearing |
                     ImGuiWindowFlags_NoNav);
    ImGui::TextUnformatted(
        "Left drag: orbit   Right drag: pan   Wheel: zoom   Space: pause   N: step   "
        "R: reset   F12: screenshot   Esc: quit");
    ImGui::End();
}

void drawAllPanels(World* world, RenderSettings* render, AppState* app, double t) {
    drawScenePanel(app);
    drawParametersPanel(world, render, app);
    drawStatsPanel(*world, app);
    drawControlsHint(t, app);
}

}  // namespace corrode
