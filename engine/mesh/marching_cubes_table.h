#pragma once
// Marching-cubes case table, generated at start-up from a face rule (no third-party table).
//
// Cube conventions (used by marching_cubes.cpp and its tests):
// - Corner c sits at offset (c & 1, (c >> 1) & 1, (c >> 2) & 1) from the cube's min sample.
//   Bit c of a case index is set when corner c is inside (phi < 0).
// - Edge e runs along axis a = e / 4 from its min corner; its offsets on the other two axes (in
//   increasing axis order) are (e & 1, (e >> 1) & 1). So edges 0-3 run along x, 4-7 along y,
//   8-11 along z.
// - Face f is the cube face normal to axis f / 2 on side f & 1 (0: min side, 1: max side).
//
// How the table is built, and why the mesh it makes is always a closed 2-manifold:
// 1. On every cube face, the crossed edges are paired into segments. A face with two crossings
//    has one segment. A face with four crossings (an ambiguous face: diagonal corners share a
//    sign) has two, chosen by the face's `connected` bit: connected = the two inside corners are
//    joined across the face (the segments cut off the outside corners), otherwise the segments
//    cut off the inside corners. At run time the bit comes from the asymptotic decider (Nielson
//    and Hamann 1991), which reads only the face's four values, so the two cubes sharing a face
//    always agree and the surface has no cracks.
// 2. Each segment is directed so that, seen from outside the cube, inside corners lie on its
//    right. Every crossed edge then starts exactly one segment and ends exactly one, so the
//    segments form disjoint closed loops on the cube's boundary.
// 3. Each loop is filled with a triangle fan wound in loop order, which makes triangles
//    counter-clockwise seen from outside the solid (normals toward phi > 0). A fan diagonal may
//    never join two vertices that lie on a common cube face: the neighbouring cube could pick
//    the same diagonal, and that edge would then carry four triangles. When no fan apex avoids
//    such a diagonal, the loop is filled around an extra vertex at its centroid instead.
// Every segment is then shared by exactly the two triangles of the two cubes on either side of
// its face (or by one cube at the grid border), every diagonal by two triangles of one fan, and
// the orientations agree, so the assembled mesh is closed, manifold and oriented for any input
// whose border samples are outside.
//
// Interior ambiguity (MC33 cases with tunnels) is not resolved: each loop becomes one disk.

#include <cstdint>
#include <vector>

namespace corrode::mc {

constexpr int kMaxTriangles = 12;  // at most 12 crossed edges, one triangle per loop vertex
constexpr int kMaxCentroids = 4;   // extra loop-centre vertices per case
constexpr int kCentroidSlot = 12;  // triangle slots >= 12 name centroid vertices

struct CaseEntry {
    uint8_t triangleCount = 0;
    uint8_t centroidCount = 0;
    uint16_t centroidEdges[kMaxCentroids] = {};  // bit e: edge e's vertex is on that loop
    uint8_t triangles[kMaxTriangles * 3] = {};   // slots: 0-11 edge vertices, 12+ centroids
};

struct CaseTable {
    // Bit f set: face f of this case is ambiguous (four crossings).
    uint8_t ambiguousFaces[256] = {};
    // entries[offset[c] + packed] is case c, where bit r of `packed` is the connected bit of the
    // r-th ambiguous face (in increasing face order).
    uint32_t offset[256] = {};
    std::vector<CaseEntry> entries;
};

// The table, built on first use (thread-safe static initialisation).
const CaseTable& caseTable();

// Builds one entry: case index (bit c = corner c inside) and, for each face f, bit f of
// `connectedFaces` = inside corners joined across face f (only read on ambiguous faces).
CaseEntry buildCaseEntry(int caseIndex, int connectedFaces);

// Corner at end 0 or 1 of edge e.
int edgeCorner(int e, int end);
// Corner k (0-3) of face f, counter-clockwise seen from outside the cube.
int faceCorner(int f, int k);
// The two faces that contain edge e.
void edgeFaces(int e, int* f0, int* f1);
// Edge joining corners c0 and c1 (which must differ in exactly one axis).
int edgeBetween(int c0, int c1);

}  // namespace corrode::mc
