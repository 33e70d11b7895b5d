#include "body/measures.h"

#include "core/assert.h"
#include "core/parallel.h"

namespace corrode {
namespace {

// Per-slice sums, relative to a reference point (the grid centre) to keep the second moments
// well conditioned; combined in slice order.
struct Moments {
    double weight = 0.0;  // sum of w (cells)
    double mass = 0.0;    // sum of w rho
    double mx = 0.0, my = 0.0, mz = 0.0;                             // sum of w rho r
    double sxx = 0.0, syy = 0.0, szz = 0.0, sxy = 0.0, sxz = 0.0, syz = 0.0;  // sum w rho r r^T
    int64_t inside = 0;

    Moments operator+(const Moments& o) const {
        Moments r;
        r.weight = weight + o.weight;
        r.mass = mass + o.mass;
        r.mx = mx + o.mx;
        r.my = my + o.my;
        r.mz = mz + o.mz;
        r.sxx = sxx + o.sxx;
        r.syy = syy + o.syy;
        r.szz = szz + o.szz;
        r.sxy = sxy + o.sxy;
        r.sxz = sxz + o.sxz;
        r.syz = syz + o.syz;
        r.inside = inside + o.inside;
        return r;
    }
};

template <bool kWithDensity>
Moments accumulate(const LevelSet& ls, const ScalarGrid* density, VolumeMethod method,
                   const Vec3d& ref) {
    const GridShape& s = ls.shape();
    const double h = s.spacing;
    const float hf = s.spacing;
    const float eps = kOccupancyWidthCells * hf;
    const bool subCell = method == VolumeMethod::SubCell;
    return parallelReduce<Moments>(
        0, s.size.z, 1, Moments{},
        [&](int64_t k0, int64_t k1) {
            Moments acc;
            for (int k = int(k0); k < int(k1); ++k) {
                const double z = double(s.origin.z) + (k + 0.5) * h - ref.z;
                for (int j = 0; j < s.size.y; ++j) {
                    const double y = double(s.origin.y) + (j + 0.5) * h - ref.y;
                    const int64_t row = ls.phi.index(0, j, k);
                    // Row sums of w, w rho, w rho x, w rho x^2; y and z are constant along the
                    // row, so the other moments follow from these.
                    double sw = 0.0, s0 = 0.0, s1 = 0.0, s2 = 0.0;
                    for (int i = 0; i < s.size.x; ++i) {
                        const float phi = ls.phi[row + i];
                        if (phi < 0.0f) ++acc.inside;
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
                        const double m = double(w) * double((*density)[row + i]);
                        const double x = double(s.origin.x) + (i + 0.5) * h - ref.x;
                        s0 += m;
                        s1 += m * x;
                        s2 += m * x * x;
                    }
                    acc.weight += sw;
                    acc.mass += s0;
                    acc.mx += s1;
                    acc.my += y * s0;
                    acc.mz += z * s0;
                    acc.sxx += s2;
                    acc.syy += y * y * s0;
                    acc.szz += z * z * s0;
                    acc.sxy += y * s1;
                    acc.sxz += z * s1;
                    acc.syz += y * z * s0;
                }
            }
            return acc;
        },
        [](const Moments& a, const Moments& b) { return a + b; });
}

Vec3d gridCenter(const GridShape& s) { return Vec3d(s.origin) + 0.5 * Vec3d(s.extent()); }

}  // namespace

double computeVolume(const LevelSet& levelSet, VolumeMethod method) {
    const double h = levelSet.spacing();
    const Moments m = accumulate<false>(levelSet, nullptr, method, gridCenter(levelSet.shape()));
    return m.weight * h * h * h;  // dV * #D (or sum of occupancies)
}

MassProperties computeMassProperties(const LevelSet& levelSet, const ScalarGrid& density,
                                     VolumeMethod method) {
    CORRODE_ASSERT(density.shape() == levelSet.shape(), "density must share the level set's grid");
    const GridShape& s = levelSet.shape();
    const double h = s.spacing;
    const double dv = h * h * h;
    const Vec3d ref = gridCenter(s);
    const Moments m = accumulate<true>(levelSet, &density, method, ref);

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

Mat3d rotateInertia(const Mat3d& inertia, const Mat3d& rotation) {
    return rotation * inertia * glm::transpose(rotation);
}

Mat3d rotateInertia(const Mat3d& inertia, const Quat& rotation) {
    return rotateInertia(inertia, Mat3d(glm::mat3_cast(rotation)));
}

}  // namespace corrode
