#include "mesh/marching_cubes.h"

#include <algorithm>
#include <cmath>
#include <cstring>

#include "core/parallel.h"
#include "grid/row_bits.h"
#include "mesh/marching_cubes_table.h"

namespace corrode {
namespace {

static_assert(kBrickSize == 8, "row masks and edge references assume 8^3 bricks");
constexpr int kB = kBrickSize;
constexpr int kSpan = kB + 1;                     // samples read per axis by one brick's cubes
constexpr int kLocalEdges = kB * kB * kB * 3;     // owned edges per brick: 3 per sample

constexpr int kLayerSlots = 3 * kB * kB * 3;      // edges on a brick's three min-side layers

// A triangle corner in a chunk is a reference: bits 29-31 hold the step from the chunk's brick
// to the brick owning the vertex (bit 0: +x, bit 1: +y, bit 2: +z; cubes reach one sample into
// those neighbours).
// - Step 0: bits 0-28 are the vertex's index in the chunk itself, resolved while meshing.
// - Otherwise the vertex lies on the owner's x = 0, y = 0 or z = 0 sample layer and bits 0-28
//   are its layer slot (layerSlot below), looked up in the owner's layer map at assembly. Slots
//   depend only on the edge, so a chunk stays valid when a neighbour alone is re-meshed and
//   renumbers its vertices.
constexpr int kOwnerShift = 29;
constexpr uint32_t kIndexMask = (1u << kOwnerShift) - 1u;

// Layer slot of the edge from owner-local sample (x, y, z) along `axis`, where at least one of
// x, y, z is 0: the x = 0 layer first, then y = 0, then z = 0.
inline int layerSlot(int x, int y, int z, int axis) {
    if (x == 0) return 3 * (y + kB * z) + axis;
    if (y == 0) return 3 * kB * kB + 3 * (x + kB * z) + axis;
    return 6 * kB * kB + 3 * (x + kB * y) + axis;
}

// Per cube edge: min-corner offset and axis (see marching_cubes_table.h numbering).
struct EdgeInfo {
    uint8_t dx, dy, dz, axis;
    uint16_t localDelta;  // local edge id offset from the cube's min sample, same brick
};
const EdgeInfo* edgeInfo() {
    static const auto table = [] {
        struct T {
            EdgeInfo e[12];
        } t;
        for (int e = 0; e < 12; ++e) {
            const int c = mc::edgeCorner(e, 0);
            const int dx = c & 1, dy = (c >> 1) & 1, dz = (c >> 2) & 1;
            t.e[e] = {uint8_t(dx), uint8_t(dy), uint8_t(dz), uint8_t(e / 4),
                      uint16_t(3 * (dx + kB * (dy + kB * dz)) + e / 4)};
        }
        return t;
    }();
    return table.e;
}

// Per cube edge and per `reach` (bit 0: the cube lies on its brick's x = 7 layer, bit 1: y = 7,
// bit 2: z = 7): the step to the brick owning the edge's vertex (bit 0: +x, 1: +y, 2: +z), 0 for
// the cube's own brick.
const uint8_t (*edgeOwner())[12] {
    static const auto table = [] {
        struct T {
            uint8_t o[8][12];
        } t;
        const EdgeInfo* edges = edgeInfo();
        for (int reach = 0; reach < 8; ++reach)
            for (int e = 0; e < 12; ++e) {
                const EdgeInfo& d = edges[e];
                t.o[reach][e] = uint8_t((reach & 1 & d.dx) | (((reach >> 1) & d.dy) << 1) |
                                        (((reach >> 2) & d.dz) << 2));
            }
        return t;
    }();
    return table.o;
}

// Bit i set when p[i] < 0, for i < count (count <= 9).
inline uint32_t insideBits(const float* p, int count) {
    if (count == kSpan) return insideBits8(p) | (uint32_t(p[8] < 0.0f) << 8);
    uint32_t bits = 0;
    for (int i = 0; i < count; ++i) bits |= uint32_t(p[i] < 0.0f) << i;
    return bits;
}

inline int lowestBit(uint32_t x) { return __builtin_ctz(x); }

// Read-only view of the field used by the meshing kernels.
struct Field {
    const float* d;
    Vec3i n;
    int64_t sy, sz;  // strides
    Vec3 origin;
    float h;

    explicit Field(const ScalarGrid& g)
        : d(g.data().data()),
          n(g.size()),
          sy(g.size().x),
          sz(int64_t(g.size().x) * g.size().y),
          origin(g.shape().origin),
          h(g.spacing()) {}

    int64_t index(int i, int j, int k) const { return i + sy * j + sz * k; }

