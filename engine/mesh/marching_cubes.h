#pragma once
// Marching cubes of a level set's zero surface, re-meshed brick by brick (Wojtan et al. 2007,
// Sec. 6: "we use marching cubes to extract the surface of the solid level set at the end of
// each simulation step"; Lorensen and Cline 1987 for the method).
//
// Sampling: a marching cube joins 8 neighbouring cell centres, so the cube with min corner
// (i, j, k) spans samples (i..i+1, j..j+1, k..k+1); cubes have min corners in [0, n-2]^3.
// Corners with phi < 0 are inside. Mesh vertices lie on the edges between samples of opposite
// sign, at the linear zero crossing, and are shared by every cube using that edge.
//
// Output (TriMesh, in the grid's local frame, metres): triangles counter-clockwise seen from
// outside (normals toward phi > 0). The surface is a closed, oriented 2-manifold for any field
// whose border layer of samples is outside (phi >= 0), which LevelSet's padding convention
// guarantees; see marching_cubes_table.h for why. Vertex normals are the SDF gradient at the
// vertex: central-difference gradients at the edge's two samples (one-sided at the grid border),
// interpolated linearly along the edge to the crossing and normalised.
//
// Bricks: brick b (kBrickSize^3 cells, BrickMask numbering) owns the cubes whose min corner lies
// in b, and the mesh vertices on edges whose min sample lies in b. A brick's chunk depends on the
// samples of b widened by one cell on every side (the cubes reach one sample into the +x/+y/+z
// neighbours, the normals' central differences one more on each side). So when a brick's phi
// changes, the mesher rebuilds it and its 26 neighbours.
//
// Threads: each brick's chunk is built by one parallelFor task, and assembly concatenates chunks
// in brick order, so the mesh is bit-identical for every thread count.

#include <cstdint>
#include <vector>

#include "grid/bricks.h"
#include "grid/grid3.h"
#include "levelset/level_set.h"
#include "mesh/tri_mesh.h"

namespace corrode {

// Meshes the whole zero level set of `phi` into *mesh (replacing its contents). Same result as a
// fresh BrickMesher's update over all bricks.
void marchingCubes(const ScalarGrid& phi, TriMesh* mesh);

// Runtime settings, read on every update.
struct BrickMesherSettings {
    // update(LevelSet*) only: rebuild a brick as empty, without reading phi, when neither it nor
    // its +x/+y/+z neighbours (every brick whose samples its cubes read) is Active. Exact for a
    // healthy level set (checkLevelSet): every sign change has an end in the band (no "wrong
    // clamping") and band cells lie in Active bricks (no "stale Active flags"), so a crossed
    // edge always touches an Active brick. Builds without NDEBUG verify every skipped brick.
    bool skipInactiveBricks = true;
};

// Counts from the last BrickMesher update.
struct BrickMesherStats {
    int64_t remeshedBricks = 0;  // bricks whose chunk was rebuilt (those reading changed cells)
    int64_t skippedBricks = 0;   // of those, rebuilt as empty without reading phi (settings)
    int64_t surfaceBricks = 0;   // bricks whose chunk holds triangles
    int64_t vertices = 0;        // in the assembled mesh
    int64_t triangles = 0;
};

// Keeps one mesh chunk per brick and, on update, rebuilds only the chunks around changed bricks
// (in parallel, with parallelFor), then reassembles the whole mesh by concatenating chunks in
// brick order. Chunks are pure functions of phi (given a healthy level set when bricks are
// skipped by their Active flags), so the result is bit-identical to a full
// re-mesh and to any thread count. Steady-state updates do no heap allocation once the chunk
// buffers have grown.
class BrickMesher {
public:
    BrickMesher() = default;
    explicit BrickMesher(const BrickMesherSettings& settings) : mSettings(settings) {}

    // Re-meshes around the bricks flagged BrickMask::Dirty in levelSet->bricks, reassembles
    // mesh(), then clears every Dirty flag (the mesher is the flag's consumer; see level_set.h).
    // Reads levelSet->phi and the Active flags (see BrickMesherSettings). A new grid shape
    // re-meshes everything. After that, a Dirty brick re-meshes only the chunks that read one of
    // its cells that changed since this mesher last saw it and that matters to a mesh (its sign
    // flipped, or it is or neighbours an end of a crossed edge): the chunks a whole re-mesh would
    // change, bitwise the same mesh. The mesher keeps, for that, the cells of every brick it has
    // seen Dirty (2 KiB a brick); the first time a brick is Dirty it re-meshes its 3x3x3 block.
    void update(LevelSet* levelSet);
    // Re-meshes around the listed changed bricks (BrickMask indices); touches no flags and reads
    // every rebuilt brick's samples.
    void update(const ScalarGrid& phi, const std::vector<int64_t>& changedBricks);
    // Re-meshes every brick, reading all samples.
    void rebuildAll(const ScalarGrid& phi);
    // Maps now the record of the cells it meshed (one 512-cell slot per brick that changed since
    // the shape was new) for `bricks` bricks, so that a surface spreading over new bricks grows no
    // buffer in its frames. Nothing else changes.
    void reserveSeen(int64_t bricks);
    // Drops every chunk and the mesh; the next update re-meshes everything.
    void clear();

