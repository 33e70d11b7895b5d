#pragma once
// `corrode run`: a scene simulated headlessly (paper section 7, the off-line mode), writing into
// one output folder:
//
//   stats.jsonl                 one JSON object per frame (io/stats_json.h); an append log: each
//                               line is written whole and flushed, so an interrupted run leaves
//                               whole lines only
//   scene.json                  the scene as run (after --set overrides)
//   frame_NNNNN.png             every --render-every frames, rendered through EGL with the
//                               scene's camera; video.mp4 from them when ffmpeg is on PATH
//   meshes/frame_NNNNN_<body>.ply|obj   every --mesh-every frames, world coordinates
//   vdb/frame_NNNNN.vdb         every --vdb-every frames: phi_<body>, density_<body>
//   probe_<n>.csv               the n-th --probe every --probe-every frames
//   checkpoints/frame_NNNNN.ckpt  every --checkpoint-every frames (scene/checkpoint.h)
//
// Frame f (0-based) is the state after f + 1 frames of 1/fps seconds, each split into
// ceil((1/fps) / time_step) equal World steps. Every file but the append logs is written to a
// temporary name and renamed. SIGINT / SIGTERM finish the current frame's files (and write a
// checkpoint when checkpoints are on), then exit with 130 / 143.

#include <cstdint>
#include <string>
#include <vector>

#include "io/mesh_export.h"
#include "scene/probe.h"
#include "scene/scene_json.h"
#include "scene/scene_registry.h"

namespace corrode {

struct RunOptions {
    std::string scene = kDefaultSceneName;  // name or path of a .json file
    std::vector<std::string> overrides;     // --set key.path=value
    int frames = -1;                        // -1: the scene's "frames"
    double fps = -1.0;                      // -1: the scene's "fps"
    std::string outDir = "corrode-out";
    int renderEvery = 1;                    // PNG every K frames; 0: none
    int width = 960, height = 540;
    int meshEvery = 0;                      // 0: none
    MeshFormat meshFormat = MeshFormat::Ply;
    int vdbEvery = 0;                       // 0: none
    std::vector<ProbeSpec> probes;
    int probeEvery = 1;
    int checkpointEvery = 0;                // 0: none
    std::string resume;                     // checkpoint file to continue from
    std::string replay;                     // a shot replay (shoot/replay.h) played with the scene's shots
    int64_t maxGridBytes = kDefaultMaxGridBytes;
    bool progress = true;
    bool video = true;                      // MP4 when ffmpeg is on PATH
};

// Runs it; returns the exit code (0 ok, 1 internal failure, 2 bad input, 130 / 143 when
// interrupted by SIGINT / SIGTERM) and prints its own messages.
int runScene(const RunOptions& options);

}  // namespace corrode
