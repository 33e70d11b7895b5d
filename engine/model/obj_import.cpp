#include "model/obj_import.h"

#include <algorithm>
#include <cctype>
#include <cerrno>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <sstream>
#include <unordered_map>

#include "core/file_check.h"
#include "core/parallel.h"

namespace corrode {
namespace {

// Slices per parallel chunk of the distance and sign passes (fixed: results never depend on
// the thread count, and each chunk writes only its own slices).
constexpr int64_t kSlabSlices = 4;
// Hostile input (issue 28): the largest OBJ file read (a mesh of ~10M triangles), and the
// largest vertex coordinate accepted (m; the scene's positions stay within 1e4 m as well).
constexpr int64_t kMaxObjFileBytes = int64_t(1) << 30;
constexpr float kMaxObjCoordinate = 1.0e4f;

bool readFile(const std::string& path, std::string* text, std::string* error) {
    std::string reason;
    if (readRegularFile(path, kMaxObjFileBytes, "an OBJ file", text, &reason)) return true;
    *error = "cannot open OBJ file '" + path + "': " + reason;
    return false;
}

// A line or token for a message: printable ASCII as it is, other bytes as \xNN (a binary file
// must not write raw bytes to the terminal), at most 80 characters.
std::string printable(const std::string& text) {
    std::string out;
    for (unsigned char ch : text) {
        if (out.size() >= 80) {
            out += "...";
            break;
        }
        if (ch >= 0x20 && ch < 0x7f) {
            out += char(ch);
        } else {
            char buf[8];
            std::snprintf(buf, sizeof buf, "\\x%02x", ch);
            out += buf;
        }
    }
    return out;
}

bool parseFloat(const std::string& tok, float* out) {
    const char* s = tok.c_str();
    char* end = nullptr;
    errno = 0;
    const float v = std::strtof(s, &end);
    if (end == s || *end != '\0' || !std::isfinite(v)) return false;
    *out = v;
    return true;
}

// Position index of a face corner `i`, `i/t`, `i//n` or `i/t/n` (1-based, or negative).
bool parseCorner(const std::string& tok, long* out) {
    const size_t slash = tok.find('/');
    const std::string head = tok.substr(0, slash);
    if (head.empty()) return false;
    const char* s = head.c_str();
    char* end = nullptr;
    errno = 0;
    const long v = std::strtol(s, &end, 10);
    if (end == s || *end != '\0' || errno == ERANGE || v == 0) return false;
    if (slash != std::string::npos) {
        // The rest must be digits, signs and slashes (texture / normal indices, unused).
        for (size_t c = slash; c < tok.size(); ++c)
            if (!(std::isdigit(static_cast<unsigned char>(tok[c])) || tok[c] == '/' || tok[c] == '-'))
                return false;
    }
    *out = v;
    return true;
}

bool ignoredKeyword(const std::string& k) {
    static const char* kIgnored[] = {"vt",    "vn",     "vp",     "o",        "g",        "s",
                                     "usemtl", "mtllib", "l",      "p",        "cstype",   "deg",
                                     "bmat",  "step",   "curv",   "curv2",    "surf",     "parm",
                                     "trim",  "hole",   "scrv",   "sp",       "end",      "con",
                                     "mg",    "lod",    "bevel",  "c_interp", "d_interp", "usemap",
                                     "maplib", "shadow_obj", "trace_obj", "ctech", "stech", "call",
                                     "csh"};
    for (const char* i : kIgnored)
        if (k == i) return true;
    return false;
}

struct PositionKey {
    uint32_t x, y, z;
    bool operator==(const PositionKey& o) const { return x == o.x && y == o.y && z == o.z; }
};
struct PositionHash {
    size_t operator()(const PositionKey& k) const {
        uint64_t h = k.x * 0x9E3779B97F4A7C15ull;
        h ^= (h >> 29) + k.y * 0xBF58476D1CE4E5B9ull;
        h ^= (h >> 31) + k.z * 0x94D049BB133111EBull;
        return size_t(h ^ (h >> 32));
    }
};
PositionKey keyOf(const Vec3& p) {
    PositionKey k;
    const float x = p.x + 0.0f, y = p.y + 0.0f, z = p.z + 0.0f;  // -0 welds with +0
    std::memcpy(&k.x, &x, 4);
    std::memcpy(&k.y, &y, 4);
    std::memcpy(&k.z, &z, 4);
    return k;
}

// Closest distance from p to triangle abc (Ericson, Real-Time Collision Detection, 5.1.5).
float pointTriangleDistance(const Vec3& p, const Vec3& a, const Vec3& b, const Vec3& c) {
    const Vec3 ab = b - a, ac = c - a, ap = p - a;
    const float d1 = glm::dot(ab, ap), d2 = glm::dot(ac, ap);
    if (d1 <= 0.0f && d2 <= 0.0f) return glm::length(ap);
    const Vec3 bp = p - b;
    const float d3 = glm::dot(ab, bp), d4 = glm::dot(ac, bp);
    if (d3 >= 0.0f && d4 <= d3) return glm::length(bp);
    const float vc = d1 * d4 - d3 * d2;
    if (vc <= 0.0f && d1 >= 0.0f && d3 <= 0.0f) {
        const float v = d1 / (d1 - d3);
        return glm::length(ap - v * ab);
    }
    const Vec3 cp = p - c;
    const float d5 = glm::dot(ab, cp), d6 = glm::dot(ac, cp);
    if (d6 >= 0.0f && d5 <= d6) return glm::length(cp);
    const float vb = d5 * d2 - d1 * d6;
    if (vb <= 0.0f && d2 >= 0.0f && d6 <= 0.0f) {
        const float w = d2 / (d2 - d6);
        return glm::length(ap - w * ac);
    }
    const float va = d3 * d6 - d5 * d4;
    if (va <= 0.0f && (d4 - d3) >= 0.0f && (d5 - d6) >= 0.0f) {
        const float w = (d4 - d3) / ((d4 - d3) + (d5 - d6));
        return glm::length(p - (b + w * (c - b)));
    }
    const float denom = 1.0f / (va + vb + vc);
    const float v = vb * denom, w = vc * denom;
    return glm::length(p - (a + ab * v + ac * w));
}

// 2D edge function in the (y, z) plane: (v - u) x (p - u), positive when p is left of u -> v.
// Always evaluated from the lower-indexed vertex, then negated if needed, so the two triangles
// sharing an edge get exactly opposite values (no point is on both sides by rounding).
double edgeFunction(const std::vector<Vec3>& pos, uint32_t u, uint32_t v, double py, double pz) {
    const bool flip = u > v;
    if (flip) std::swap(u, v);
    const Vec3& U = pos[u];
    const Vec3& V = pos[v];
    const double e = (double(V.y) - double(U.y)) * (pz - double(U.z)) -
                     (double(V.z) - double(U.z)) * (py - double(U.y));
    return flip ? -e : e;
}

// Tie rule for a point exactly on an edge with direction d (in the triangle's counter-clockwise
// order): exactly one of d and -d passes, so a shared edge belongs to one triangle, and around a
// vertex exactly one triangle of a fan takes the vertex.
bool takesEdge(double dy, double dz) { return dy > 0.0 || (dy == 0.0 && dz < 0.0); }

// x where the +x ray through (y, z) crosses triangle t, when it does (with the tie rule).
bool rayCrossing(const ObjMesh& m, const glm::uvec3& t, double y, double z, double* x) {
    const std::vector<Vec3>& pos = m.positions;
    const Vec3 &A = pos[t.x], &B = pos[t.y], &C = pos[t.z];
    const double area = (double(B.y) - A.y) * (double(C.z) - A.z) - (double(B.z) - A.z) * (double(C.y) - A.y);
    if (area == 0.0) return false;  // parallel to the ray
    const double s = area > 0.0 ? 1.0 : -1.0;
    // Edge opposite each vertex, oriented counter-clockwise: for area < 0 the order reverses.
    const double e0 = s * edgeFunction(pos, t.y, t.z, y, z);  // opposite A: B -> C
    const double e1 = s * edgeFunction(pos, t.z, t.x, y, z);  // opposite B: C -> A
    const double e2 = s * edgeFunction(pos, t.x, t.y, y, z);  // opposite C: A -> B
    auto takes = [&](double e, const Vec3& from, const Vec3& to) {
        if (e > 0.0) return true;
        if (e < 0.0) return false;
        return takesEdge(s * (double(to.y) - from.y), s * (double(to.z) - from.z));
    };
    if (!takes(e0, B, C) || !takes(e1, C, A) || !takes(e2, A, B)) return false;
    const double sum = e0 + e1 + e2;
    if (!(sum > 0.0)) return false;
    *x = (e0 * A.x + e1 * B.x + e2 * C.x) / sum;
    return true;
}

}  // namespace

ObjResult loadObj(const std::string& path, ObjMesh* mesh) {
    ObjResult r;
    *mesh = ObjMesh{};
    std::string text;
    if (!readFile(path, &text, &r.error)) return r;

    std::vector<Vec3> raw;
    std::vector<long> corners;  // resolved 0-based indices of the current polygon
    struct Tri {
        long v[3];
        int line;
    };
    std::vector<Tri> tris;
    std::vector<std::string> tok;
    auto fail = [&](int line, const std::string& msg) {
        std::ostringstream e;
        e << path << ":" << line << ": " << msg;
        r.error = e.str();
        return r;
    };

    size_t pos = text.compare(0, 3, "\xEF\xBB\xBF") == 0 ? 3 : 0;  // skip a UTF-8 byte order mark
    int lineNo = 0;
    while (pos < text.size()) {
        size_t end = text.find('\n', pos);
        if (end == std::string::npos) end = text.size();
        std::string line = text.substr(pos, end - pos);
        pos = end + 1;
        ++lineNo;
        if (const size_t hash = line.find('#'); hash != std::string::npos) line.resize(hash);
        tok.clear();
        {
            size_t i = 0;
            while (i < line.size()) {
                while (i < line.size() && std::isspace(static_cast<unsigned char>(line[i]))) ++i;
                if (i >= line.size()) break;
                const size_t j0 = i;
                while (i < line.size() && !std::isspace(static_cast<unsigned char>(line[i]))) ++i;
                tok.push_back(line.substr(j0, i - j0));
            }
        }
        if (tok.empty()) continue;
        const std::string& key = tok[0];
        if (key == "v") {
            Vec3 p;
            if (tok.size() < 4 || !parseFloat(tok[1], &p.x) || !parseFloat(tok[2], &p.y) ||
                !parseFloat(tok[3], &p.z))
                return fail(lineNo, "malformed vertex line (expected 'v x y z' with three finite numbers): '" + printable(line) + "'");
            if (!(std::abs(p.x) <= kMaxObjCoordinate && std::abs(p.y) <= kMaxObjCoordinate &&
                  std::abs(p.z) <= kMaxObjCoordinate))
                return fail(lineNo, "vertex coordinate beyond +-1e4 m: '" + printable(line) + "'");
            raw.push_back(p);
        } else if (key == "f") {
            if (tok.size() < 4)
                return fail(lineNo, "malformed face line (a face needs at least 3 vertices): '" + printable(line) + "'");
            corners.clear();
            for (size_t c = 1; c < tok.size(); ++c) {
                long v;
                if (!parseCorner(tok[c], &v))
                    return fail(lineNo, "malformed face vertex '" + printable(tok[c]) + "' (expected i, i/t, i//n or i/t/n with a non-zero integer i)");
                if (v < 0) {
                    const long resolved = long(raw.size()) + v;
                    if (resolved < 0)
                        return fail(lineNo, "vertex index " + std::to_string(v) + " out of range (" +
                                                std::to_string(raw.size()) + " vertices so far)");
                    corners.push_back(resolved);
                } else {
                    corners.push_back(v - 1);
                }
            }
            for (size_t c = 1; c + 1 < corners.size(); ++c)  // fan triangulation
                tris.push_back(Tri{{corners[0], corners[c], corners[c + 1]}, lineNo});
        } else if (!ignoredKeyword(key)) {
            return fail(lineNo, "malformed line: unknown statement '" + printable(key) + "'");
        }
    }
    r.fileVertices = int64_t(raw.size());
    if (tris.empty()) {
        r.error = path + ": no faces (an OBJ solid needs 'f' lines)";
        return r;
    }
    for (const Tri& t : tris)
        for (long v : t.v)
            if (v >= long(raw.size()))
                return fail(t.line, "vertex index " + std::to_string(v + 1) + " out of range (file has " +
                                        std::to_string(raw.size()) + " vertices)");

    // Weld identical positions.
    std::vector<uint32_t> remap(raw.size());
    std::unordered_map<PositionKey, uint32_t, PositionHash> seen;
    seen.reserve(raw.size());
    ObjMesh m;
    for (size_t i = 0; i < raw.size(); ++i) {
        auto [it, inserted] = seen.emplace(keyOf(raw[i]), uint32_t(m.positions.size()));
        if (inserted) m.positions.push_back(raw[i]);
        remap[i] = it->second;
    }
    r.weldedVertices = int64_t(m.positions.size());
    m.triangles.reserve(tris.size());
    for (const Tri& t : tris) {
        const glm::uvec3 tri(remap[size_t(t.v[0])], remap[size_t(t.v[1])], remap[size_t(t.v[2])]);
        if (tri.x == tri.y || tri.y == tri.z || tri.z == tri.x) {
            ++r.degenerateTriangles;
            continue;
        }
        m.triangles.push_back(tri);
        m.bounds.expand(m.positions[tri.x]);
        m.bounds.expand(m.positions[tri.y]);
        m.bounds.expand(m.positions[tri.z]);
    }
    if (m.triangles.empty()) {
        r.error = path + ": no triangles left (every face repeats a vertex)";
        return r;
    }

    // Edge use: sorted (edge key, direction) pairs.
    std::vector<uint64_t> edges;
    edges.reserve(m.triangles.size() * 3);
    for (const glm::uvec3& t : m.triangles)
        for (int e = 0; e < 3; ++e) {
            const uint32_t a = t[e], b = t[(e + 1) % 3];
            const uint64_t lo = std::min(a, b), hi = std::max(a, b);
            edges.push_back(((lo << 31 | hi) << 1) | (a < b ? 1u : 0u));
        }
    std::sort(edges.begin(), edges.end());
    int64_t boundary = 0, nonManifold = 0;
    for (size_t i = 0; i < edges.size();) {
        size_t j = i;
        int forward = 0;
        while (j < edges.size() && (edges[j] >> 1) == (edges[i] >> 1)) forward += int(edges[j++] & 1);
        const size_t uses = j - i;
        if (uses == 1) ++boundary;
        else if (uses > 2) ++nonManifold;
        else if (forward != 1) ++r.misorientedEdges;
        i = j;
    }
    if (boundary > 0 || nonManifold > 0) {
        std::ostringstream e;
        e << path << ": ";
        if (boundary > 0)
            e << "open mesh: " << boundary << " boundary edge" << (boundary == 1 ? "" : "s")
              << " (edges used by one triangle); a closed surface is needed to tell inside from outside";
        if (boundary > 0 && nonManifold > 0) e << "; and ";
        if (nonManifold > 0)
            e << "non-manifold mesh: " << nonManifold << " edge" << (nonManifold == 1 ? "" : "s")
              << " shared by more than two triangles";
        r.error = e.str();
        return r;
    }
    // A closed surface that encloses nothing (flat, or folded onto itself) has no inside: it
    // would make a body with no cell inside it (issue 28). The signed volume is exact for a
    // consistently oriented mesh; with misoriented edges the scene loader's inside-cell check
    // still catches it.
    if (r.misorientedEdges == 0) {
        double volume = 0.0;
        for (const glm::uvec3& t : m.triangles) {
            const glm::dvec3 a(m.positions[t.x]), b(m.positions[t.y]), c(m.positions[t.z]);
            volume += glm::dot(a, glm::cross(b, c)) / 6.0;
        }
        const double diag = glm::length(glm::dvec3(m.bounds.max) - glm::dvec3(m.bounds.min));
        if (!(std::abs(volume) > 1e-9 * diag * diag * diag)) {
            std::ostringstream e;
            e << path << ": the closed mesh encloses no volume (" << volume
              << " m^3: flat or folded onto itself); a solid needs an inside";
            r.error = e.str();
            return r;
        }
    }
    r.triangles = int64_t(m.triangles.size());
    r.ok = true;
    *mesh = std::move(m);
    return r;
}

void meshToLevelSet(const ObjMesh& mesh, const GridShape& shape, float bandCells, LevelSet* out,
                    ObjResult* result) {
    out->reset(shape, bandCells);  // phi = +bandWidth everywhere: "far" unsigned distance
    const float w = out->bandWidth();
    const float h = shape.spacing;
    ScalarGrid& phi = out->phi;
    const Vec3i n = shape.size;

    struct TriInfo {
        Vec3 lo, hi;     // bounds
        Vec3 normal;     // unit normal (zero for a degenerate triangle)
        Vec3 centre;     // of a bounding sphere
        float radius;    // of that sphere
    };
    std::vector<TriInfo> info(mesh.triangles.size());
    parallelFor(0, int64_t(info.size()), 4096, [&](int64_t b, int64_t e) {
        for (int64_t t = b; t < e; ++t) {
            const glm::uvec3& tri = mesh.triangles[size_t(t)];
            const Vec3 &A = mesh.positions[tri.x], &B = mesh.positions[tri.y], &C = mesh.positions[tri.z];
            TriInfo& ti = info[size_t(t)];
            ti.lo = glm::min(A, glm::min(B, C));
            ti.hi = glm::max(A, glm::max(B, C));
            const Vec3 nrm = glm::cross(B - A, C - A);
            const float len = glm::length(nrm);
            ti.normal = len > 0.0f ? nrm / len : Vec3(0.0f);
            ti.centre = (A + B + C) / 3.0f;
            ti.radius = std::sqrt(std::max(glm::dot(A - ti.centre, A - ti.centre),
                                           std::max(glm::dot(B - ti.centre, B - ti.centre),
                                                    glm::dot(C - ti.centre, C - ti.centre)))) *
                        (1.0f + 1e-6f);
        }
    });

    // Triangles by z chunk: those whose band-padded z range reaches the chunk's slices.
    const int64_t chunks = (n.z + kSlabSlices - 1) / kSlabSlices;
    std::vector<std::vector<uint32_t>> chunkTris(static_cast<size_t>(chunks));
    for (size_t t = 0; t < info.size(); ++t) {
        const int ka = std::max(0, int(std::ceil(shape.toIndex(info[t].lo - w).z)));
        const int kb = std::min(n.z - 1, int(std::floor(shape.toIndex(info[t].hi + w).z)));
        if (ka > kb) continue;
        for (int64_t c = ka / kSlabSlices; c <= kb / kSlabSlices; ++c) chunkTris[size_t(c)].push_back(uint32_t(t));
    }

    const int64_t odd = parallelReduce<int64_t>(
        0, chunks, 1, 0,
        [&](int64_t c0, int64_t c1) {
            int64_t oddRows = 0;
            std::vector<std::pair<int64_t, double>> crossings;  // (row, x)
            for (int64_t c = c0; c < c1; ++c) {
                const int k0 = int(c * kSlabSlices), k1 = int(std::min<int64_t>(n.z, (c + 1) * kSlabSlices));
                const std::vector<uint32_t>& tris = chunkTris[size_t(c)];

                // Unsigned distance within the band: the cells of each triangle's band-padded
                // bounding sphere, this slab only, skipping cells whose current distance is
                // already below the sphere's or the plane's.
                for (uint32_t t : tris) {
                    const TriInfo& ti = info[t];
                    const float reach = w + ti.radius;
                    const Vec3 ilo = glm::ceil(shape.toIndex(ti.centre - reach));
                    const Vec3 ihi = glm::floor(shape.toIndex(ti.centre + reach));
                    const int ja = std::max(0, int(ilo.y)), jb = std::min(n.y - 1, int(ihi.y));
                    const int ka = std::max(k0, int(ilo.z)), kb = std::min(k1 - 1, int(ihi.z));
                    const glm::uvec3& tri = mesh.triangles[t];
                    const Vec3 &A = mesh.positions[tri.x], &B = mesh.positions[tri.y], &C = mesh.positions[tri.z];
                    for (int k = ka; k <= kb; ++k)
                        for (int j = ja; j <= jb; ++j) {
                            const Vec3 row = shape.cellCenter(0, j, k);
                            const float dy = row.y - ti.centre.y, dz = row.z - ti.centre.z;
                            const float span2 = reach * reach - dy * dy - dz * dz;
                            if (span2 < 0.0f) continue;
                            const float span = std::sqrt(span2);
                            const int ia = std::max(0, int(std::ceil(shape.toIndex(Vec3(ti.centre.x - span)).x)));
                            const int ib = std::min(n.x - 1, int(std::floor(shape.toIndex(Vec3(ti.centre.x + span)).x)));
                            float* drow = &phi[phi.index(0, j, k)];
                            for (int i = ia; i <= ib; ++i) {
                                float& d = drow[i];
                                const Vec3 p(shape.origin.x + (float(i) + 0.5f) * h, row.y, row.z);
                                const Vec3 pc = p - ti.centre;
                                const float far = d + ti.radius;
                                if (glm::dot(pc, pc) >= far * far) continue;  // sphere is farther
                                if (std::abs(glm::dot(p - A, ti.normal)) >= d) continue;  // plane is
                                d = std::min(d, pointTriangleDistance(p, A, B, C));
                            }
                        }
                }

                // Sign: parity of +x ray crossings through each row of cell centres. Each
                // triangle is tested against the rows its (y, z) bounds cover.
                crossings.clear();
                for (uint32_t t : tris) {
                    const TriInfo& ti = info[t];
                    const Vec3 ilo = glm::ceil(shape.toIndex(ti.lo));
                    const Vec3 ihi = glm::floor(shape.toIndex(ti.hi));
                    const int ja = std::max(0, int(ilo.y)), jb = std::min(n.y - 1, int(ihi.y));
                    const int ka = std::max(k0, int(ilo.z)), kb = std::min(k1 - 1, int(ihi.z));
                    for (int k = ka; k <= kb; ++k)
                        for (int j = ja; j <= jb; ++j) {
                            const Vec3 rc = shape.cellCenter(0, j, k);
                            const double y = rc.y, z = rc.z;
                            if (y < ti.lo.y || y > ti.hi.y || z < ti.lo.z || z > ti.hi.z) continue;
                            double x;
                            if (rayCrossing(mesh, mesh.triangles[t], y, z, &x))
                                crossings.emplace_back(j + int64_t(n.y) * k, x);
                        }
                }
                std::sort(crossings.begin(), crossings.end());
                size_t next = 0;
                for (int k = k0; k < k1; ++k)
                    for (int j = 0; j < n.y; ++j) {
                        const int64_t row = j + int64_t(n.y) * k;
                        while (next < crossings.size() && crossings[next].first < row) ++next;
                        size_t end = next;
                        while (end < crossings.size() && crossings[end].first == row) ++end;
                        if ((end - next) % 2 == 1) ++oddRows;
                        float* drow = &phi[phi.index(0, j, k)];
                        size_t passed = next;
                        for (int i = 0; i < n.x; ++i) {
                            const double x = double(shape.origin.x) + (i + 0.5) * double(h);
                            while (passed < end && crossings[passed].second < x) ++passed;
                            if ((passed - next) % 2 == 1) drow[i] = -drow[i];
                        }
                        next = end;
                    }
            }
            return oddRows;
        },
        [](int64_t a, int64_t b) { return a + b; });

    out->updateActiveBricks();
    if (result) result->oddCrossingRows = odd;
}

ObjResult importObj(const std::string& path, const GridShape& shape, float bandCells,
                    LevelSet* out) {
    ObjMesh mesh;
    ObjResult r = loadObj(path, &mesh);
    if (!r.ok) return r;
    meshToLevelSet(mesh, shape, bandCells, out, &r);
    return r;
}

}  // namespace corrode
