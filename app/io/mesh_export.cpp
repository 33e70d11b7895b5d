#include "io/mesh_export.h"

#include <cctype>

#include "mesh/mesh_io.h"

namespace corrode {

void worldMesh(const Body& body, TriMesh* out) {
    const TriMesh& m = body.mesh();
    const Transform& pose = body.pose();
    out->positions.resize(m.positions.size());
    out->normals.resize(m.normals.size());
    for (size_t i = 0; i < m.positions.size(); ++i) out->positions[i] = pose.toWorld(m.positions[i]);
    for (size_t i = 0; i < m.normals.size(); ++i) out->normals[i] = pose.dirToWorld(m.normals[i]);
    out->indices = m.indices;
}

std::string writeBodyMesh(const Body& body, MeshFormat format, const std::string& path) {
    TriMesh w;
    worldMesh(body, &w);
    return format == MeshFormat::Ply ? writePly(w, path) : writeObj(w, path);
}

std::string writeLiquidMesh(const World& world, MeshFormat format, const std::string& path) {
    const TriMesh& m = world.liquidMesh();
    return format == MeshFormat::Ply ? writePly(m, path) : writeObj(m, path);
}

std::string safeFileName(const std::string& name) {
    std::string s = name.empty() ? std::string("body") : name;
    for (char& c : s)
        if (!(std::isalnum(static_cast<unsigned char>(c)) || c == '_' || c == '-' || c == '.')) c = '_';
    return s;
}

}  // namespace corrode
