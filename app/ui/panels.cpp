#include "ui/panels.h"

#include <imgui.h>

#include <cfloat>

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
    if (ImGui::CollapsingHeader("Acid balls", ImGuiTreeNodeFlags_DefaultOpen)) {
        ImGui::SliderFloat("ball speed", &app->shot.speed, 1.0f, 40.0f, "%.1f m/s");
        helpMarker("Muzzle speed of an acid ball (m/s). Balls then fall under gravity.");
        ImGui::SliderFloat("ball radius", &app->shot.radius, 0.005f, 0.2f, "%.3f m", ImGuiSliderFlags_Logarithmic);
        helpMarker("Radius of an acid ball (m); the acid spreads over about this radius where it lands.");
        ImGui::SliderFloat("acid per ball", &app->shot.acid, 1e-3f, 50.0f, "%.3f mol", ImGuiSliderFlags_Logarithmic);
        helpMarker("Moles of HCl a ball carries (mol). Each mole of magnesium dissolved consumes two (eq 12).");
        ImGui::SliderFloat("rate of fire", &app->fireRate, 1.0f, 60.0f, "%.0f balls/s", ImGuiSliderFlags_Logarithmic);
        helpMarker("Balls per second while the left mouse button is held (1/s).");
    }
    if (ImGui::CollapsingHeader("Material (all solids)", ImGuiTreeNodeFlags_DefaultOpen) && !world->bodies().empty()) {
        // Edits the first body's material and applies it to every body (runtime values).
        Material m = world->bodies().front().material;
        bool changed = false;
        changed |= ImGui::SliderFloat("Arrhenius A", &m.arrheniusA, 1.0f, 1e7f, "%.3g 1/s", ImGuiSliderFlags_Logarithmic);
        helpMarker("Pre-exponential factor A of the rate constant k = A exp(-B/T) (eq 14), 1/s. Larger: faster reaction everywhere.");
        changed |= ImGui::SliderFloat("Arrhenius B", &m.arrheniusB, 10.0f, 2e4f, "%.0f K", ImGuiSliderFlags_Logarithmic);
        helpMarker("Activation temperature B = Ea/R (eq 14), K. Large B makes the rate depend strongly on temperature: with little heat diffusion the reaction runs away where heat gathers (pitting, figure 6).");
        changed |= ImGui::SliderFloat("heat capacity", &m.heatCapacity, 1e4f, 1e8f, "%.3g J/(m^3 K)", ImGuiSliderFlags_Logarithmic);
        helpMarker("Volumetric heat capacity of a cell, J/(m^3 K). Smaller: the reaction heats the surface more.");
        changed |= ImGui::SliderFloat("reaction heat", &m.reactionHeat, 0.0f, 5e6f, "%.3g J/mol", ImGuiSliderFlags_Logarithmic);
        helpMarker("Heat released per mole of metal dissolved (eq 17), J/mol. Mg + 2HCl releases about 4.6e5.");
        if (changed)
            for (Body& b : world->bodies()) b.material = m;
        ImGui::TextDisabled("density %.0f kg/m^3 (a configuration value: set in the scene)", m.density);
    }
    if (ImGui::CollapsingHeader("Acid and heat", ImGuiTreeNodeFlags_DefaultOpen)) {
        ChemistrySettings& c = world->settings.chemistry;
        ImGui::SliderFloat("acid diffusion", &c.acidDiffusion, 1e-7f, 1e-2f, "%.2e m^2/s", ImGuiSliderFlags_Logarithmic);
        helpMarker("Diffusion coefficient of [HCl] along the liquid film on the surface (eq 1), m^2/s. Larger: acid spreads before it reacts.");
        ImGui::SliderFloat("heat diffusion", &c.heatDiffusion, 1e-7f, 1e-2f, "%.2e m^2/s", ImGuiSliderFlags_Logarithmic);
        helpMarker("Thermal diffusivity in solid and liquid (eq 1), m^2/s. Small values keep heat where it is made (pitting).");
        ImGui::SliderFloat("heat loss", &c.heatLossRate, 1e-3f, 100.0f, "%.3g 1/s", ImGuiSliderFlags_Logarithmic);
        helpMarker("Rate at which temperature relaxes to ambient (Newton cooling), 1/s.");
        ImGui::SliderFloat("ambient temperature", &c.ambientTemperature, 250.0f, 400.0f, "%.1f K");
        helpMarker("Temperature of the surroundings, K. 293 K = 20 C.");
        render->ambientTemperature = c.ambientTemperature;
    }
    if (ImGui::CollapsingHeader("World", ImGuiTreeNodeFlags_DefaultOpen)) {
        ImGui::SliderFloat("gravity", &world->gravity.y, -20.0f, 0.0f, "%.2f m/s^2");
        helpMarker("Vertical gravitational acceleration (m/s^2). Earth: -9.81.");
        ImGui::SliderFloat("min piece volume", &world->settings.minPieceVolume, 1e-9f, 1e-3f, "%.2e m^3", ImGuiSliderFlags_Logarithmic);
        helpMarker("Pieces that break off smaller than this dissolve (m^3); their mass is kept in the ledger.");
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
    const WorldTotals t = world.totals();
    ImGui::Text("solid    %.4g m^3   %.4g kg", t.solidVolume, t.solidMass);
    ImGui::Text("acid     %.4g mol on solids, %.4g in flight", t.acid, t.acidInFlight);
    ImGui::Text("ledger   %.4g mol HCl used, %.4g kg metal, %.4g J", t.acidConsumed, t.metalRemoved, t.heat);
    if (world.stepCount() != app->lastPlottedStep) {
        app->volumeHistory.push(float(t.solidVolume));
        app->acidHistory.push(float(t.acid + t.acidInFlight));
        app->lastPlottedStep = world.stepCount();
    }
    ImGui::PlotLines("##volume", app->volumeHistory.values.data(), app->volumeHistory.count,
                     app->volumeHistory.head, "solid volume (m^3)", FLT_MAX, FLT_MAX, ImVec2(0, 40));
    ImGui::PlotLines("##acid", app->acidHistory.values.data(), app->acidHistory.count,
                     app->acidHistory.head, "acid in the world (mol)", 0.0f, FLT_MAX, ImVec2(0, 40));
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
        "Left click: shoot acid (hold: stream)   Right drag: orbit   Middle drag: pan   Wheel: zoom\n"
        "Space: pause   N: step   R: reset   F12: screenshot   Esc: quit");
    ImGui::End();
}

void drawAllPanels(World* world, RenderSettings* render, AppState* app, double t) {
    drawScenePanel(app);
    drawParametersPanel(world, render, app);
    drawStatsPanel(*world, app);
    drawControlsHint(t, app);
}

}  // namespace corrode
