#include "levelset_pipelines.h"

#include <algorithm>
#include <cmath>

#include <openvdb/openvdb.h>
#include <openvdb/tools/GridOperators.h>
#include <openvdb/tools/LevelSetAdvect.h>
#include <openvdb/tools/SignedFloodFill.h>

#include "levelset/advect.h"
#include "levelset/reinit.h"

namespace corrode::bench {
namespace {

float speedAt(Speed speed, const Vec3& p) { return speed == Speed::Constant ? kSpeedF0 : corrosionSpeed(p); }

}  // namespace

ScalarGrid runCorrode(Shape s, int resolution, Speed speed, int steps) {
    LevelSet ls = startField(s, resolution);
    ScalarGrid F(ls.shape());
    for (int k = 0; k < F.size().z; ++k)
        for (int j = 0; j < F.size().y; ++j)
            for (int i = 0; i < F.size().x; ++i) F.at(i, j, k) = speedAt(speed, F.shape().cellCenter(i, j, k));
    AdvectSettings a;
    a.scheme = AdvectScheme::Weno5Rk3;
    const float dt = stepDt(resolution);
    for (int n = 0; n < steps; ++n) {
        advectNormal(F, dt, a, &ls);
        reinitialize(&ls);
    }
    return ls.phi;
}

ScalarGrid runOpenVdb(Shape s, int resolution, Speed speed, int steps) {
    using openvdb::FloatGrid;
    using openvdb::Vec3SGrid;
    openvdb::initialize();
    const LevelSet& start = startField(s, resolution);
    const float h = start.spacing(), w = start.bandWidth();
    FloatGrid::Ptr grid = FloatGrid::create(w);
    const Vec3 c0 = start.shape().cellCenter(0, 0, 0);
    openvdb::math::Transform::Ptr xform = openvdb::math::Transform::createLinearTransform(h);
    xform->postTranslate(openvdb::Vec3d(c0.x, c0.y, c0.z));
    grid->setTransform(xform);
    grid->setGridClass(openvdb::GRID_LEVEL_SET);
    const Vec3i n = start.shape().size;
    {
        FloatGrid::Accessor acc = grid->getAccessor();
        for (int k = 0; k < n.z; ++k)
            for (int j = 0; j < n.y; ++j)
                for (int i = 0; i < n.x; ++i) {
                    const float v = start.phi.at(i, j, k);
                    if (std::abs(v) < w) acc.setValue(openvdb::Coord(i, j, k), v);
                }
    }
    openvdb::tools::signedFloodFill(grid->tree());
    // V = -F n from the current surface's normals, each step (a normal speed moves with the
    // surface; openvdb_bench.cpp's one step uses the starting normals).
    using Field = openvdb::tools::DiscreteField<Vec3SGrid>;
    const float dt = stepDt(resolution);
    for (int step = 0; step < steps; ++step) {
        Vec3SGrid::Ptr velocity = openvdb::tools::gradient(*grid);
        for (auto it = velocity->beginValueOn(); it; ++it) {
            const openvdb::Vec3d p = velocity->indexToWorld(it.getCoord());
            openvdb::Vec3s nrm = *it;
            const float len = nrm.length();
            if (len > 1e-6f) nrm /= len;
            it.setValue(-speedAt(speed, Vec3(float(p.x()), float(p.y()), float(p.z()))) * nrm);
        }
        Field field(*velocity);
        openvdb::tools::LevelSetAdvection<FloatGrid, Field> advection(*grid, field);
        advection.setSpatialScheme(openvdb::math::HJWENO5_BIAS);
        advection.setTemporalScheme(openvdb::math::TVD_RK3);
        advection.setTrackerSpatialScheme(openvdb::math::FIRST_BIAS);
        advection.setTrackerTemporalScheme(openvdb::math::TVD_RK1);
        advection.advect(0.0f, dt);
    }
    return vdbToGrid(*grid, start.shape());
}

ScalarGrid vdbToGrid(const openvdb::FloatGrid& grid, const GridShape& shape) {
    ScalarGrid out(shape);
    openvdb::FloatGrid::ConstAccessor acc = grid.getConstAccessor();
    const Vec3i n = shape.size;
    for (int k = 0; k < n.z; ++k)
        for (int j = 0; j < n.y; ++j)
            for (int i = 0; i < n.x; ++i) out.at(i, j, k) = acc.getValue(openvdb::Coord(i, j, k));
    return out;
}

Accuracy measureAccuracy(const ScalarGrid& phi, Shape s, Speed speed, int steps) {
    Accuracy a;
    const float h = phi.shape().spacing;
    const Vec3i n = phi.size();
    if (s == Shape::Sphere && speed == Speed::Constant) {
        const Ball b = ball(s, 0);
        const double expected = double(b.radius) - double(kSpeedF0) * stepDt(n.x) * steps;
        double sum = 0.0;
        int64_t count = 0;
        for (int k = 0; k < n.z; ++k)
            for (int j = 0; j < n.y; ++j)
                for (int i = 0; i < n.x; ++i) {
                    const float v = phi.at(i, j, k);
                    const Vec3 p = phi.shape().cellCenter(i, j, k);
                    const int ni[3][3] = {{i + 1, j, k}, {i, j + 1, k}, {i, j, k + 1}};
                    for (int axis = 0; axis < 3; ++axis) {
                        if (ni[axis][axis] >= n[axis]) continue;
                        const float u = phi.at(ni[axis][0], ni[axis][1], ni[axis][2]);
                        if ((v < 0.0f) == (u < 0.0f)) continue;
                        Vec3 q = p;
                        q[axis] += h * v / (v - u);
                        sum += glm::length(q - b.center);
                        ++count;
                    }
                }
        if (count > 0) a.radiusError = (sum / double(count) - expected) / h;
    }
    std::vector<double> err;
    for (int k = 1; k + 1 < n.z; ++k)
        for (int j = 1; j + 1 < n.y; ++j)
            for (int i = 1; i + 1 < n.x; ++i) {
                const float v = std::abs(phi.at(i, j, k));
                if (v < h || v > 2.0f * h) continue;
                const double gx = (phi.at(i + 1, j, k) - phi.at(i - 1, j, k)) / (2.0 * h);
                const double gy = (phi.at(i, j + 1, k) - phi.at(i, j - 1, k)) / (2.0 * h);
                const double gz = (phi.at(i, j, k + 1) - phi.at(i, j, k - 1)) / (2.0 * h);
                err.push_back(std::abs(std::sqrt(gx * gx + gy * gy + gz * gz) - 1.0));
            }
    if (!err.empty()) {
        double sum = 0.0;
        for (double e : err) sum += e;
        a.eikonalMean = sum / double(err.size());
        const size_t p = std::min(err.size() - 1, size_t(0.95 * double(err.size())));
        std::nth_element(err.begin(), err.begin() + std::ptrdiff_t(p), err.end());
        a.eikonalP95 = err[p];
    }
    return a;
}

double surfaceDifference(const ScalarGrid& a, const ScalarGrid& b) {
    const float h = a.shape().spacing;
    double worst = 0.0;
    for (int64_t c = 0; c < a.cellCount(); ++c)
        if (std::abs(a[c]) < h || std::abs(b[c]) < h)
            worst = std::max(worst, double(std::abs(a[c] - b[c])) / h);
    return worst;
}

}  // namespace corrode::bench
