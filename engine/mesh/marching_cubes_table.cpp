#include "mesh/marching_cubes_table.h"

#include "core/assert.h"

namespace corrode::mc {
namespace {

int cornerOffset(int c, int axis) { return (c >> axis) & 1; }

int popcount6(int bits) {
    int n = 0;
    for (int f = 0; f < 6; ++f) n += (bits >> f) & 1;
    return n;
}

}  // namespace

int edgeCorner(int e, int end) {
    const int a = e / 4;
    const int b1 = a == 0 ? 1 : 0;  // the other two axes in increasing order
    const int b2 = a == 2 ? 1 : 2;
    return (end << a) | ((e & 1) << b1) | (((e >> 1) & 1) << b2);
}

int faceCorner(int f, int k) {
    const int a = f / 2, side = f & 1;
    const int b = (a + 1) % 3, c = (a + 2) % 3;  // e_b x e_c = e_a
    // Seen from outside: on the max side the normal is +e_a and (b, c) is a right-handed frame;
    // on the min side the order is mirrored.
    static const int kMax[4][2] = {{0, 0}, {1, 0}, {1, 1}, {0, 1}};
    static const int kMin[4][2] = {{0, 0}, {0, 1}, {1, 1}, {1, 0}};
    const int* uv = side ? kMax[k] : kMin[k];
    return (side << a) | (uv[0] << b) | (uv[1] << c);
}

void edgeFaces(int e, int* f0, int* f1) {
    const int a = e / 4;
    const int b1 = a == 0 ? 1 : 0;
    const int b2 = a == 2 ? 1 : 2;
    *f0 = 2 * b1 + (e & 1);
    *f1 = 2 * b2 + ((e >> 1) & 1);
}

int edgeBetween(int c0, int c1) {
    const int diff = c0 ^ c1;
    CORRODE_ASSERT(diff == 1 || diff == 2 || diff == 4, "corners must share an edge");
    const int a = diff == 1 ? 0 : diff == 2 ? 1 : 2;
    const int b1 = a == 0 ? 1 : 0;
    const int b2 = a == 2 ? 1 : 2;
    return 4 * a + cornerOffset(c0, b1) + 2 * cornerOffset(c0, b2);
}

CaseEntry buildCaseEntry(int caseIndex, int connectedFaces) {
    auto inside = [&](int c) { return (caseIndex >> c) & 1; };
    // next[e]: the crossed edge that the directed segment starting at edge e ends on.
    int next[12];
    int incoming[12];
    for (int e = 0; e < 12; ++e) next[e] = incoming[e] = -1;
    auto link = [&](int from, int to) {
        CORRODE_ASSERT(next[from] < 0 && incoming[to] < 0, "marching-cubes loop is not simple");
        next[from] = to;
        incoming[to] = from;
    };
    for (int f = 0; f < 6; ++f) {
        int corner[4], edge[4];
        for (int k = 0; k < 4; ++k) corner[k] = faceCorner(f, k);
        for (int k = 0; k < 4; ++k) edge[k] = edgeBetween(corner[k], corner[(k + 1) % 4]);
        // Edge k enters the inside when corner k is outside and corner k+1 inside; walking the
        // face counter-clockwise, inside corners then lie to the right of each segment.
        int crossings = 0;
        for (int k = 0; k < 4; ++k) crossings += inside(corner[k]) != inside(corner[(k + 1) % 4]);
        if (crossings == 2) {
            int enter = -1, leave = -1;
            for (int k = 0; k < 4; ++k) {
                const bool in0 = inside(corner[k]), in1 = inside(corner[(k + 1) % 4]);
                if (!in0 && in1) enter = k;
                if (in0 && !in1) leave = k;
            }
            link(edge[enter], edge[leave]);
        } else if (crossings == 4) {
            const bool connected = (connectedFaces >> f) & 1;
            for (int k = 0; k < 4; ++k) {
                if (inside(corner[k]) || !inside(corner[(k + 1) % 4])) continue;
                // Separated: cut off inside corner k+1 (leave by the next edge). Connected: cut
                // off outside corner k (leave by the previous edge).
                link(edge[k], edge[connected ? (k + 3) % 4 : (k + 1) % 4]);
            }
        }
    }

    CaseEntry entry;
    auto addTriangle = [&](int a, int b, int c) {
        CORRODE_ASSERT(entry.triangleCount < kMaxTriangles, "too many triangles in a case");
        uint8_t* t = entry.triangles + 3 * entry.triangleCount++;
        t[0] = uint8_t(a);
        t[1] = uint8_t(b);
        t[2] = uint8_t(c);
    };
    auto shareFace = [](int e0, int e1) {
        int a0, a1, b0, b1;
        edgeFaces(e0, &a0, &a1);
        edgeFaces(e1, &b0, &b1);
        return a0 == b0 || a0 == b1 || a1 == b0 || a1 == b1;
    };
    bool visited[12] = {};
    for (int start = 0; start < 12; ++start) {
        if (next[start] < 0 || visited[start]) continue;
        int loop[12], n = 0;
        for (int e = start; !visited[e]; e = next[e]) {
            CORRODE_ASSERT(next[e] >= 0, "open marching-cubes loop");
            visited[e] = true;
            loop[n++] = e;
        }
        CORRODE_ASSERT(n >= 3, "degenerate marching-cubes loop");
        // A fan from apex a draws diagonals from loop[a] to every non-adjacent vertex.
        int apex = -1;
        for (int a = 0; a < n && apex < 0; ++a) {
            bool ok = true;
            for (int j = 2; j < n - 1 && ok; ++j) ok = !shareFace(loop[a], loop[(a + j) % n]);
            if (ok) apex = a;
        }
        if (apex >= 0) {
            for (int j = 1; j + 1 < n; ++j)
                addTriangle(loop[apex], loop[(apex + j) % n], loop[(apex + j + 1) % n]);
        } else {
            CORRODE_ASSERT(entry.centroidCount < kMaxCentroids, "too many centroids in a case");
            const int slot = kCentroidSlot + entry.centroidCount;
            uint16_t mask = 0;
            for (int j = 0; j < n; ++j) mask = uint16_t(mask | (1u << loop[j]));
            entry.centroidEdges[entry.centroidCount++] = mask;
            for (int j = 0; j < n; ++j) addTriangle(slot, loop[j], loop[(j + 1) % n]);
        }
    }
    return entry;
}

const CaseTable& caseTable() {
    static const CaseTable table = [] {
        CaseTable t;
        for (int c = 0; c < 256; ++c) {
            int ambiguous = 0;
            for (int f = 0; f < 6; ++f) {
                const int c0 = faceCorner(f, 0), c1 = faceCorner(f, 1);
                const int c2 = faceCorner(f, 2), c3 = faceCorner(f, 3);
                const int s0 = (c >> c0) & 1, s1 = (c >> c1) & 1;
                const int s2 = (c >> c2) & 1, s3 = (c >> c3) & 1;
                if (s0 == s2 && s1 == s3 && s0 != s1) ambiguous |= 1 << f;
            }
            t.ambiguousFaces[c] = uint8_t(ambiguous);
            t.offset[c] = uint32_t(t.entries.size());
            const int k = popcount6(ambiguous);
            for (int packed = 0; packed < (1 << k); ++packed) {
                // Spread the packed bits over the ambiguous faces, in face order.
                int connected = 0, r = 0;
                for (int f = 0; f < 6; ++f)
                    if ((ambiguous >> f) & 1) connected |= ((packed >> r++) & 1) << f;
                t.entries.push_back(buildCaseEntry(c, connected));
            }
        }
        return t;
    }();
    return table;
}

}  // namespace corrode::mc
