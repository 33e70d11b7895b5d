#pragma once
// Procedural closed meshes: ground planes, markers and test geometry for the renderer.

#include "mesh/tri_mesh.h"

namespace corrode {

// UV sphere of `radius` centred at the origin; closed and outward-oriented.
TriMesh makeSphereMesh(float radius, int slices, int stacks);
// Torus around the Y axis; closed and outward-oriented.
TriMesh makeTorusMesh(float majorRadius, float minorRadius, int majorSegments, int minorSegments);
// Axis-aligned box with flat-shaded faces (24 vertices).
TriMesh makeBoxMesh(const Vec3& halfExtent);

}  // namespace corrode
