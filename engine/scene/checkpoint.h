#pragma once
// Checkpoints: the full simulation state of a World in one binary file, so `corrode run --resume`
// continues a run and writes the same statistics as a run that was never interrupted.
//
// What is saved: the World clock (time, step count, next body id, dissolved mass) and, for every
// body in bodies() order, its id, name and colour, the level set (grid shape, band, phi, brick
// flags), the density grid, the chemical grids (acid, temperature, gas), the material and the
// chemistry ledger, the rigid state (pose, velocities, static flag,
// sleep state, friction, restitution, mass, local centre of mass, local inertia) and the measured
// MassProperties; plus the run's frame counter and fps and the scene (its resolved JSON, name and
// path), so a checkpoint is self-contained. Meshes and contact points are rebuilt on load
// (World::addBuiltBody re-meshes from phi, which gives the same mesh as the incremental mesher).
//
// Not saved (World has no public access to them): the rigid solver's warm-start impulses, acid
// balls in flight and shots pending or being replayed, and the ledger totals of bodies that split
// or dissolved. A run resumed while bodies touch therefore starts its first step cold and may
// differ in the last bits from an uninterrupted one; with "rigid": {"warm_starting": false}, or
// while nothing touches, no ball flies and nothing has split, resume is bitwise exact.
//
// Format (version 1), little-endian:
//   "CRDCKPT\x1a"  u32 version  u32 0x01020304 (byte-order tag)  u64 payload bytes  u64 FNV-1a
//   of the payload, then the payload, then "END!". Reading checks the magic, the version, the
//   byte order, every size against the bytes left, the checksum and the end tag, and names what
//   was being read when it fails. Files are written to "<path>.tmp" and renamed.

#include <cstdint>
#include <string>
#include <vector>

#include "world.h"

namespace corrode {

constexpr uint32_t kCheckpointVersion = 1;

struct CheckpointMeta {
    int64_t frame = 0;       // frames completed (the next frame to run)
    double fps = 30.0;       // frames per simulated second of the run
    std::string sceneName;
    std::string scenePath;   // the scene file it was loaded from (OBJ paths are relative to it)
    std::string sceneJson;   // the scene after --set overrides
};

// Returns an empty string on success, else a message naming the path.
std::string writeCheckpoint(const std::string& path, const CheckpointMeta& meta, const World& world);

// Reads and checks a checkpoint. On success fills *meta, *bodies (ready for addBuiltBody, in the
// saved order) and *clock; on failure returns the message and leaves them untouched.
std::string readCheckpoint(const std::string& path, CheckpointMeta* meta, std::vector<Body>* bodies,
                           World::Clock* clock);

// Adds the bodies (World::addBuiltBody, in order) and restores the clock. Apply the scene's
// settings (applySceneSettings) to *world first; *world must have no bodies.
void restoreCheckpoint(std::vector<Body> bodies, const World::Clock& clock, World* world);

}  // namespace corrode
