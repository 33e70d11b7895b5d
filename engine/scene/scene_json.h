#pragma once
// Scene files: JSON (docs/scene-format.md) -> SceneDef, validated completely before anything is
// built. Every error names the file, the JSON path of the offending value (for example
// `solids[2].material.B`), what was found and what was expected; unknown keys are errors (with
// the nearest known key suggested); out-of-range values are rejected with the range stated;
// the grids of all solids are estimated before allocation and rejected above a memory limit.
//
// Overrides (`corrode run --set key.path=value`) are applied to the JSON document first and go
// through the same validation as the file. Paths use the file's keys, `.` between keys and
// `[n]` for array elements: `solids[0].resolution=32`, `camera.eye=[1,2,3]`, `gravity[1]=-3.7`.
// The value is JSON when it parses as JSON (numbers, true/false, arrays, objects, quoted
// strings), `nan`/`inf` as numbers (so they are reported as such), and a bare string otherwise.
//
// nlohmann-json is used only inside scene_json.cpp; this header stays free of it.

#include <cstdint>
#include <string>
#include <vector>

#include "scene/scene_def.h"

namespace corrode {

// Bytes of grid memory per cell that a solid costs: phi, density and normal speed today (12),
// plus acid, temperature and gas (12) reserved for the chemistry; a solid with a tau_c map costs
// 4 more (gridBytesPerCell, body_fields.h). The largest solid is counted
// once more for the advection and redistancing scratch (kScratchBytesPerCell).
constexpr int64_t kGridBytesPerCell = 24;
// 8 bytes for that scratch and 3 measured beyond it (issue 28: a 512^3 sphere, estimated at
// 4.00 GiB with 8, peaked at 4.30 GiB, 34.4 bytes per cell, after one frame of `corrode run`).
constexpr int64_t kScratchBytesPerCell = 11;
// Default limit on the estimated grid memory of a scene: 4 GiB.
constexpr int64_t kDefaultMaxGridBytes = int64_t(4) << 30;

struct SceneLoadOptions {
    std::vector<std::string> overrides;        // "key.path=value", applied in order
    int64_t maxGridBytes = kDefaultMaxGridBytes;
    bool loadMeshes = true;  // read and check OBJ files (false: trust them; checkpoint resume)
};

// Reads, overrides and validates a scene file into *out. Returns an empty string on success;
// otherwise the message (and *out is left untouched). All failures are bad input (exit code 2).
std::string loadSceneFile(const std::string& path, const SceneLoadOptions& options, SceneDef* out);

// The same from text already in memory. `fileLabel` names the source in messages, `baseDir`
// resolves relative OBJ paths, `name` becomes SceneDef::name.
std::string parseSceneText(const std::string& text, const std::string& fileLabel,
                           const std::string& baseDir, const std::string& name,
                           const SceneLoadOptions& options, SceneDef* out);

// Only the one-line description of a scene file, for lists; on failure returns false and sets
// *error.
bool readSceneDescription(const std::string& path, std::string* description, std::string* error);

// Estimated bytes of grid memory for the solids of a scene (see kGridBytesPerCell).
int64_t estimateGridBytes(const SceneDef& scene);

// The Levenshtein distance, for "did you mean" suggestions (exposed for tests).
int editDistance(const std::string& a, const std::string& b);

}  // namespace corrode
