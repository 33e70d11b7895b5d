#include "body/measures.h"

#include <algorithm>

#include "core/assert.h"
#include "core/parallel.h"

namespace corrode {
namespace {

Vec3d gridCenter(const GridShape& s) { return Vec3d(s.origin) + 0.5 * Vec3d(s.extent()); }

// Adds cells [i0, i1) of row (j, k) to acc. phiRow and densityRow point at the row's cell 0.
// The one place cells are summed: a brick's moments are its rows added in order of k, then j,
// whoever adds them (brickMoments, or addRowMoments while the grids are written).
template <bool kWithDensity>
void rowMoments(const GridShape& s, VolumeMethod method, const Vec3d& ref, const float* phiRow,
                const float* densityRow, int i0, int i1, int j, int k, MassMoments* acc) {
    const double h = s.spacing;
    const float hf = s.spacing;
    const float eps = kOccupancyWidthCells * hf;
    const bool subCell = method == VolumeMethod::SubCell;
    const double z = double(s.origin.z) + (k + 0.5) * h - ref.z;
    const double y = double(s.origin.y) + (j + 0.5) * h - ref.y;
    // Row sums of w, w rho, w rho x, w rho x^2; y and z are constant along the row, so
    // the other moments follow from these.
    double sw = 0.0, s0 = 0.0, s1 = 0.0, s2 = 0.0;
    for (int i = i0; i < i1; ++i) {
        const float phi = phiRow[i];
        if (phi < 0.0f) ++acc->inside;
        // Eq 3's set D: phi < 0 (cell count), or weighted by occupancy.
        float w;
        if (subCell) {
            if (phi >= eps) continue;
            w = phi <= -eps ? 1.0f : cellOccupancy(phi, hf);
        } else {
            if (phi >= 0.0f) continue;
            w = 1.0f;
        }
        sw += w;
        if (!kWithDensity) continue;
        const double m = double(w) * double(densityRow[i]);
        const double x = double(s.origin.x) + (i + 0.5) * h - ref.x;
        s0 += m;
        s1 += m * x;
        s2 += m * x * x;
    }
    acc->weight += sw;
    acc->mass += s0;
    acc->mx += s1;
    acc->my += y * s0;
    acc->mz += z * s0;
    acc->sxx += s2;
    acc->syy += y * y * s0;
    acc->szz += z * z * s0;
    acc->sxy += y * s1;
    acc->sxz += z * s1;
    acc->syz += y * z * s0;
}

template <bool kWithDensity>
MassMoments brickMoments(const LevelSet& ls, const ScalarGrid* density, VolumeMethod method,
                         const Vec3d& ref, int64_t brick) {
    const GridShape& s = ls.shape();
    Vec3i lo, hi;
    ls.bricks.cellRange(brick, &lo, &hi);
    MassMoments acc;
    for (int k = lo.z; k < hi.z; ++k)
        for (int j = lo.y; j < hi.y; ++j) {
            const int64_t row = ls.phi.index(0, j, k);
            rowMoments<kWithDensity>(s, method, ref, &ls.phi[row],
                                     kWithDensity ? &(*density)[row] : nullptr, lo.x, hi.x, j, k, &acc);
        }
    return acc;
}

// Recomputes the listed bricks' moments (all of them when `bricks` is null) into cache->bricks.
template <bool kWithDensity>
void refreshBricks(const LevelSet& ls, const ScalarGrid* density, VolumeMethod method,
                   const Vec3d& ref, const std::vector<int64_t>* bricks, MassCache* cache) {
    const int64_t count = bricks ? int64_t(bricks->size()) : ls.bricks.brickCount();
    parallelFor(0, count, 16, [&](int64_t b0, int64_t b1) {
        for (int64_t q = b0; q < b1; ++q) {
            const int64_t b = bricks ? (*bricks)[size_t(q)] : q;
            cache->bricks[size_t(b)] = brickMoments<kWithDensity>(ls, density, method, ref, b);
        }
    });
}

// Sum of the cached bricks, in brick order (the same on any thread count).
MassMoments sumBricks(const MassCache& cache) {
    MassMoments m;
    for (const MassMoments& b : cache.bricks) m += b;
    return m;
}

}  // namespace

double computeVolume(const LevelSet& levelSet, VolumeMethod method) {
    const double h = levelSet.spacing();
    MassCache cache;
    cache.bricks.assign(size_t(levelSet.bricks.brickCount()), MassMoments{});
    refreshBricks<false>(levelSet, nullptr, method, gridCenter(levelSet.shape()), nullptr, &cache);
    return sumBricks(cache).weight * h * h * h;  // dV * #D (or sum of occupancies)
}

MassProperties computeMassProperties(const LevelSet& levelSet, const ScalarGrid& density,
                                     VolumeMethod method) {
    MassCache cache;
    return updateMassProperties(levelSet, density, method, nullptr, &cache);
}

MassProperties updateMassProperties(const LevelSet& levelSet, const ScalarGrid& density,
                                    VolumeMethod method, const std::vector<int64_t>* changed,
                                    MassCache* cache) {
    CORRODE_ASSERT(density.shape() == levelSet.shape(), "density must share the level set's grid");
    const GridShape& s = levelSet.shape();
    const double h = s.spacing;
    const double dv = h * h * h;
    const Vec3d ref = gridCenter(s);
    const bool reuse = cache->valid && cache->shape == s && cache->method == method &&
                       cache->bricks.size() == size_t(levelSet.bricks.brickCount()) && changed;
    if (!reuse) {
        cache->bricks.assign(size_t(levelSet.bricks.brickCount()), MassMoments{});
        cache->shape = s;
        cache->method = method;
        changed = nullptr;  // every brick
    }
    refreshBricks<true>(levelSet, &density, method, ref, changed, cache);
    cache->valid = true;
    const MassMoments m = sumBricks(*cache);

    MassProperties out;
    out.insideCells = m.inside;
    out.volume = dv * m.weight;
    out.mass = dv * m.mass;  // eq 3: m = dV sum_D rho
    out.centerOfMass = ref;
    if (m.mass <= 0.0) return out;

    const Vec3d c(m.mx / m.mass, m.my / m.mass, m.mz / m.mass);  // eq 4, relative to ref
    out.centerOfMass = ref + c;
    // Eq 5 about ref, I_ij = dV sum rho (delta_ij |r|^2 - r_i r_j), then the parallel-axis shift
    // to the centre of mass: I_com = I_ref - M (delta_ij |c|^2 - c_i c_j).
    const double sxx = m.sxx - m.mass * c.x * c.x, syy = m.syy - m.mass * c.y * c.y,
                 szz = m.szz - m.mass * c.z * c.z;
    const double sxy = m.sxy - m.mass * c.x * c.y, sxz = m.sxz - m.mass * c.x * c.z,
                 syz = m.syz - m.mass * c.y * c.z;
    Mat3d I(0.0);
    I[0][0] = syy + szz;
    I[1][1] = sxx + szz;
    I[2][2] = sxx + syy;
    I[0][1] = I[1][0] = -sxy;
    I[0][2] = I[2][0] = -sxz;
    I[1][2] = I[2][1] = -syz;
    out.inertia = dv * I;
    return out;
}

void prepareMassCache(const LevelSet& levelSet, VolumeMethod method, MassCache* cache) {
    cache->bricks.resize(size_t(levelSet.bricks.brickCount()));
    cache->shape = levelSet.shape();
    cache->method = method;
    cache->valid = false;
}

void addRowMoments(const MassCache& cache, const float* phiRow, const float* densityRow, int j,
                   int k, MassMoments* rowBricks) {
    const Vec3d ref = gridCenter(cache.shape);
    const int nx = cache.shape.size.x;
    for (int i0 = 0, b = 0; i0 < nx; i0 += kBrickSize, ++b)
        rowMoments<true>(cache.shape, cache.method, ref, phiRow, densityRow, i0,
                         std::min(nx, i0 + kBrickSize), j, k, &rowBricks[b]);
}

Mat3d rotateInertia(const Mat3d& inertia, const Mat3d& rotation) {
    return rotation * inertia * glm::transpose(rotation);
}

Mat3d rotateInertia(const Mat3d& inertia, const Quat& rotation) {
    return rotateInertia(inertia, Mat3d(glm::mat3_cast(rotation)));
}

}  // namespace corrode
