#pragma once
// Importing a closed triangle mesh from a Wavefront OBJ file into a solid's level set.
//
// Reading (loadObj): `v x y z [w]` and `f` lines; polygons are fan-triangulated; face corners
// may be `i`, `i/t`, `i//n` or `i/t/n` (only the position index is used), and negative indices
// count back from the last vertex read so far. Other statements (vt, vn, o, g, s, usemtl, l, ...)
// are ignored; unknown keywords are errors. Vertices with bit-identical positions are welded, so
// exporters that split vertices per face still give a closed mesh; triangles that collapse onto
// repeated vertices are dropped (counted). The mesh must be a closed, edge-manifold surface:
// every edge shared by exactly two triangles. Orientation is not needed (the sign test below is
// orientation-free) but inconsistently oriented edges are counted.
//
// Errors are returned, never thrown, and every message names the file: missing or unreadable
// file, malformed line (with its line number), index out of range (with its line number), an
// open mesh (with its number of boundary edges), a non-manifold mesh (with its number of edges
// used by more than two triangles), no triangles.
//
// Distance (meshToLevelSet): the exact unsigned distance to the nearest triangle for every cell
// within the band, by narrow-band scan conversion: each triangle visits the cells of its
// bounding sphere grown by the band (z slabs in parallel, each slab taking the triangles that
// reach it), skipping cells whose current distance already beats the sphere or the plane. Cost
// ~ triangles x (band cells)^3; measured single-threaded on the dev VM, per 64^3 grid: 4k
// triangles 0.1 s, 160k 0.75 s, 1M 3 s (a BVH nearest query per band cell measured slower for
// all but the finest meshes). The sign comes from ray-crossing parity
// along +x through each row of cell centres, with edge functions evaluated in one canonical
// order per mesh edge and a tie rule for points on edges or vertices, so a ray through a shared
// edge or vertex is counted exactly once. phi follows the LevelSet conventions (clamped to
// +-bandCells * h beyond the band). Units: the file's, taken as metres, in the body's local frame.

#include <cstdint>
#include <string>
#include <vector>

#include "core/math.h"
#include "grid/grid3.h"
#include "levelset/level_set.h"
#include "model/aabb.h"

namespace corrode {

struct ObjMesh {
    std::vector<Vec3> positions;             // welded vertices (m)
    std::vector<glm::uvec3> triangles;       // indices into positions
    Aabb bounds;                             // of the referenced vertices
};

struct ObjResult {
    bool ok = false;
    std::string error;                 // empty when ok; otherwise names the file and the problem
    int64_t fileVertices = 0;          // `v` lines read
    int64_t weldedVertices = 0;        // vertices after welding identical positions
    int64_t triangles = 0;             // triangles kept
    int64_t degenerateTriangles = 0;   // triangles dropped (a repeated vertex)
    int64_t misorientedEdges = 0;      // edges both of whose triangles run the same way
    int64_t oddCrossingRows = 0;       // meshToLevelSet: rows whose ray crossed an odd number of
                                       // times (0 for a closed mesh; such rows keep parity as is)
};

// Reads and checks an OBJ file. On failure *mesh is left empty.
ObjResult loadObj(const std::string& path, ObjMesh* mesh);

// Fills *out (reset to `shape`, band `bandCells`) with the signed distance to a closed mesh
// (as loadObj returns). Cells of the mesh outside the grid are simply not seen. Sets
// result->oddCrossingRows when result is not null.
void meshToLevelSet(const ObjMesh& mesh, const GridShape& shape, float bandCells, LevelSet* out,
                    ObjResult* result = nullptr);

// loadObj then meshToLevelSet. On failure *out is untouched.
ObjResult importObj(const std::string& path, const GridShape& shape, float bandCells,
                    LevelSet* out);

}  // namespace corrode
