#pragma once
// Signed-distance modelling: primitives, CSG and similarity transforms as a small value-type
// expression tree that solids are built from (paper 4.1: each solid is a level set; this is how
// its initial phi is described).
//
// Conventions: metres, the body's local frame, phi < 0 inside. Primitives are centred at the
// origin; place them with translate / rotate / scale.
//
// Exactness: every primitive returns the exact Euclidean signed distance. Union is exact outside
// and a bound inside; intersection, difference and smooth union return bounds on the distance
// (|value| <= true distance is not guaranteed everywhere, but the sign and the zero set are
// right, and the value is exact wherever one operand's surface is the nearest). Level sets built
// from them are clamped to the band (model/build.h); redistance them if exact distances away from
// the surface matter.
//
// The tree is plain data (SdfNode array, children before parents, root last) so a scene loader
// can build it from a file; Sdf::fromNodes validates such an array.

#include <cstdint>
#include <optional>
#include <string>
#include <vector>

#include "core/math.h"
#include "model/aabb.h"

namespace corrode {

enum class SdfKind : uint8_t {
    // Primitives (no children).
    Sphere,        // radius
    Box,           // vec = half extents
    RoundBox,      // vec = half extents (outer), radius = edge rounding, <= min half extent
    Cylinder,      // axis Y, capped: radius, height = half height
    Capsule,       // segment vec -> vec2, radius
    Torus,         // around Y: height = major radius (centre of the tube), radius = tube radius
    Plane,         // half-space dot(p, vec) <= height, vec = unit outward normal
    // CSG (children a, b).
    Union,         // min(a, b)
    Difference,    // a minus b: max(a, -b)
    Intersection,  // max(a, b)
    SmoothUnion,   // polynomial smooth min with blend radius `radius` (metres, > 0)
    // Transforms of child a.
    Translate,     // by vec
    Rotate,        // by unit quaternion `rotation` (child frame -> parent frame)
    Scale,         // uniform by height (> 0)
};

// One node. Which fields a kind reads is listed in SdfKind; the others are ignored.
struct SdfNode {
    SdfKind kind = SdfKind::Sphere;
    Vec3 vec{0.0f};   // half extents, capsule end A, plane normal, translation (m)
    Vec3 vec2{0.0f};  // capsule end B (m)
    float radius = 0.0f;  // sphere/cylinder/capsule/tube radius, box rounding, blend radius (m)
    float height = 0.0f;  // cylinder half height, torus major radius, plane offset (m), scale
    Quat rotation{1.0f, 0.0f, 0.0f, 0.0f};
    int32_t a = -1;  // first child (index into the node array, below this node), or -1
    int32_t b = -1;  // second child, or -1
};

// Empty string when the node's parameters are valid for its kind (finite, positive radii, ...).
// `index` is the node's position in its array, used to check child indices (< index).
std::string validateSdfNode(const SdfNode& node, int32_t index);

// A shape: an SdfNode array whose last node is the root. Value type, cheap to copy for the small
// trees scenes use. A default-constructed Sdf is empty: eval() returns kSdfFar everywhere.
class Sdf {
public:
    static constexpr float kSdfFar = 1e30f;

    Sdf() = default;
    // Validates a node array (validateSdfNode for each node; children come before parents, so it
    // has no cycles; nodes may be shared); on failure returns nullopt and sets *error, which
    // names the node index and the field.
    static std::optional<Sdf> fromNodes(std::vector<SdfNode> nodes, std::string* error);

    // Signed distance (m) at a local position p (m).
    float eval(const Vec3& p) const {
        return mNodes.empty() ? kSdfFar : evalNode(int32_t(mNodes.size()) - 1, p);
    }
    // Conservative box around the zero set (everything inside, phi < 0, lies in it). Infinite
    // components for unbounded shapes (a half-space not clipped by a bounded shape).
    const Aabb& bounds() const { return mBounds; }
    bool empty() const { return mNodes.empty(); }
    const std::vector<SdfNode>& nodes() const { return mNodes; }

    // Builders used by the free functions below. They assert on invalid parameters (programming
    // errors); data from files goes through fromNodes, which reports instead.
    static Sdf primitive(const SdfNode& node);
    static Sdf combine(SdfKind kind, const Sdf& a, const Sdf& b, float radius);
    static Sdf transform(const SdfNode& node, const Sdf& child);

private:
    float evalNode(int32_t i, const Vec3& p) const;
    // Bounds of a node from its children's bounds.
    static Aabb nodeBounds(const SdfNode& n, const Aabb& ba, const Aabb& bb);

    std::vector<SdfNode> mNodes;  // children before parents; root last
    Aabb mBounds;                 // cached bounds of the root
};

// Primitives, centred at the origin (lengths in metres).
Sdf sphere(float radius);
Sdf box(const Vec3& halfExtent);
Sdf roundBox(const Vec3& halfExtent, float rounding);
Sdf cylinder(float radius, float halfHeight);  // axis Y, capped
Sdf capsule(const Vec3& endA, const Vec3& endB, float radius);
Sdf torus(float majorRadius, float minorRadius);  // around Y, in the XZ plane
Sdf halfSpace(const Vec3& normal, float offset);  // {p : dot(p, n) <= offset}, n normalised here

// CSG.
Sdf unite(const Sdf& a, const Sdf& b);
Sdf subtract(const Sdf& a, const Sdf& b);  // a minus b
Sdf intersect(const Sdf& a, const Sdf& b);
Sdf smoothUnite(const Sdf& a, const Sdf& b, float blendRadius);

// Transforms of a sub-shape (applied to the shape: translate moves it by `offset`).
Sdf translate(const Sdf& s, const Vec3& offset);
Sdf rotate(const Sdf& s, const Quat& rotation);
Sdf scale(const Sdf& s, float factor);

}  // namespace corrode