    const BrickMesherSettings& settings() const { return mSettings; }
    void setSettings(const BrickMesherSettings& settings) { mSettings = settings; }

    const TriMesh& mesh() const { return mMesh; }
    // The box of mesh().positions (computeBounds' result bit for bit: (0, 0, 0) twice for an empty
    // mesh), from the chunks' boxes, each found when its chunk was built: no pass over the mesh.
    void bounds(Vec3* lo, Vec3* hi) const;
    const BrickMesherStats& stats() const { return mStats; }
    int64_t remeshedBrickCount() const { return mStats.remeshedBricks; }

private:
    // One brick's share of the mesh. Arrays only grow; the counts say how much is in use.
    struct Chunk {
        std::vector<Vec3> positions;      // owned edge vertices, then centroid vertices
        Vec3 lo{0.0f}, hi{0.0f};          // the box of positions[0, vertexCount) (when not 0)
        std::vector<Vec3> normals;
        std::vector<uint32_t> refs;        // 3 per triangle: own vertex, or neighbour's layer slot
        std::vector<uint16_t> layerVertex; // layer slot -> vertex, for edges on the brick's
                                           // x/y/z = 0 sample layers that neighbours reference
        std::vector<uint32_t> crossRefs;   // positions in refs of the neighbour references
        uint32_t vertexCount = 0;
        uint32_t refCount = 0;
        uint32_t crossCount = 0;
    };
    // Returns true when the shape is new (every brick marked, no cells seen yet).
    bool prepare(const ScalarGrid& phi);
    // The cells seen are no longer known (a re-mesh outside update(LevelSet*)).
    void forgetSeen();
    // update(LevelSet*) after the first: marks, for each Dirty brick, the chunks that read one of
    // its cells that differs from what the mesher saw last (mSeen), and remembers the new values.
    void markChangedCells(const BrickMask& flags, const ScalarGrid& phi);
    // flags[b] |= flags of the bricks from `below` back to `above` ahead on each axis.
    void dilate(int below, int above, std::vector<uint8_t>* flags);
    // Rebuilds the marked bricks; `active`, when given, lets bricks away from Active ones skip.
    // Rebuilds the marked bricks (with `dilateMarks`, the 3x3x3 block around each marked one);
    // `active`, when given, lets bricks away from Active ones skip.
    void rebuildMarked(const ScalarGrid& phi, const BrickMask* active, bool dilateMarks = true);
    void emptyChunk(int64_t brick);
    void meshBrick(const ScalarGrid& phi, int64_t brick);
    void assemble();

    BrickMesherSettings mSettings;
    GridShape mShape;
    bool mValid = false;                // chunks match mShape
    BrickMask mBricks;                  // brick numbering for mShape
    std::vector<Chunk> mChunks;
    // Per brick: the chunk's vertex and reference counts, dense so assembly scans them quickly.
    struct Counts {
        uint32_t vertices = 0, refs = 0;
    };
    std::vector<Counts> mCounts;
    std::vector<int64_t> mNonEmpty;     // bricks with a non-empty chunk, increasing
    std::vector<uint8_t> mMarked;       // per brick: changed (then: rebuild) in this update
    // The cells of the bricks that were Dirty at an update(LevelSet*) since the shape was new, as
    // the mesher last saw them: kBrickSize^3 floats per slot (x fastest), mSeenSlot[b] its slot
    // or -1. A Dirty brick with a slot re-meshes only the chunks that read a cell that changed
    // (a chunk reads its own cells and, per axis, the last layer of the brick below and the
    // first two of the brick above); one without, its 3x3x3 block, as before.
    std::vector<int32_t> mSeenSlot;
    std::vector<float> mSeen;
    std::vector<int64_t> mDirtyList;    // Dirty bricks of this update, increasing
    std::vector<uint32_t> mReach;       // per entry of mDirtyList: bit (dx+1) + 3 (dy+1) + 9 (dz+1)
                                        // set when the chunk at that offset reads a changed cell
    std::vector<uint8_t> mTouchesActive;  // per brick: it or a +x/+y/+z neighbour is Active
    std::vector<uint8_t> mDilateTmp;
    std::vector<int64_t> mRebuild;      // marked bricks, increasing
    std::vector<uint8_t> mSkip;         // per entry of mRebuild: rebuild as empty, unread
    std::vector<int64_t> mVertexStart;  // per brick + 1: prefix sums over chunks
    std::vector<int64_t> mIndexStart;
    TriMesh mMesh;
    BrickMesherStats mStats;
};

}  // namespace corrode
