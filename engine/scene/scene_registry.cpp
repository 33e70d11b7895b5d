#include "scene/scene_registry.h"

#include <algorithm>
#include <cstdlib>
#include <filesystem>

#include "scene/scene_json.h"
#include "core/file_check.h"

namespace corrode {
namespace fs = std::filesystem;

std::string sceneDirectory() {
    if (const char* env = std::getenv("CORRODE_SCENE_DIR"); env && *env) return env;
    return (fs::path(CORRODE_ASSET_DIR) / "scenes").string();
}

std::vector<SceneInfo> listScenes() {
    std::vector<SceneInfo> out;
    std::error_code ec;
    for (fs::directory_iterator it(sceneDirectory(), ec), end; !ec && it != end; it.increment(ec)) {
        if (!it->is_regular_file(ec) || it->path().extension() != ".json") continue;
        SceneInfo info;
        info.name = it->path().stem().string();
        info.path = it->path().string();
        std::string err;
        if (!readSceneDescription(info.path, &info.description, &err)) info.description = "(unreadable: " + err + ")";
        out.push_back(std::move(info));
    }
    std::sort(out.begin(), out.end(), [](const SceneInfo& a, const SceneInfo& b) {
        const bool da = a.name == kDefaultSceneName, db = b.name == kDefaultSceneName;
        return da != db ? da : a.name < b.name;
    });
    return out;
}

std::string resolveScene(const std::string& nameOrPath, std::string* path) {
    const bool looksLikePath = nameOrPath.find('/') != std::string::npos ||
                               (nameOrPath.size() > 5 && nameOrPath.compare(nameOrPath.size() - 5, 5, ".json") == 0);
    std::error_code ec;
    if (looksLikePath) {
        if (!fs::is_regular_file(nameOrPath, ec)) {
            const std::string kind = describePathKind(nameOrPath);  // issue 28: say what it is
            if (!kind.empty()) return nameOrPath + ": is " + kind + ", not a scene file";
            return "scene file '" + nameOrPath + "' does not exist";
        }
        *path = nameOrPath;
        return {};
    }
    for (const SceneInfo& s : listScenes())
        if (s.name == nameOrPath) {
            *path = s.path;
            return {};
        }
    std::string names;
    for (const SceneInfo& s : listScenes()) names += (names.empty() ? "" : ", ") + s.name;
    return "unknown scene '" + nameOrPath + "' (available: " + (names.empty() ? "none in " + sceneDirectory() : names) +
           "; or give the path of a .json file)";
}

}  // namespace corrode
