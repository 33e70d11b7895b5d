#include "io/vdb_io.h"

#include <openvdb/openvdb.h>
#include <openvdb/tools/SignedFloodFill.h>

#include <glm/gtc/matrix_transform.hpp>

#include <cmath>
#include <cstdio>
#include <filesystem>
#include <mutex>

namespace corrode {
namespace {

void initOpenVdb() {
    static std::once_flag once;
    std::call_once(once, [] { openvdb::initialize(); });
}

// Index space of the body's grids -> world, as an OpenVDB linear transform.
openvdb::math::Transform::Ptr bodyTransform(const Body& body) {
    const GridShape& s = body.levelSet.shape();
    const Transform& pose = body.pose();
    // world = T + R (scale (origin + (ijk + 0.5) h)): column-vector matrix A, in double.
    glm::dmat4 a(1.0);
    a = glm::translate(a, glm::dvec3(pose.translation));
    a = a * glm::dmat4(glm::mat4_cast(glm::dquat(pose.rotation)));
    a = glm::scale(a, glm::dvec3(double(pose.scale)));
    a = glm::translate(a, glm::dvec3(s.origin) + 0.5 * double(s.spacing));
    a = glm::scale(a, glm::dvec3(double(s.spacing)));
    // OpenVDB multiplies row vectors (v' = v M), so M = A^T: row r of M is column r of A.
    openvdb::math::Mat4d m;
    for (int r = 0; r < 4; ++r)
        for (int c = 0; c < 4; ++c) m(r, c) = a[r][c];
    return openvdb::math::Transform::createLinearTransform(m);
}

}  // namespace

std::string vdbGridName(const std::string& field, const Body& body) { return field + "_" + body.name; }

std::string writeWorldVdb(const World& world, const std::string& path) {
    initOpenVdb();
    openvdb::GridPtrVec grids;
    for (const Body& b : world.bodies()) {
        const GridShape& s = b.levelSet.shape();
        const float scale = b.pose().scale;
        const float band = b.levelSet.bandWidth();
        const float bg = band * scale;
        openvdb::FloatGrid::Ptr phi = openvdb::FloatGrid::create(bg);
        openvdb::FloatGrid::Ptr rho = openvdb::FloatGrid::create(0.0f);
        {
            auto pa = phi->getAccessor();
            auto ra = rho->getAccessor();
            const bool haveDensity = b.density.shape() == s;
            for (int k = 0; k < s.size.z; ++k)
                for (int j = 0; j < s.size.y; ++j)
                    for (int i = 0; i < s.size.x; ++i) {
                        const float v = b.levelSet.phi.at(i, j, k);
                        const openvdb::Coord c(i, j, k);
                        if (std::abs(v) < band) pa.setValue(c, v * scale);
                        if (haveDensity && v < band) ra.setValue(c, b.density.at(i, j, k));
                    }
        }
        openvdb::tools::signedFloodFill(phi->tree());
        const openvdb::math::Transform::Ptr xform = bodyTransform(b);
        phi->setTransform(xform);
        rho->setTransform(xform->copy());
        phi->setGridClass(openvdb::GRID_LEVEL_SET);
        rho->setGridClass(openvdb::GRID_UNKNOWN);
        phi->setName(vdbGridName("phi", b));
        rho->setName(vdbGridName("density", b));
        phi->insertMeta("corrode_body_id", openvdb::Int32Metadata(b.id));
        rho->insertMeta("corrode_body_id", openvdb::Int32Metadata(b.id));
        phi->insertMeta("units", openvdb::StringMetadata("m"));
        rho->insertMeta("units", openvdb::StringMetadata("kg/m^3"));
        grids.push_back(phi);
        grids.push_back(rho);
    }
    const std::string tmp = path + ".tmp";
    try {
        openvdb::io::File file(tmp);
        openvdb::MetaMap meta;
        meta.insertMeta("corrode_time", openvdb::DoubleMetadata(world.time()));
        file.write(grids, meta);
        file.close();
    } catch (const std::exception& e) {
        std::remove(tmp.c_str());
        return "cannot write " + path + ": " + e.what();
    }
    std::error_code ec;
    std::filesystem::rename(tmp, path, ec);
    if (ec) {
        std::remove(tmp.c_str());
        return "cannot rename " + tmp + " to " + path + ": " + ec.message();
    }
    return {};
}

std::string readVdbGrid(const std::string& path, const std::string& name, const std::vector<Vec3i>& coords,
                        std::vector<float>* values, std::vector<Vec3d>* worldPositions, VdbGridInfo* info) {
    initOpenVdb();
    try {
        openvdb::io::File file(path);
        file.open();
        openvdb::GridBase::Ptr base = file.readGrid(name);
        file.close();
        openvdb::FloatGrid::Ptr g = openvdb::gridPtrCast<openvdb::FloatGrid>(base);
        if (!g) return path + ": grid '" + name + "' is not a float grid";
        if (info) {
            info->gridClass = openvdb::GridBase::gridClassToString(g->getGridClass());
            info->background = g->background();
            info->activeVoxels = int64_t(g->activeVoxelCount());
            info->voxelSize = g->voxelSize()[0];
        }
        auto acc = g->getConstAccessor();
        values->clear();
        if (worldPositions) worldPositions->clear();
        for (const Vec3i& c : coords) {
            const openvdb::Coord ijk(c.x, c.y, c.z);
            values->push_back(acc.getValue(ijk));
            if (worldPositions) {
                const openvdb::Vec3d w = g->indexToWorld(ijk);
                worldPositions->push_back(Vec3d(w.x(), w.y(), w.z()));
            }
        }
    } catch (const std::exception& e) {
        return path + ": " + e.what();
    }
    return {};
}

}  // namespace corrode
