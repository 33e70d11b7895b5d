#pragma once
// Triangle-mesh files: binary PLY (write and read) and Wavefront OBJ (write).
//
// Every function returns an empty string on success, or a message that names the path and what
// went wrong. Writers write to "<path>.tmp" and then rename it over `path`, so a reader never
// sees a half-written file and a failed write leaves any previous file in place.
//
// PLY layout written (little-endian, whatever the host):
//   element vertex N: float x, y, z, nx, ny, nz
//   element face M:   list uchar uint vertex_indices (always 3)
// OBJ: "v x y z", "vn nx ny nz" (one normal per vertex), "f a//a b//b c//c" (1-based).
// Positions are written as stored (the body's local frame, metres).

#include <string>

#include "mesh/tri_mesh.h"

namespace corrode {

std::string writePly(const TriMesh& mesh, const std::string& path);
std::string writeObj(const TriMesh& mesh, const std::string& path);

// Reads a binary PLY (little- or big-endian) with float/double/integer vertex properties x, y, z
// and optionally nx, ny, nz (other vertex properties are skipped) and a face list of any integer
// types; polygons with more than three corners are split into fans. Enough to read back our own
// files and those of common tools. Replaces *mesh; normals are left empty when the file has none.
std::string readPly(const std::string& path, TriMesh* mesh);

}  // namespace corrode
