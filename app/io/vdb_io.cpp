#include "io/vdb_io.h"

#include <openvdb/openvdb.h>
#include <openvdb/tools/SignedFloodFill.h>

#include <glm/gtc/matrix_transform.hpp>

#include <cmath>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <mutex>

namespace corrode {
namespace {

void initOpenVdb() {
    static std::once_flag once;
    std::call_once(once, [] { openvdb::initialize(); });
}

// Index space of the body's grids -> world, as an OpenVDB linear transform.
// Index space of a cell-centred grid `s` posed by `pose` (a body's grids, or the fluid's).
// Writes exactly what openvdb::io::File::write writes (a seekable archive), but into a stream
// that this file checks afterwards: File::write never looks at its stream's state, so a full
// disk left truncated VDB files under their final names (issue 28).
class CheckedVdbArchive : public openvdb::io::Archive {
public:
    void writeTo(std::ostream& os, const openvdb::GridPtrVec& grids, const openvdb::MetaMap& meta) const {
        Archive::write(os, grids, /*seekable=*/true, meta);
    }
};

openvdb::math::Transform::Ptr gridTransform(const GridShape& s, const Transform& pose) {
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
openvdb::math::Transform::Ptr bodyTransform(const Body& body) {
    return gridTransform(body.levelSet.shape(), body.pose());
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
    const FluidPart& fluid = world.fluid();
    if (fluid.built) {
        // The fluid's cell-centred grids, posed by the fluid's frame: liquid phi (a level set),
        // velocity (vec3 at the cell centres, world axes), pressure, and each scalar.
        const FluidState& fs = fluid.state;
        const GridShape& c = fs.cells;
        const Transform& pose = fluidPose(fs);
        const openvdb::math::Transform::Ptr xf = gridTransform(c, pose);
        const float bandPhi = 3.0f * c.spacing;
        openvdb::FloatGrid::Ptr lphi = openvdb::FloatGrid::create(bandPhi * pose.scale);
        openvdb::FloatGrid::Ptr pres = openvdb::FloatGrid::create(0.0f);
        openvdb::FloatGrid::Ptr temp = openvdb::FloatGrid::create(0.0f);
        openvdb::FloatGrid::Ptr acid = openvdb::FloatGrid::create(0.0f);
        openvdb::FloatGrid::Ptr sed = openvdb::FloatGrid::create(0.0f);
        openvdb::Vec3SGrid::Ptr vel = openvdb::Vec3SGrid::create(openvdb::Vec3s(0.0f));
        {
            auto la = lphi->getAccessor();
            auto pa = pres->getAccessor();
            auto ta = temp->getAccessor();
            auto aa = acid->getAccessor();
            auto sa = sed->getAccessor();
            auto va = vel->getAccessor();
            const ScalarGrid& phi = fs.surface.phi();
            for (int k = 0; k < c.size.z; ++k)
                for (int j = 0; j < c.size.y; ++j)
                    for (int i = 0; i < c.size.x; ++i) {
                        const openvdb::Coord q(i, j, k);
                        const float v = phi.at(i, j, k);
                        if (std::abs(v) < bandPhi) la.setValue(q, v * pose.scale);
                        if (v >= 0.0f) continue;
                        pa.setValue(q, fs.pressure.at(i, j, k));
                        ta.setValue(q, fs.temperature.at(i, j, k));
                        aa.setValue(q, fs.acid.at(i, j, k));
                        sa.setValue(q, fs.sediment.at(i, j, k));
                        const Vec3 u = pose.dirToWorld(fs.mac.cellVelocity(i, j, k));
                        va.setValue(q, openvdb::Vec3s(u.x, u.y, u.z));
                    }
        }
        openvdb::tools::signedFloodFill(lphi->tree());
        lphi->setGridClass(openvdb::GRID_LEVEL_SET);
        vel->setVectorType(openvdb::VEC_CONTRAVARIANT_RELATIVE);
        const std::pair<openvdb::GridBase::Ptr, const char*> named[] = {
            {lphi, "liquid_phi"}, {vel, "velocity"}, {pres, "pressure"}, {temp, "liquid_temperature"},
            {acid, "liquid_acid"}, {sed, "sediment"}};
        const char* units[] = {"m", "m/s", "Pa", "K", "mol/m^3", "kg/m^3"};
        for (size_t n = 0; n < 6; ++n) {
            named[n].first->setTransform(xf->copy());
            named[n].first->setName(named[n].second);
            named[n].first->insertMeta("units", openvdb::StringMetadata(units[n]));
            grids.push_back(named[n].first);
        }
    }
    const std::string tmp = path + ".tmp";
    try {
        std::ofstream os(tmp, std::ios::binary | std::ios::trunc);
        if (!os) {
            std::remove(tmp.c_str());
            return "cannot write " + path + ": cannot create " + tmp;
        }
        openvdb::MetaMap meta;
        meta.insertMeta("corrode_time", openvdb::DoubleMetadata(world.time()));
        CheckedVdbArchive().writeTo(os, grids, meta);
        os.flush();
        os.close();
        if (os.fail()) {
            std::remove(tmp.c_str());
            return "cannot write " + path + ": writing " + tmp + " failed (disk full?)";
        }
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
