#pragma once
// OpenVDB output of the solids (for Houdini, Blender and other VDB readers). One .vdb file per
// frame holds, for every body, two float grids:
//   phi_<body>      class LEVEL_SET: signed distance in world metres (phi < 0 inside), the narrow
//                   band (|phi| < band width) active, background = band width, interior
//                   inactive at -background (signed flood fill)
//   density_<body>  class UNKNOWN: kg/m^3 on the cells inside the solid or in its band,
//                   background 0
// Both use the same transform: the body's pose times the grid's index map, so index (i, j, k) of
// either grid lands at pose.toWorld(origin + (i + 0.5, j + 0.5, k + 0.5) h), the cell centre
// (README conventions), exactly where Corrode samples it.
// The OpenVDB headers stay inside vdb_io.cpp; the engine never sees them.

#include <string>
#include <vector>

#include "core/math.h"
#include "world.h"

namespace corrode {

// Writes all bodies of the world to `path` (through "<path>.tmp" and a rename). Returns "" or a
// message naming the path.
std::string writeWorldVdb(const World& world, const std::string& path);

// The grid name of a body's field ("phi" or "density").
std::string vdbGridName(const std::string& field, const Body& body);

struct VdbGridInfo {
    std::string gridClass;     // "level set", "fog volume", "unknown", ...
    float background = 0.0f;
    int64_t activeVoxels = 0;
    double voxelSize = 0.0;    // world metres
};

// Reads the float grid `name` from a .vdb file and returns its values at index coordinates
// `coords` (inactive voxels give their stored value) and the world position of each coordinate.
// For tests and tools. Returns "" or a message.
std::string readVdbGrid(const std::string& path, const std::string& name, const std::vector<Vec3i>& coords,
                        std::vector<float>* values, std::vector<Vec3d>* worldPositions, VdbGridInfo* info);

}  // namespace corrode
