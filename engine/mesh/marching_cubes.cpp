#include "mesh/marching_cubes.h"

#include <algorithm>
#include <cmath>

#include "core/parallel.h"
#include "mesh/marching_cubes_table.h"

#if defined(__SSE2__) || defined(_M_X64)
#include <emmintrin.h>
#define CORRODE_MC_SSE2 1
#endif

namespace corrode {
namespace {

static_assert(kBrickSize == 8, "row masks and edge references assume 8^3 bricks");
constexpr int kB = kBrickSize;
constexpr int kSpan = kB + 1;                     // samples read per axis by one brick's cubes
constexpr int kLocalEdges = kB * kB * kB * 3;     // owned edges per brick: 3 per sample

// A triangle corner reference in a chunk, resolved to a mesh index at assembly:
// - bit 31 clear: an edge vertex. Bits 0-10: the edge's local id in its owner brick,
//   3 * (x + 8 * (y + 8 * z)) + axis; bits 11-13: which brick owns it, as +x/+y/+z steps.
// - bit 31 set: bits 0-30 index this chunk's own vertex array (centroid vertices).
constexpr uint32_t kLocalRef = 1u << 31;
constexpr int kOwnerShift = 11;

// Per cube edge: min-corner offset and axis (see marching_cubes_table.h numbering).
struct EdgeInfo {
    uint8_t dx, dy, dz, axis;
};
const EdgeInfo* edgeInfo() {
    static const auto table = [] {
        struct T {
            EdgeInfo e[12];
        } t;
        for (int e = 0; e < 12; ++e) {
            const int c = mc::edgeCorner(e, 0);
            t.e[e] = {uint8_t(c & 1), uint8_t((c >> 1) & 1), uint8_t((c >> 2) & 1),
                      uint8_t(e / 4)};
        }
        return t;
    }();
    return table.e;
}

// Bit i set when p[i] < 0, for i < count (count <= 9).
inline uint32_t insideBits(const float* p, int count) {
#if CORRODE_MC_SSE2
    if (count == kSpan) {
        const __m128 zero = _mm_setzero_ps();
        const uint32_t lo = uint32_t(_mm_movemask_ps(_mm_cmplt_ps(_mm_loadu_ps(p), zero)));
        const uint32_t hi = uint32_t(_mm_movemask_ps(_mm_cmplt_ps(_mm_loadu_ps(p + 4), zero)));
        return lo | (hi << 4) | (uint32_t(p[8] < 0.0f) << 8);
    }
#endif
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

    // Vertex on the edge from sample (i, j, k) along `axis`, whose ends have opposite signs.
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
        const Vec3 n0 = gradient(i, j, k);
        const Vec3 n1 = gradient(i + e.x, j + e.y, k + e.z);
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

namespace {

// Meshes one brick into its chunk: vertices on the brick's owned crossed edges, then triangles
// of its owned cubes. rows[z][y] bit x is set when sample lo + (x, y, z) is inside.
template <class Chunk>
void meshBrick(const Field& f, const Vec3i& brick, Chunk* chunk) {
    chunk->reset();
    const Vec3i lo = brick * kB;
    const Vec3i span = glm::min(f.n - lo, Vec3i(kSpan));  // samples read per axis
    const Vec3i owned = glm::min(f.n - lo, Vec3i(kB));     // owned samples per axis
    if (span.x < 1 || span.y < 1 || span.z < 1) return;

    uint16_t rows[kSpan][kSpan];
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

    // 1. Vertices on the owned crossed edges, in (z, y, axis, x) order.
    if (chunk->edgeVertex.empty()) chunk->edgeVertex.assign(kLocalEdges, 0);
    const uint32_t ownedMask = (1u << owned.x) - 1u;
    const uint32_t xEdgeMask = (1u << (span.x - 1)) - 1u;  // the edge to x+1 must exist
    auto addVertices = [&](uint32_t bits, int y, int z, int axis) {
        while (bits) {
            const int x = lowestBit(bits);
            bits &= bits - 1;
            const int local = 3 * (x + kB * (y + kB * z)) + axis;
            chunk->edgeVertex[size_t(local)] = uint16_t(chunk->positions.size());
            Vec3 p, n;
            f.edgeVertex(lo.x + x, lo.y + y, lo.z + z, axis, &p, &n);
            chunk->positions.push_back(p);
            chunk->normals.push_back(n);
        }
    };
    for (int z = 0; z < owned.z; ++z)
        for (int y = 0; y < owned.y; ++y) {
            const uint32_t r = rows[z][y];
            addVertices((r ^ (r >> 1)) & xEdgeMask, y, z, 0);
            if (y + 1 < span.y) addVertices((r ^ rows[z][y + 1]) & ownedMask, y, z, 1);
            if (z + 1 < span.z) addVertices((r ^ rows[z + 1][y]) & ownedMask, y, z, 2);
        }

    // 2. Triangles of the owned cubes with mixed corners.
    const Vec3i cubes = glm::min(owned, span - 1);
    if (cubes.x < 1 || cubes.y < 1 || cubes.z < 1) return;
    const mc::CaseTable& table = mc::caseTable();
    const EdgeInfo* edges = edgeInfo();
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
                uint32_t centroidRef[mc::kMaxCentroids];
                for (int c = 0; c < entry.centroidCount; ++c) {
                    // Extra vertex at the loop's centroid, owned by this chunk.
                    Vec3 sumP(0.0f), sumN(0.0f);
                    int count = 0;
                    for (int e = 0; e < 12; ++e) {
                        if (!((entry.centroidEdges[c] >> e) & 1)) continue;
                        Vec3 p, n;
                        f.edgeVertex(lo.x + x + edges[e].dx, lo.y + y + edges[e].dy,
                                     lo.z + z + edges[e].dz, edges[e].axis, &p, &n);
                        sumP += p;
                        sumN += n;
                        ++count;
                    }
                    const float len = glm::length(sumN);
                    centroidRef[c] = kLocalRef | uint32_t(chunk->positions.size());
                    chunk->positions.push_back(sumP / float(count));
                    chunk->normals.push_back(len > 1e-20f ? sumN / len : Vec3(0, 1, 0));
                }
                for (int s = 0; s < 3 * entry.triangleCount; ++s) {
                    const int slot = entry.triangles[s];
                    if (slot >= mc::kCentroidSlot) {
                        chunk->refs.push_back(centroidRef[slot - mc::kCentroidSlot]);
                        continue;
                    }
                    const EdgeInfo& e = edges[slot];
                    const int ex = x + e.dx, ey = y + e.dy, ez = z + e.dz;  // in [0, 8]
                    const uint32_t owner = uint32_t((ex >> 3) | ((ey >> 3) << 1) | ((ez >> 3) << 2));
                    const uint32_t local =
                        uint32_t(3 * ((ex & 7) + kB * ((ey & 7) + kB * (ez & 7))) + e.axis);
                    chunk->refs.push_back((owner << kOwnerShift) | local);
                }
            }
        }
}

}  // namespace

// ---------------------------------------------------------------------------------------------

void marchingCubes(const ScalarGrid& phi, TriMesh* mesh) {
    BrickMesher mesher;
    mesher.rebuildAll(phi);
    *mesh = mesher.mesh();
}

void BrickMesher::clear() {
    mValid = false;
    mChunks.clear();
    mMesh.clear();
    mStats = {};
}

void BrickMesher::prepare(const ScalarGrid& phi) {
    if (mValid && phi.shape() == mShape) return;
    mShape = phi.shape();
    mBricks.reset(mShape.size);
    mChunks.assign(size_t(mBricks.brickCount()), Chunk{});
    mMarked.assign(size_t(mBricks.brickCount()), 1);  // a new shape re-meshes everything
    mValid = true;
}

void BrickMesher::markAround(int64_t brick) {
    const Vec3i c = mBricks.brickCoord(brick);
    const Vec3i lo = glm::max(c - 1, Vec3i(0));
    const Vec3i hi = glm::min(c + 1, mBricks.bricks() - 1);
    for (int k = lo.z; k <= hi.z; ++k)
        for (int j = lo.y; j <= hi.y; ++j)
            for (int i = lo.x; i <= hi.x; ++i) mMarked[size_t(mBricks.brickIndex(i, j, k))] = 1;
}

void BrickMesher::update(LevelSet* levelSet) {
    CORRODE_ASSERT(levelSet != nullptr, "level set");
    prepare(levelSet->phi);
    BrickMask& flags = levelSet->bricks;
    CORRODE_ASSERT(flags.brickCount() == mBricks.brickCount(), "brick mask matches phi");
    for (int64_t b = 0; b < flags.brickCount(); ++b)
        if (flags.dirty(b)) markAround(b);
    rebuildMarked(levelSet->phi);
    flags.clearAll(BrickMask::Dirty);
}

void BrickMesher::update(const ScalarGrid& phi, const std::vector<int64_t>& changedBricks) {
    prepare(phi);
    for (int64_t b : changedBricks) {
        CORRODE_ASSERT(b >= 0 && b < mBricks.brickCount(), "brick index");
        markAround(b);
    }
    rebuildMarked(phi);
}

void BrickMesher::rebuildAll(const ScalarGrid& phi) {
    prepare(phi);
    std::fill(mMarked.begin(), mMarked.end(), uint8_t(1));
    rebuildMarked(phi);
}

void BrickMesher::rebuildMarked(const ScalarGrid& phi) {
    mRebuild.clear();
    for (int64_t b = 0; b < int64_t(mMarked.size()); ++b)
        if (mMarked[size_t(b)]) {
            mRebuild.push_back(b);
            mMarked[size_t(b)] = 0;
        }
    mStats.remeshedBricks = int64_t(mRebuild.size());
    const Field field(phi);
    // Each task writes only its own bricks' chunks; chunk contents do not depend on the order.
    parallelFor(0, int64_t(mRebuild.size()), 2, [&](int64_t begin, int64_t end) {
        for (int64_t n = begin; n < end; ++n) {
            const int64_t b = mRebuild[size_t(n)];
            meshBrick(field, mBricks.brickCoord(b), &mChunks[size_t(b)]);
        }
    });
    assemble();
}

void BrickMesher::assemble() {
    const int64_t count = int64_t(mChunks.size());
    mVertexStart.resize(size_t(count + 1));
    mIndexStart.resize(size_t(count + 1));
    int64_t vertices = 0, indices = 0, surface = 0;
    for (int64_t b = 0; b < count; ++b) {
        mVertexStart[size_t(b)] = vertices;
        mIndexStart[size_t(b)] = indices;
        const Chunk& c = mChunks[size_t(b)];
        vertices += int64_t(c.positions.size());
        indices += int64_t(c.refs.size());
        surface += !c.refs.empty();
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

    // Brick steps for the owner bits of an edge reference.
    const Vec3i nb = mBricks.bricks();
    int64_t ownerStep[8];
    for (int o = 0; o < 8; ++o)
        ownerStep[o] = (o & 1) + int64_t(nb.x) * (((o >> 1) & 1) + int64_t(nb.y) * ((o >> 2) & 1));

    parallelFor(0, count, 64, [&](int64_t begin, int64_t end) {
        for (int64_t b = begin; b < end; ++b) {
            const Chunk& c = mChunks[size_t(b)];
            if (c.positions.empty() && c.refs.empty()) continue;
            const int64_t v0 = mVertexStart[size_t(b)];
            std::copy(c.positions.begin(), c.positions.end(), mMesh.positions.begin() + v0);
            std::copy(c.normals.begin(), c.normals.end(), mMesh.normals.begin() + v0);
            uint32_t* out = mMesh.indices.data() + mIndexStart[size_t(b)];
            for (const uint32_t ref : c.refs) {
                if (ref & kLocalRef) {
                    *out++ = uint32_t(v0 + (ref & ~kLocalRef));
                    continue;
                }
                const int64_t owner = b + ownerStep[(ref >> kOwnerShift) & 7u];
                const uint32_t local = ref & ((1u << kOwnerShift) - 1u);
                const Chunk& oc = mChunks[size_t(owner)];
                CORRODE_ASSERT(local < oc.edgeVertex.size(), "edge vertex owned by a meshed brick");
                *out++ = uint32_t(mVertexStart[size_t(owner)] + oc.edgeVertex[local]);
            }
        }
    });
}

}  // namespace corrode
