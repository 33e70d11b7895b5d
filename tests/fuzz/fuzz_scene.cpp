// libFuzzer harness: the scene parser (scene_json.h parseSceneText) with --set overrides. The
// input is split at the first NUL byte: before it, the scene text; after it, one override per
// line ("key.path=value"). Meshes are not loaded (loadMeshes false): the OBJ importer has its
// own harness. A parse must return a message or a scene, never crash, hang or run out of memory.
#include <cstddef>
#include <cstdint>
#include <string>

#include "scene/scene_json.h"

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
    const std::string input(reinterpret_cast<const char*>(data), size);
    const size_t nul = input.find('\0');
    corrode::SceneLoadOptions o;
    o.loadMeshes = false;
    o.maxGridBytes = int64_t(64) << 20;  // the estimate is checked; nothing is allocated anyway
    if (nul != std::string::npos) {
        size_t pos = nul + 1;
        while (pos < input.size() && o.overrides.size() < 8) {
            size_t end = input.find('\n', pos);
            if (end == std::string::npos) end = input.size();
            o.overrides.push_back(input.substr(pos, end - pos));
            pos = end + 1;
        }
    }
    corrode::SceneDef def;
    (void)corrode::parseSceneText(input.substr(0, nul), "fuzz.json", "/nonexistent", "fuzz", o, &def);
    return 0;
}
