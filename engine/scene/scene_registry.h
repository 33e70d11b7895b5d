#pragma once
// The scene presets: every assets/scenes/*.json file is one, named by its file stem. The app's
// Scene panel, `corrode play`, `corrode run` and `corrode list`, the tests and the benchmarks all
// read the same files through this registry.

#include <string>
#include <vector>

namespace corrode {

// The scene the app opens and `corrode run` runs without --scene.
constexpr const char* kDefaultSceneName = "corner";

struct SceneInfo {
    std::string name;         // file stem, what --scene takes
    std::string description;  // one line (from the file's "description"; a note if unreadable)
    std::string path;         // the file
};

// The folder of the bundled scenes: $CORRODE_SCENE_DIR when set, else <assets>/scenes.
std::string sceneDirectory();

// The scene files of sceneDirectory(), sorted by name, the default scene first. Reads every file
// (only its description); a broken file is listed with its error as description.
std::vector<SceneInfo> listScenes();

// A scene argument: a path to an existing file (anything with a '/' or ending in ".json"), or the
// name of a bundled scene. Returns an empty string and sets *path, or an error that lists the
// available names.
std::string resolveScene(const std::string& nameOrPath, std::string* path);

}  // namespace corrode