    // Gradient in per-cell units: central differences, one-sided at the border (as gradientAt).
    Vec3 gradient(int i, int j, int k) const {
        const int64_t c = index(i, j, k);
        auto diff = [&](int x, int nx, int64_t stride) {
            if (x > 0 && x < nx - 1) return 0.5f * (d[c + stride] - d[c - stride]);
            const int64_t lo = x > 0 ? c - stride : c;
            const int64_t hi = x < nx - 1 ? c + stride : c;
            return hi == lo ? 0.0f : d[hi] - d[lo];
        };
        return Vec3(diff(i, n.x, 1), diff(j, n.y, sy), diff(k, n.z, sz));
    }

    // Same, for samples at least one cell from the border.
    Vec3 gradientInterior(int64_t c) const {
        return 0.5f * Vec3(d[c + 1] - d[c - 1], d[c + sy] - d[c - sy], d[c + sz] - d[c - sz]);
    }

    // Vertex on the edge from sample (i, j, k) along `axis`, whose ends have opposite signs.
    // Interior: every sample touched is at least one cell from the border.
    template <bool Interior = false>
    void edgeVertex(int i, int j, int k, int axis, Vec3* position, Vec3* normal) const {
        const int64_t stride = axis == 0 ? 1 : axis == 1 ? sy : sz;
        const int64_t a = index(i, j, k);
        const float va = d[a], vb = d[a + stride];
        const float t = va / (va - vb);  // linear zero crossing, in [0, 1]
        Vec3 g{float(i), float(j), float(k)};
        g[axis] += t;
        *position = origin + (g + 0.5f) * h;
        Vec3i e(0);
        e[axis] = 1;
        const Vec3 n0 = Interior ? gradientInterior(a) : gradient(i, j, k);
        const Vec3 n1 = Interior ? gradientInterior(a + stride) : gradient(i + e.x, j + e.y, k + e.z);
        const Vec3 grad = n0 + (n1 - n0) * t;
        const float len2 = glm::dot(grad, grad);
        if (len2 > 1e-30f) {
            *normal = grad / std::sqrt(len2);
        } else {  // flat field: fall back to the edge direction, from inside to outside
            Vec3 dir(0.0f);
            dir[axis] = vb > va ? 1.0f : -1.0f;
            *normal = dir;
        }
    }
};

// Connected bit of cube face f (asymptotic decider): the inside corners are joined across the
// face when the bilinear interpolant's saddle is inside, i.e. when the product of the inside
// diagonal exceeds the product of the outside diagonal. Reads only the face's values, so the two
// cubes sharing the face agree.
inline bool faceConnected(const float* v, int f) {
    const float a = v[mc::faceCorner(f, 0)], b = v[mc::faceCorner(f, 1)];
    const float c = v[mc::faceCorner(f, 2)], d = v[mc::faceCorner(f, 3)];
    const float pa = a * c, pb = b * d;
    return a < 0.0f ? pa > pb : pb > pa;
}

}  // namespace

// ---------------------------------------------------------------------------------------------

void marchingCubes(const ScalarGrid& phi, TriMesh* mesh) {
    BrickMesher mesher;
    mesher.rebuildAll(phi);
    *mesh = mesher.mesh();
}

// Meshes one brick into its chunk: vertices on its owned crossed edges in (z, y, axis, x) order,
// then the triangles of its owned cubes with mixed corners, with centroid vertices appended as
// they come. Reads phi only and writes only this brick's chunk.
void BrickMesher::meshBrick(const ScalarGrid& phi, int64_t brick) {
    const Field f(phi);
    Chunk& chunk = mChunks[size_t(brick)];
    chunk.vertexCount = chunk.refCount = chunk.crossCount = 0;
    uint16_t localVertex[kLocalEdges];  // local edge id -> vertex; valid on crossed edges only
    uint16_t rows[kSpan][kSpan];  // [z][y], bit x: sample lo + (x, y, z) inside
    const Vec3i lo = mBricks.brickCoord(brick) * kB;
    const Vec3i span = glm::min(f.n - lo, Vec3i(kSpan));  // samples read per axis
    const Vec3i owned = glm::min(f.n - lo, Vec3i(kB));     // owned samples per axis

    const uint32_t full = (1u << span.x) - 1u;
    uint32_t anyInside = 0, anyOutside = 0;
    for (int z = 0; z < span.z; ++z)
        for (int y = 0; y < span.y; ++y) {
            const uint32_t r = insideBits(f.d + f.index(lo.x, lo.y + y, lo.z + z), span.x);
            rows[z][y] = uint16_t(r);
            anyInside |= r;
            anyOutside |= ~r & full;
        }
    if (!anyInside || !anyOutside) return;  // one sign everywhere: no surface here

    if (chunk.layerVertex.empty()) chunk.layerVertex.assign(kLayerSlots, 0);
    // Normals read one sample beyond the cubes on each side.
    const bool interior = lo.x >= 1 && lo.y >= 1 && lo.z >= 1 && lo.x + kSpan < f.n.x &&
                          lo.y + kSpan < f.n.y && lo.z + kSpan < f.n.z;
    const uint32_t ownedMask = (1u << owned.x) - 1u;
    const uint32_t xEdgeMask = (1u << (span.x - 1)) - 1u;  // the edge to x+1 must exist
    uint32_t count = 0;
    auto addVertices = [&](uint32_t bits, int y, int z, int axis) {
        while (bits) {
            const int x = lowestBit(bits);
            bits &= bits - 1;
            localVertex[3 * (x + kB * (y + kB * z)) + axis] = uint16_t(count);
            if (x == 0 || y == 0 || z == 0)
                chunk.layerVertex[size_t(layerSlot(x, y, z, axis))] = uint16_t(count);
            if (interior)
                f.edgeVertex<true>(lo.x + x, lo.y + y, lo.z + z, axis, &chunk.positions[count],
                                   &chunk.normals[count]);
            else
                f.edgeVertex<false>(lo.x + x, lo.y + y, lo.z + z, axis, &chunk.positions[count],
                                    &chunk.normals[count]);
            ++count;
        }
    };
    for (int z = 0; z < owned.z; ++z)
        for (int y = 0; y < owned.y; ++y) {
            if (count + 3 * kB > chunk.positions.size()) {  // room for this row's edges
                const size_t grown = std::max<size_t>(64, 2 * chunk.positions.size());
                chunk.positions.resize(grown);
                chunk.normals.resize(grown);
            }
            const uint32_t r = rows[z][y];
            addVertices((r ^ (r >> 1)) & xEdgeMask, y, z, 0);
            if (y + 1 < span.y) addVertices((r ^ rows[z][y + 1]) & ownedMask, y, z, 1);
            if (z + 1 < span.z) addVertices((r ^ rows[z + 1][y]) & ownedMask, y, z, 2);
        }
    chunk.vertexCount = count;

    const Vec3i cubes = glm::min(owned, span - 1);
    if (cubes.x < 1 || cubes.y < 1 || cubes.z < 1) return;

    const mc::CaseTable& table = mc::caseTable();
    const EdgeInfo* edges = edgeInfo();
    const uint8_t(*owners)[12] = edgeOwner();
    // Per cube edge: its local edge id minus its cube's base id (edges[e].localDelta). A local copy,
    // so the compiler keeps it at hand across the stores of the corner loops (reading the static
    // table there costs 4% of the mesher's instructions).
    uint16_t localDelta[12];
    for (int e = 0; e < 12; ++e) localDelta[e] = edges[e].localDelta;
    const uint32_t cubeMask = (1u << cubes.x) - 1u;
    for (int z = 0; z < cubes.z; ++z)
        for (int y = 0; y < cubes.y; ++y) {
            const uint32_t r00 = rows[z][y], r10 = rows[z][y + 1];
            const uint32_t r01 = rows[z + 1][y], r11 = rows[z + 1][y + 1];
            const uint32_t all4 = r00 & r10 & r01 & r11, any4 = r00 | r10 | r01 | r11;
            uint32_t mixed = (any4 | (any4 >> 1)) & ~(all4 & (all4 >> 1)) & cubeMask;
            while (mixed) {
                const int x = lowestBit(mixed);
                mixed &= mixed - 1;
                // Case bit c = corner (c & 1, (c >> 1) & 1, (c >> 2) & 1) inside.
                const int cubeCase = int(((r00 >> x) & 3u) | (((r10 >> x) & 3u) << 2) |
                                         (((r01 >> x) & 3u) << 4) | (((r11 >> x) & 3u) << 6));
                uint32_t entryIndex = table.offset[cubeCase];
                const int ambiguous = table.ambiguousFaces[cubeCase];
                if (ambiguous) {
                    float v[8];
                    for (int c = 0; c < 8; ++c)
                        v[c] = f.d[f.index(lo.x + x + (c & 1), lo.y + y + ((c >> 1) & 1),
                                           lo.z + z + ((c >> 2) & 1))];
                    uint32_t packed = 0;
                    int rank = 0;
                    for (int face = 0; face < 6; ++face)
                        if ((ambiguous >> face) & 1)
                            packed |= uint32_t(faceConnected(v, face)) << rank++;
                    entryIndex += packed;
                }
                const mc::CaseEntry& entry = table.entries[entryIndex];
                const int corners = 3 * entry.triangleCount;
                if (chunk.refCount + uint32_t(corners) > chunk.refs.size())
                    chunk.refs.resize(std::max<size_t>(chunk.refCount + 3 * mc::kMaxTriangles,
                                                       2 * chunk.refs.size()));
                const uint32_t first = chunk.refCount;
                uint32_t* out = chunk.refs.data() + first;
                chunk.refCount += uint32_t(corners);

                uint32_t centroid[mc::kMaxCentroids];
                for (int c = 0; c < entry.centroidCount; ++c) {
                    // Extra vertex at the loop's centroid, owned by this chunk.
                    Vec3 sumP(0.0f), sumN(0.0f);
                    int loopSize = 0;
                    for (int e = 0; e < 12; ++e) {
                        if (!((entry.centroidEdges[c] >> e) & 1)) continue;
                        Vec3 p, n;
                        f.edgeVertex(lo.x + x + edges[e].dx, lo.y + y + edges[e].dy,
                                     lo.z + z + edges[e].dz, edges[e].axis, &p, &n);
                        sumP += p;
                        sumN += n;
                        ++loopSize;
                    }
                    if (chunk.vertexCount + 1 > chunk.positions.size()) {
                        chunk.positions.resize(2 * chunk.positions.size() + 1);
                        chunk.normals.resize(chunk.positions.size());
                    }
                    const float len = glm::length(sumN);
                    centroid[c] = chunk.vertexCount;
                    chunk.positions[chunk.vertexCount] = sumP / float(loopSize);
                    chunk.normals[chunk.vertexCount] = len > 1e-20f ? sumN / len : Vec3(0, 1, 0);
                    ++chunk.vertexCount;
                }

                // Cubes on the brick's x, y or z = 7 layer reach into the neighbours there.
                const int reach = int(x == kB - 1) | (int(y == kB - 1) << 1) | (int(z == kB - 1) << 2);
                const uint16_t* cubeVertex = localVertex + 3 * (x + kB * (y + kB * z));
                if (reach == 0 && entry.centroidCount == 0) {
                    // The common case: every corner is an edge vertex of this brick.
                    for (int s = 0; s < corners; ++s)
                        out[s] = cubeVertex[localDelta[entry.triangles[s]]];
                    continue;
                }
                const uint8_t* owner = owners[reach];
                for (int s = 0; s < corners; ++s) {
                    const int slot = entry.triangles[s];
                    if (slot >= mc::kCentroidSlot) {
                        out[s] = centroid[slot - mc::kCentroidSlot];
                    } else if (owner[slot] == 0) {  // an edge owned by this brick
                        out[s] = cubeVertex[localDelta[slot]];
                    } else {
                        const EdgeInfo& e = edges[slot];
                        const int ex = x + e.dx, ey = y + e.dy, ez = z + e.dz;  // in [0, 8]
                        out[s] = (uint32_t(owner[slot]) << kOwnerShift) |
                                 uint32_t(layerSlot(ex & 7, ey & 7, ez & 7, e.axis));
                        if (chunk.crossCount == chunk.crossRefs.size())
                            chunk.crossRefs.resize(std::max<size_t>(64, 2 * chunk.crossRefs.size()));
                        chunk.crossRefs[chunk.crossCount++] = first + uint32_t(s);
                    }
                }
            }
        }
}

void BrickMesher::clear() {
    mValid = false;
    mChunks.clear();
    mCounts.clear();
    mNonEmpty.clear();
    mMesh.clear();
    mStats = {};
}

bool BrickMesher::prepare(const ScalarGrid& phi) {
    if (mValid && phi.shape() == mShape) return false;
    mShape = phi.shape();
    mBricks.reset(mShape.size);
    mChunks.assign(size_t(mBricks.brickCount()), Chunk{});
    mCounts.assign(size_t(mBricks.brickCount()), Counts{});
    mMarked.assign(size_t(mBricks.brickCount()), 1);  // a new shape re-meshes everything
    forgetSeen();
    mValid = true;
    return true;
}

void BrickMesher::reserveSeen(int64_t bricks) {
    constexpr size_t kCells = size_t(kB) * kB * kB;
    const size_t room = size_t(std::max<int64_t>(bricks, 0)) * kCells, size = mSeen.size();
    if (room <= size) return;
    mSeen.resize(room, 0.0f);  // (written once: mapped)
    mSeen.resize(size);
}

void BrickMesher::forgetSeen() {
    mSeenSlot.assign(size_t(mBricks.brickCount()), -1);
    mSeen.clear();
}

void BrickMesher::markChangedCells(const BrickMask& flags, const ScalarGrid& phi) {
    constexpr int64_t kCells = int64_t(kB) * kB * kB;
    mDirtyList.clear();
    for (int64_t b = 0; b < flags.brickCount(); ++b)
        if (flags.dirty(b)) mDirtyList.push_back(b);
    // New slots first (serially: their order does not depend on the thread count).
    const int64_t count = int64_t(mDirtyList.size());
    mReach.assign(size_t(count), 0);
    for (int64_t n = 0; n < count; ++n) {
        const int64_t b = mDirtyList[size_t(n)];
        if (mSeenSlot[size_t(b)] >= 0) continue;
        mSeenSlot[size_t(b)] = int32_t(mSeen.size() / size_t(kCells));
        mSeen.resize(mSeen.size() + size_t(kCells), 0.0f);
        mReach[size_t(n)] = (1u << 27) - 1u;  // not seen: every chunk that reads it
    }
    const Field f(phi);
    parallelFor(0, count, 8, [&](int64_t n0, int64_t n1) {
        for (int64_t n = n0; n < n1; ++n) {
            const int64_t b = mDirtyList[size_t(n)];
            float* seen = mSeen.data() + int64_t(mSeenSlot[size_t(b)]) * kCells;
            const bool known = mReach[size_t(n)] == 0;
            Vec3i lo, hi;
            mBricks.cellRange(b, &lo, &hi);
            const int nx = hi.x - lo.x;
            // Per row [z][y]: bit x set where the cell's bits differ from the seen ones, and where
            // its sign (inside: phi < 0, as the cubes read it) flipped.
            uint32_t changed[kB][kB] = {}, flipped[kB][kB] = {};
            bool any = false;
            for (int z = 0; z < hi.z - lo.z; ++z)
                for (int y = 0; y < hi.y - lo.y; ++y) {
                    const float* p = f.d + f.index(lo.x, lo.y + y, lo.z + z);
                    float* q = seen + kB * (y + kB * z);
                    uint32_t c = 0, s = 0;
                    if (nx == kB) {
                        c = differBits8(p, q);
                        if (!c) continue;
                        s = insideBits8(p) ^ insideBits8(q);
                    } else {
                        for (int x = 0; x < nx; ++x) {
                            uint32_t u, v;
                            std::memcpy(&u, p + x, sizeof(u));
                            std::memcpy(&v, q + x, sizeof(v));
                            c |= uint32_t(u != v) << x;
                            s |= uint32_t((p[x] < 0.0f) != (q[x] < 0.0f)) << x;
                        }
                        if (!c) continue;
                    }
                    std::memcpy(q, p, sizeof(float) * size_t(nx));
                    changed[z][y] = c;
                    flipped[z][y] = s;
                    any = true;
                }
            if (!known) continue;
            uint32_t reach = 0;
            if (any) {
                // A chunk's mesh depends only on the signs of the samples its cubes read and on
                // the values of the crossed edges' ends and of their 6 neighbours (the vertex's
                // position and the normals' central differences; the asymptotic decider and the
                // centroids read only those ends too). So a changed cell whose sign held and
                // that neither is nor neighbours an end of a crossed edge (of the new signs,
                // which are the old ones wherever no sign flipped) changes no chunk. Signs of
                // the brick and 2 cells around it (clamped to the grid): bit x + 2 of S[z+2][y+2].
                uint32_t S[kB + 4][kB + 4], E[kB + 4][kB + 4];
                int xi[kB + 4];
                for (int x = 0; x < kB + 4; ++x) xi[x] = std::clamp(lo.x - 2 + x, 0, f.n.x - 1);
                const bool xInside = lo.x >= 2 && lo.x + kB + 2 <= f.n.x;  // no clamp along x
                const bool inside = xInside && lo.y >= 2 && lo.y + kB + 2 <= f.n.y && lo.z >= 2 &&
                                    lo.z + kB + 2 <= f.n.z;
                if (inside) {
                    const float* base = f.d + f.index(lo.x - 2, lo.y - 2, lo.z - 2);
                    for (int z = 0; z < kB + 4; ++z)
                        for (int y = 0; y < kB + 4; ++y) {
                            const float* row = base + f.sy * y + f.sz * z;
                            S[z][y] = insideBits8(row) | ((insideBits8(row + 4) >> 4) << kB);
                        }
                } else {
                    for (int z = 0; z < kB + 4; ++z)
                        for (int y = 0; y < kB + 4; ++y) {
                            const int j = std::clamp(lo.y - 2 + y, 0, f.n.y - 1);
                            const int k = std::clamp(lo.z - 2 + z, 0, f.n.z - 1);
                            const float* row = f.d + f.index(0, j, k);
                            uint32_t bits = 0;
                            if (xInside) {
                                // cells lo.x - 2 .. lo.x + 5, then lo.x + 6 .. lo.x + 9
                                bits = insideBits8(row + lo.x - 2) | ((insideBits8(row + lo.x + 2) >> 4) << kB);
                            } else {
                                for (int x = 0; x < kB + 4; ++x) bits |= uint32_t(row[xi[x]] < 0.0f) << x;
                            }
                            S[z][y] = bits;
                        }
                }
                // Ends of crossed edges, on the brick and 1 cell around it (bits 1..kB + 2).
                constexpr uint32_t kEndBits = ((1u << (kB + 2)) - 1u) << 1;
                for (int z = 1; z < kB + 3; ++z)
                    for (int y = 1; y < kB + 3; ++y) {
                        const uint32_t v = S[z][y];
                        E[z][y] = ((v ^ (v >> 1)) | (v ^ (v << 1)) | (v ^ S[z][y - 1]) | (v ^ S[z][y + 1]) |
                                   (v ^ S[z - 1][y]) | (v ^ S[z + 1][y])) &
                                  kEndBits;
                    }
                // The relevant cells' x bits, ORed per class of their row along y and z: 0 the
                // first two layers (read by the brick below too), 1 the middle, 2 the last
                // layer (read by the brick above too).
                auto layerClass = [](int c) { return c <= 1 ? 0 : (c == kB - 1 ? 2 : 1); };
                uint32_t byClass[3][3] = {};  // [z class][y class]
                for (int z = 0; z < hi.z - lo.z; ++z)
                    for (int y = 0; y < hi.y - lo.y; ++y) {
                        if (!changed[z][y]) continue;
                        const uint32_t e = E[z + 2][y + 2];
                        const uint32_t nearEnd = ((e | (e >> 1) | (e << 1) | E[z + 2][y + 1] | E[z + 2][y + 3] |
                                                   E[z + 1][y + 2] | E[z + 3][y + 2]) >>
                                                  2) &
                                                 0xFFu;
                        byClass[layerClass(z)][layerClass(y)] |= changed[z][y] & (nearEnd | flipped[z][y]);
                    }
                // Offsets -1, 0, +1 (bits 0-2) along each axis whose chunks read the cells.
                auto along = [](uint32_t bits) {
                    return bits ? 2u | ((bits & 3u) ? 1u : 0u) | ((bits & 0x80u) ? 4u : 0u) : 0u;
                };
                constexpr uint32_t kClassSets[3] = {3u, 2u, 6u};  // offsets reading each class
                for (int cz = 0; cz < 3; ++cz)
                    for (int cy = 0; cy < 3; ++cy) {
                        const uint32_t sx = along(byClass[cz][cy]);
                        if (!sx) continue;
                        for (int dz = 0; dz < 3; ++dz)
                            if ((kClassSets[cz] >> dz) & 1)
                                for (int dy = 0; dy < 3; ++dy)
                                    if ((kClassSets[cy] >> dy) & 1) reach |= sx << (3 * dy + 9 * dz);
                    }
            }
            mReach[size_t(n)] = reach;
        }
    });
    const Vec3i nb = mBricks.bricks();
    for (int64_t n = 0; n < count; ++n) {
        const uint32_t reach = mReach[size_t(n)];
        if (!reach) continue;  // Dirty, but every cell as the mesher saw it
        const Vec3i c = mBricks.brickCoord(mDirtyList[size_t(n)]);
        for (int bit = 0; bit < 27; ++bit) {
            if (!((reach >> bit) & 1)) continue;
            const Vec3i q = c + Vec3i(bit % 3 - 1, (bit / 3) % 3 - 1, bit / 9 - 1);
            if (q.x < 0 || q.y < 0 || q.z < 0 || q.x >= nb.x || q.y >= nb.y || q.z >= nb.z) continue;
            mMarked[size_t(mBricks.brickIndex(q.x, q.y, q.z))] = 1;
        }
    }
}

void BrickMesher::dilate(int below, int above, std::vector<uint8_t>* flags) {
    // Separable: three 1D passes, each ORing in the flag of the previous (below) and next
    // (above) brick along one axis. Every pass works on whole rows of bricks along x, whose
    // inner loops are plain byte ORs (vectorized).
    CORRODE_ASSERT(below >= 0 && below <= 1 && above >= 0 && above <= 1, "dilation reach");
    const Vec3i nb = mBricks.bricks();
    const int64_t nx = nb.x, stride[3] = {1, int64_t(nb.x), int64_t(nb.x) * nb.y};
    mDilateTmp.resize(flags->size());
    for (int axis = 0; axis < 3; ++axis) {
        const uint8_t* __restrict src = flags->data();
        uint8_t* __restrict dst = mDilateTmp.data();
        for (int k = 0; k < nb.z; ++k)
            for (int j = 0; j < nb.y; ++j) {
                const int64_t row = mBricks.brickIndex(0, j, k);
                const uint8_t* s = src + row;
                uint8_t* d = dst + row;
                if (axis == 0) {
                    for (int64_t i = 0; i < nx; ++i) d[i] = s[i];
                    if (below)
                        for (int64_t i = 1; i < nx; ++i) d[i] |= s[i - 1];
                    if (above)
                        for (int64_t i = 0; i + 1 < nx; ++i) d[i] |= s[i + 1];
                    continue;
                }
                const int c = axis == 1 ? j : k;
                const int64_t st = stride[axis];
                const uint8_t* lo = below && c > 0 ? s - st : s;
                const uint8_t* hi = above && c + 1 < nb[axis] ? s + st : s;
                for (int64_t i = 0; i < nx; ++i) d[i] = s[i] | lo[i] | hi[i];
            }
        flags->swap(mDilateTmp);
    }
}

void BrickMesher::update(LevelSet* levelSet) {
    CORRODE_ASSERT(levelSet != nullptr, "level set");
    const bool fresh = prepare(levelSet->phi);
    BrickMask& flags = levelSet->bricks;
    CORRODE_ASSERT(flags.brickCount() == mBricks.brickCount(), "brick mask matches phi");
    // A new shape re-meshes every brick (nothing is seen yet); after it, the chunks that read a
    // changed cell of a Dirty brick (markChangedCells): the same chunks as a whole re-mesh.
    if (!fresh) markChangedCells(flags, levelSet->phi);
    rebuildMarked(levelSet->phi, mSettings.skipInactiveBricks ? &flags : nullptr, /*dilateMarks=*/false);
    flags.clearAll(BrickMask::Dirty);
}

void BrickMesher::update(const ScalarGrid& phi, const std::vector<int64_t>& changedBricks) {
    prepare(phi);
    forgetSeen();  // the seen cells of update(LevelSet*) may be older than these chunks
    for (int64_t b : changedBricks) {
        CORRODE_ASSERT(b >= 0 && b < mBricks.brickCount(), "brick index");
        mMarked[size_t(b)] = 1;
    }
    rebuildMarked(phi, nullptr);
}

void BrickMesher::rebuildAll(const ScalarGrid& phi) {
    prepare(phi);
    forgetSeen();
    std::fill(mMarked.begin(), mMarked.end(), uint8_t(1));
    rebuildMarked(phi, nullptr);
}

void BrickMesher::emptyChunk(int64_t brick) {
    Chunk& c = mChunks[size_t(brick)];
    c.vertexCount = c.refCount = c.crossCount = 0;
}

void BrickMesher::rebuildMarked(const ScalarGrid& phi, const BrickMask* active, bool dilateMarks) {
    // Changed bricks -> the bricks whose chunks read their cells: the 3x3x3 block around each.
    if (dilateMarks) dilate(1, 1, &mMarked);
    // Bricks whose cubes read only cells of inactive bricks (the brick and its +x/+y/+z
    // neighbours) hold no sign change for a healthy level set, so they need not be read.
    if (active) {
        mTouchesActive.resize(mMarked.size());
        for (int64_t b = 0; b < int64_t(mMarked.size()); ++b)
            mTouchesActive[size_t(b)] = active->active(b) ? 1 : 0;
        dilate(0, 1, &mTouchesActive);
    }
    mRebuild.clear();
    mSkip.clear();
    int64_t skipped = 0;
    for (int64_t b = 0; b < int64_t(mMarked.size()); ++b) {
        if (!mMarked[size_t(b)]) continue;
        mMarked[size_t(b)] = 0;
        const bool skip = active && !mTouchesActive[size_t(b)];
        mRebuild.push_back(b);
        mSkip.push_back(skip);
        skipped += skip;
    }
    mStats.remeshedBricks = int64_t(mRebuild.size());
    mStats.skippedBricks = skipped;
    // Each task writes only its own bricks' chunks, and a chunk's contents do not depend on
    // which task built it, so the mesh is the same for every thread count.
    parallelFor(0, int64_t(mRebuild.size()), 4, [&](int64_t begin, int64_t end) {
        for (int64_t n = begin; n < end; ++n) {
            const int64_t b = mRebuild[size_t(n)];
            if (mSkip[size_t(n)]) {
#ifndef NDEBUG
                meshBrick(phi, b);
                CORRODE_ASSERT(mChunks[size_t(b)].vertexCount == 0,
                               "stale Active flags: surface in a brick away from Active bricks");
#endif
                emptyChunk(b);
            } else {
                meshBrick(phi, b);
            }
            Chunk& c = mChunks[size_t(b)];
            if (c.vertexCount > 0) {
                Vec3 lo = c.positions[0], hi = c.positions[0];
                for (uint32_t v = 1; v < c.vertexCount; ++v) {
                    lo = glm::min(lo, c.positions[v]);
                    hi = glm::max(hi, c.positions[v]);
                }
                c.lo = lo;
                c.hi = hi;
            }
            mCounts[size_t(b)] = {c.vertexCount, c.refCount};
        }
    });
    assemble();
}

void BrickMesher::bounds(Vec3* lo, Vec3* hi) const {
    // (min and max are exact: the chunks' boxes in any order give the box of their union)
    bool any = false;
    Vec3 a(0.0f), b(0.0f);
    for (int64_t brick : mNonEmpty) {
        const Chunk& c = mChunks[size_t(brick)];
        if (c.vertexCount == 0) continue;
        a = any ? glm::min(a, c.lo) : c.lo;
        b = any ? glm::max(b, c.hi) : c.hi;
        any = true;
    }
    *lo = a;
    *hi = b;
}

void BrickMesher::assemble() {
    const int64_t count = int64_t(mChunks.size());
    mVertexStart.resize(size_t(count + 1));
    mIndexStart.resize(size_t(count + 1));
    mNonEmpty.clear();
    int64_t vertices = 0, indices = 0, surface = 0;
    for (int64_t b = 0; b < count; ++b) {
        mVertexStart[size_t(b)] = vertices;
        mIndexStart[size_t(b)] = indices;
        const Counts c = mCounts[size_t(b)];
        if (c.vertices == 0 && c.refs == 0) continue;
        mNonEmpty.push_back(b);
        vertices += c.vertices;
        indices += c.refs;
        surface += c.refs > 0;
    }
    mVertexStart[size_t(count)] = vertices;
    mIndexStart[size_t(count)] = indices;
    CORRODE_ASSERT(vertices < (int64_t(1) << 32), "mesh too large for 32-bit indices");
    mMesh.positions.resize(size_t(vertices));
    mMesh.normals.resize(size_t(vertices));
    mMesh.indices.resize(size_t(indices));
    mStats.surfaceBricks = surface;
    mStats.vertices = vertices;
    mStats.triangles = indices / 3;

    // Captures only `this`, so the std::function needs no heap block.
    parallelFor(0, int64_t(mNonEmpty.size()), 16, [this](int64_t begin, int64_t end) {
        const Vec3i nb = mBricks.bricks();
        for (int64_t n = begin; n < end; ++n) {
            const int64_t b = mNonEmpty[size_t(n)];
            const Chunk& c = mChunks[size_t(b)];
            const int64_t v0 = mVertexStart[size_t(b)];
            std::copy_n(c.positions.begin(), c.vertexCount, mMesh.positions.begin() + v0);
            std::copy_n(c.normals.begin(), c.vertexCount, mMesh.normals.begin() + v0);
            if (c.refCount == 0) continue;
            // Layer map and first mesh index of each neighbour this chunk can reference; owners
            // past the grid's +x/+y/+z end are never referenced.
            const Vec3i bc = mBricks.brickCoord(b);
            const uint16_t* layer[8];
            uint32_t first[8];
            first[0] = uint32_t(v0);
            layer[0] = nullptr;
            for (int o = 1; o < 8; ++o) {
                const Vec3i oc = bc + Vec3i(o & 1, (o >> 1) & 1, (o >> 2) & 1);
                layer[o] = nullptr;
                first[o] = 0;
                if (oc.x >= nb.x || oc.y >= nb.y || oc.z >= nb.z) continue;
                const int64_t owner = mBricks.brickIndex(oc.x, oc.y, oc.z);
                if (mCounts[size_t(owner)].vertices == 0) continue;
                layer[o] = mChunks[size_t(owner)].layerVertex.data();
                first[o] = uint32_t(mVertexStart[size_t(owner)]);
            }
            uint32_t* out = mMesh.indices.data() + mIndexStart[size_t(b)];
            const uint32_t* refs = c.refs.data();
            // Own vertices first (a plain add, vectorised: the count is read once, as a store
            // through `out` could otherwise change c.refCount), then the few neighbour references.
            const uint32_t own = first[0], refCount = c.refCount;
            for (uint32_t i = 0; i < refCount; ++i) out[i] = own + refs[i];
            for (uint32_t x = 0; x < c.crossCount; ++x) {
                const uint32_t i = c.crossRefs[x];
                const uint32_t o = refs[i] >> kOwnerShift;
                CORRODE_ASSERT(layer[o] != nullptr, "edge vertex owned by a meshed brick");
                out[i] = first[o] + layer[o][refs[i] & kIndexMask];
            }
        }
    });
}

}  // namespace corrode
