#include "model/sdf.h"

#include <algorithm>
#include <cmath>
#include <sstream>

#include "core/assert.h"
#include "grid/transform.h"

namespace corrode {
namespace {

float maxComponent(const Vec3& v) { return std::max(v.x, std::max(v.y, v.z)); }
bool finite3(const Vec3& v) { return std::isfinite(v.x) && std::isfinite(v.y) && std::isfinite(v.z); }
int childCount(SdfKind k) {
    switch (k) {
        case SdfKind::Union:
        case SdfKind::Difference:
        case SdfKind::Intersection:
        case SdfKind::SmoothUnion: return 2;
        case SdfKind::Translate:
        case SdfKind::Rotate:
        case SdfKind::Scale: return 1;
        default: return 0;
    }
}

// Axis-aligned box of the 8 corners of b mapped by f (used for rotations).
template <class F>
Aabb mapCorners(const Aabb& b, const F& f) {
    if (b.empty() || !b.finite()) return b.empty() ? b : Aabb::everything();
    Aabb out;
    mapBoxCorners(b.min, b.max, f, &out.min, &out.max);
    return out;
}

}  // namespace

std::string validateSdfNode(const SdfNode& n, int32_t index) {
    std::ostringstream e;
    auto positive = [&](float v, const char* field) {
        if (!(std::isfinite(v) && v > 0.0f)) e << field << " must be a positive finite number (got " << v << ")";
    };
    switch (n.kind) {
        case SdfKind::Sphere: positive(n.radius, "radius"); break;
        case SdfKind::Box:
            if (!finite3(n.vec) || !(n.vec.x > 0 && n.vec.y > 0 && n.vec.z > 0))
                e << "half extents must be positive and finite";
            break;
        case SdfKind::RoundBox:
            if (!finite3(n.vec) || !(n.vec.x > 0 && n.vec.y > 0 && n.vec.z > 0))
                e << "half extents must be positive and finite";
            else if (!(std::isfinite(n.radius) && n.radius >= 0.0f &&
                       n.radius <= std::min(n.vec.x, std::min(n.vec.y, n.vec.z))))
                e << "rounding must be in [0, smallest half extent]";
            break;
        case SdfKind::Cylinder:
            positive(n.radius, "radius");
            if (e.tellp() == 0) positive(n.height, "half height");
            break;
        case SdfKind::Capsule:
            if (!finite3(n.vec) || !finite3(n.vec2)) e << "end points must be finite";
            else positive(n.radius, "radius");
            break;
        case SdfKind::Torus:
            positive(n.height, "major radius");
            if (e.tellp() == 0) positive(n.radius, "minor radius");
            break;
        case SdfKind::Plane:
            if (!finite3(n.vec) || std::abs(glm::length(n.vec) - 1.0f) > 1e-4f)
                e << "normal must be a unit vector";
            else if (!std::isfinite(n.height)) e << "offset must be finite";
            break;
        case SdfKind::Union:
        case SdfKind::Difference:
        case SdfKind::Intersection: break;
        case SdfKind::SmoothUnion: positive(n.radius, "blend radius"); break;
        case SdfKind::Translate:
            if (!finite3(n.vec)) e << "translation must be finite";
            break;
        case SdfKind::Rotate: {
            const float len = std::sqrt(n.rotation.w * n.rotation.w + n.rotation.x * n.rotation.x +
                                        n.rotation.y * n.rotation.y + n.rotation.z * n.rotation.z);
            if (!std::isfinite(len) || std::abs(len - 1.0f) > 1e-4f)
                e << "rotation must be a unit quaternion";
            break;
        }
        case SdfKind::Scale: positive(n.height, "scale factor"); break;
        default: e << "unknown kind " << int(n.kind); break;
    }
    if (e.tellp() == 0) {
        const int children = childCount(n.kind);
        const int32_t kids[2] = {n.a, n.b};
        for (int c = 0; c < children; ++c)
            if (kids[c] < 0 || kids[c] >= index)
                e << "child " << (c == 0 ? "a" : "b") << " = " << kids[c]
                  << " must index an earlier node (0.." << index - 1 << ")";
    }
    return e.str();
}

std::optional<Sdf> Sdf::fromNodes(std::vector<SdfNode> nodes, std::string* error) {
    for (size_t i = 0; i < nodes.size(); ++i) {
        const std::string msg = validateSdfNode(nodes[i], int32_t(i));
        if (!msg.empty()) {
            if (error) *error = "sdf node " + std::to_string(i) + ": " + msg;
            return std::nullopt;
        }
    }
    Sdf s;
    s.mNodes = std::move(nodes);
    std::vector<Aabb> bounds(s.mNodes.size());
    for (size_t i = 0; i < s.mNodes.size(); ++i) {
        const SdfNode& n = s.mNodes[i];
        bounds[i] = nodeBounds(n, n.a >= 0 ? bounds[size_t(n.a)] : Aabb{},
                               n.b >= 0 ? bounds[size_t(n.b)] : Aabb{});
    }
    if (!bounds.empty()) s.mBounds = bounds.back();
    if (error) error->clear();
    return s;
}

Sdf Sdf::primitive(const SdfNode& node) {
    const std::string msg = validateSdfNode(node, 0);
    CORRODE_ASSERT(msg.empty() && childCount(node.kind) == 0, msg.c_str());
    Sdf s;
    s.mNodes.push_back(node);
    s.mNodes.back().a = s.mNodes.back().b = -1;
    s.mBounds = nodeBounds(node, Aabb{}, Aabb{});
    return s;
}

Sdf Sdf::combine(SdfKind kind, const Sdf& a, const Sdf& b, float radius) {
    CORRODE_ASSERT(childCount(kind) == 2, "combine needs a CSG kind");
    CORRODE_ASSERT(!a.empty() && !b.empty(), "CSG of an empty shape");
    Sdf s;
    s.mNodes.reserve(a.mNodes.size() + b.mNodes.size() + 1);
    s.mNodes = a.mNodes;
    const int32_t offset = int32_t(a.mNodes.size());
    for (SdfNode n : b.mNodes) {
        if (n.a >= 0) n.a += offset;
        if (n.b >= 0) n.b += offset;
        s.mNodes.push_back(n);
    }
    SdfNode root;
    root.kind = kind;
    root.radius = radius;
    root.a = offset - 1;
    root.b = int32_t(s.mNodes.size()) - 1;
    const std::string msg = validateSdfNode(root, int32_t(s.mNodes.size()));
    CORRODE_ASSERT(msg.empty(), msg.c_str());
    s.mNodes.push_back(root);
    s.mBounds = nodeBounds(root, a.mBounds, b.mBounds);
    return s;
}

Sdf Sdf::transform(const SdfNode& node, const Sdf& child) {
    CORRODE_ASSERT(childCount(node.kind) == 1, "transform needs a transform kind");
    CORRODE_ASSERT(!child.empty(), "transform of an empty shape");
    Sdf s = child;
    SdfNode root = node;
    root.a = int32_t(s.mNodes.size()) - 1;
    root.b = -1;
    const std::string msg = validateSdfNode(root, int32_t(s.mNodes.size()));
    CORRODE_ASSERT(msg.empty(), msg.c_str());
    s.mNodes.push_back(root);
    s.mBounds = nodeBounds(root, child.mBounds, Aabb{});
    return s;
}

float Sdf::evalNode(int32_t i, const Vec3& p) const {
    const SdfNode& n = mNodes[size_t(i)];
    switch (n.kind) {
        case SdfKind::Sphere: return glm::length(p) - n.radius;
        case SdfKind::Box: {
            const Vec3 q = glm::abs(p) - n.vec;
            return glm::length(glm::max(q, Vec3(0.0f))) + std::min(maxComponent(q), 0.0f);
        }
        case SdfKind::RoundBox: {
            // A box shrunk by r, then inflated by r: exact for the rounded box.
            const Vec3 q = glm::abs(p) - n.vec + n.radius;
            return glm::length(glm::max(q, Vec3(0.0f))) + std::min(maxComponent(q), 0.0f) -
                   n.radius;
        }
        case SdfKind::Cylinder: {
            const glm::vec2 d = glm::abs(glm::vec2(std::sqrt(p.x * p.x + p.z * p.z), p.y)) -
                                glm::vec2(n.radius, n.height);
            return std::min(std::max(d.x, d.y), 0.0f) + glm::length(glm::max(d, glm::vec2(0.0f)));
        }
        case SdfKind::Capsule: {
            const Vec3 pa = p - n.vec, ba = n.vec2 - n.vec;
            const float bb = glm::dot(ba, ba);
            const float h = bb > 0.0f ? std::clamp(glm::dot(pa, ba) / bb, 0.0f, 1.0f) : 0.0f;
            return glm::length(pa - ba * h) - n.radius;
        }
        case SdfKind::Torus: {
            const glm::vec2 q(std::sqrt(p.x * p.x + p.z * p.z) - n.height, p.y);
            return glm::length(q) - n.radius;
        }
        case SdfKind::Plane: return glm::dot(p, n.vec) - n.height;
        case SdfKind::Union: return std::min(evalNode(n.a, p), evalNode(n.b, p));
        case SdfKind::Difference: return std::max(evalNode(n.a, p), -evalNode(n.b, p));
        case SdfKind::Intersection: return std::max(evalNode(n.a, p), evalNode(n.b, p));
        case SdfKind::SmoothUnion: {
            // Polynomial smooth minimum (Quilez): equals min(a, b) once |a - b| >= k and dips
            // at most k/4 below it where the surfaces meet.
            const float da = evalNode(n.a, p), db = evalNode(n.b, p), k = n.radius;
            const float h = std::clamp(0.5f + 0.5f * (db - da) / k, 0.0f, 1.0f);
            return db + (da - db) * h - k * h * (1.0f - h);
        }
        case SdfKind::Translate: return evalNode(n.a, p - n.vec);
        case SdfKind::Rotate: return evalNode(n.a, glm::conjugate(n.rotation) * p);
        case SdfKind::Scale: return n.height * evalNode(n.a, p / n.height);
    }
    return kSdfFar;
}

Aabb Sdf::nodeBounds(const SdfNode& n, const Aabb& ba, const Aabb& bb) {
    switch (n.kind) {
        case SdfKind::Sphere: return Aabb{Vec3(-n.radius), Vec3(n.radius)};
        case SdfKind::Box:
        case SdfKind::RoundBox: return Aabb{-n.vec, n.vec};
        case SdfKind::Cylinder:
            return Aabb{Vec3(-n.radius, -n.height, -n.radius), Vec3(n.radius, n.height, n.radius)};
        case SdfKind::Capsule:
            return Aabb{glm::min(n.vec, n.vec2) - n.radius, glm::max(n.vec, n.vec2) + n.radius};
        case SdfKind::Torus: {
            const float r = n.height + n.radius;
            return Aabb{Vec3(-r, -n.radius, -r), Vec3(r, n.radius, r)};
        }
        case SdfKind::Plane: {
            // Bounded along an axis only when the normal is that axis.
            Aabb b = Aabb::everything();
            for (int ax = 0; ax < 3; ++ax) {
                const Vec3 e(ax == 0 ? 1.f : 0.f, ax == 1 ? 1.f : 0.f, ax == 2 ? 1.f : 0.f);
                if (n.vec == e) b.max[ax] = n.height;
                if (n.vec == -e) b.min[ax] = -n.height;
            }
            return b;
        }
        case SdfKind::Union: return mergedBounds(ba, bb);
        case SdfKind::Difference: return ba;
        case SdfKind::Intersection: return overlapBounds(ba, bb);
        case SdfKind::SmoothUnion:
            // The blend dips at most k/4 below min(a, b), so material grows by at most k/4
            // past the children; k/2 leaves margin for the operands' non-exact distances.
            return mergedBounds(ba, bb).padded(0.5f * n.radius);
        case SdfKind::Translate: {
            return ba.empty() ? ba : Aabb{ba.min + n.vec, ba.max + n.vec};
        }
        case SdfKind::Rotate:
            return mapCorners(ba, [&](const Vec3& p) { return n.rotation * p; });
        case SdfKind::Scale: {
            return ba.empty() ? ba : Aabb{ba.min * n.height, ba.max * n.height};
        }
    }
    return Aabb{};
}

Sdf sphere(float radius) {
    SdfNode n;
    n.kind = SdfKind::Sphere;
    n.radius = radius;
    return Sdf::primitive(n);
}
Sdf box(const Vec3& halfExtent) {
    SdfNode n;
    n.kind = SdfKind::Box;
    n.vec = halfExtent;
    return Sdf::primitive(n);
}
Sdf roundBox(const Vec3& halfExtent, float rounding) {
    SdfNode n;
    n.kind = SdfKind::RoundBox;
    n.vec = halfExtent;
    n.radius = rounding;
    return Sdf::primitive(n);
}
Sdf cylinder(float radius, float halfHeight) {
    SdfNode n;
    n.kind = SdfKind::Cylinder;
    n.radius = radius;
    n.height = halfHeight;
    return Sdf::primitive(n);
}
Sdf capsule(const Vec3& endA, const Vec3& endB, float radius) {
    SdfNode n;
    n.kind = SdfKind::Capsule;
    n.vec = endA;
    n.vec2 = endB;
    n.radius = radius;
    return Sdf::primitive(n);
}
Sdf torus(float majorRadius, float minorRadius) {
    SdfNode n;
    n.kind = SdfKind::Torus;
    n.height = majorRadius;
    n.radius = minorRadius;
    return Sdf::primitive(n);
}
Sdf halfSpace(const Vec3& normal, float offset) {
    const float len = glm::length(normal);
    CORRODE_ASSERT(len > 0.0f && std::isfinite(len), "half-space normal must be non-zero");
    SdfNode n;
    n.kind = SdfKind::Plane;
    n.vec = normal / len;
    n.height = offset;
    return Sdf::primitive(n);
}

Sdf unite(const Sdf& a, const Sdf& b) { return Sdf::combine(SdfKind::Union, a, b, 0.0f); }
Sdf subtract(const Sdf& a, const Sdf& b) { return Sdf::combine(SdfKind::Difference, a, b, 0.0f); }
Sdf intersect(const Sdf& a, const Sdf& b) {
    return Sdf::combine(SdfKind::Intersection, a, b, 0.0f);
}
Sdf smoothUnite(const Sdf& a, const Sdf& b, float blendRadius) {
    return Sdf::combine(SdfKind::SmoothUnion, a, b, blendRadius);
}

Sdf translate(const Sdf& s, const Vec3& offset) {
    SdfNode n;
    n.kind = SdfKind::Translate;
    n.vec = offset;
    return Sdf::transform(n, s);
}
Sdf rotate(const Sdf& s, const Quat& rotation) {
    SdfNode n;
    n.kind = SdfKind::Rotate;
    n.rotation = rotation;
    return Sdf::transform(n, s);
}
Sdf scale(const Sdf& s, float factor) {
    SdfNode n;
    n.kind = SdfKind::Scale;
    n.height = factor;
    return Sdf::transform(n, s);
}

}  // namespace corrode
