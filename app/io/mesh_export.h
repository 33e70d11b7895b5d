#pragma once
// Body surfaces to mesh files in WORLD coordinates (the body's pose applied to its local mesh),
// so the files of all bodies of a frame line up in any viewer.

#include <string>

#include "mesh/tri_mesh.h"
#include "world.h"

namespace corrode {

enum class MeshFormat { Ply, Obj };

// The body's mesh with positions and normals moved to the world.
void worldMesh(const Body& body, TriMesh* out);

// Writes the body's world-space mesh (binary PLY or OBJ, mesh_io.h: temporary name + rename).
// Returns "" or a message naming the path.
std::string writeBodyMesh(const Body& body, MeshFormat format, const std::string& path);

// Writes the liquid's surface (World::liquidMesh(), already in world coordinates).
std::string writeLiquidMesh(const World& world, MeshFormat format, const std::string& path);

// A file-name-safe version of a body name: letters, digits, '_', '-' and '.' kept, others '_'.
std::string safeFileName(const std::string& name);

}  // namespace corrode
