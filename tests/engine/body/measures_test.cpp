#include <gtest/gtest.h>

#include <cmath>

#include "body/measures.h"
#include "core/parallel.h"
#include "model/build.h"
#include "model/density.h"
#include "model/sdf.h"

namespace corrode {
namespace {

using ThreadGuard = ScopedThreadCount;  // restores the thread count on exit

constexpr float kBand = 4.0f;
constexpr double kRho = 1000.0;  // kg/m^3

struct Body {
    LevelSet ls;
    ScalarGrid rho;
};

// A shape on a grid fit to its bounds (`res` cells along the longest axis), uniform density.
Body makeBody(const Sdf& s, int res, const Vec3& shiftCells = Vec3(0.0f)) {
    Body b;
    GridShape gs = fitGridShape(s.bounds(), res, kBand);
    gs.origin += shiftCells * gs.spacing;
    buildLevelSet(s, gs, kBand, &b.ls);
    DensityDef d;
    d.base = float(kRho);
    fillDensity(d, gs, &b.rho);
    return b;
}

double relErr(double got, double want) { return std::abs(got - want) / std::abs(want); }

// Largest entry of |A - B| relative to the largest entry of |B|.
double matRelErr(const Mat3d& a, const Mat3d& b) {
    double diff = 0.0, scale = 0.0;
    for (int c = 0; c < 3; ++c)
        for (int r = 0; r < 3; ++r) {
            diff = std::max(diff, std::abs(a[c][r] - b[c][r]));
            scale = std::max(scale, std::abs(b[c][r]));
        }
    return diff / scale;
}

Mat3d boxInertia(double mass, const Vec3d& half) {
    Mat3d I(0.0);
    I[0][0] = mass * (half.y * half.y + half.z * half.z) / 3.0;
    I[1][1] = mass * (half.x * half.x + half.z * half.z) / 3.0;
    I[2][2] = mass * (half.x * half.x + half.y * half.y) / 3.0;
    return I;
}

TEST(Measures, OccupancyWeightsCancelTheCurvatureBias) {
    const float h = 0.1f;
    EXPECT_EQ(cellOccupancy(-0.15f, h), 1.0f);
    EXPECT_EQ(cellOccupancy(0.15f, h), 0.0f);
    EXPECT_FLOAT_EQ(cellOccupancy(0.0f, h), 0.5f);
    // Midpoint sums over [0, 1.5 h] with 3000 steps: quadrature error ~1e-7 relative.
    const int n = 3000;
    const double dt = 0.15 / n;
    double zeroth = 0.0, first = 0.0;
    for (int i = 0; i < n; ++i) {
        const float t = float((i + 0.5) * dt);
        const float w = cellOccupancy(t, h);
        EXPECT_NEAR(w + cellOccupancy(-t, h), 1.0f, 1e-6f);  // w(x) + w(-x) = 1 (float sums)
        EXPECT_GE(w, -0.051f);  // small overshoot only: the minimum is -0.0503 at phi = 0.75 h
        EXPECT_LE(cellOccupancy(-t, h), 1.051f);
        zeroth += w * dt;
        first += w * t * dt;
    }
    // The tail's first moment vanishes (that is what removes the O(e^2) curvature bias); for
    // the plain H_1.5h it would be 0.0327 (1.5 h)^2 = 7.4e-4 m^2 here.
    EXPECT_NEAR(first, 0.0, 1e-7);
    EXPECT_GT(zeroth, 0.0);
}

TEST(Measures, SphereVolumeMassAndInertia) {
    // R = 0.5 at 64^3: h = 1/54, R = 27 cells.
    const double R = 0.5;
    for (const Vec3 shift : {Vec3(0.0f), Vec3(0.31f, 0.17f, 0.43f)}) {
        const Body b = makeBody(sphere(float(R)), 64, shift);
        const double V = 4.0 / 3.0 * kPi * R * R * R, M = kRho * V, I = 0.4 * M * R * R;
        const MassProperties sub = computeMassProperties(b.ls, b.rho, VolumeMethod::SubCell);
        const MassProperties cnt = computeMassProperties(b.ls, b.rho, VolumeMethod::CellCount);
        // Sub-cell: the weights cancel the O(eps^2) curvature bias; measured 0.001 % (volume and
        // inertia). The target is 1 %; 0.05 % holds the method to what it does, with margin.
        EXPECT_LT(relErr(sub.volume, V), 5e-4) << sub.volume / V - 1.0;
        EXPECT_LT(relErr(sub.mass, M), 5e-4);
        EXPECT_LT(relErr(sub.inertia[0][0], I), 5e-4) << sub.inertia[0][0] / I - 1.0;
        EXPECT_LT(relErr(sub.inertia[1][1], I), 5e-4);
        EXPECT_LT(relErr(sub.inertia[2][2], I), 5e-4);
        EXPECT_LT(std::abs(sub.inertia[0][1]) / I, 1e-3);  // symmetric shape: no products
        // Cell count (the paper's): surface cells count fully or not at all, O(h/R) = 4 %
        // bound, in practice much better for a sphere as errors cancel; 2 %.
        EXPECT_LT(relErr(cnt.volume, V), 0.02) << cnt.volume / V - 1.0;
        EXPECT_LT(relErr(cnt.inertia[0][0], I), 0.03);
        EXPECT_EQ(cnt.insideCells, sub.insideCells);
        // Centre of mass: the sphere's centre (the grid is shifted, the shape is not).
        EXPECT_LT(glm::length(sub.centerOfMass), 1e-3 * b.ls.spacing());
    }
}

TEST(Measures, BoxVolumeAndInertiaWithSharpEdges) {
    // Boxes are the hard case for an occupancy estimate: edges and corners. Half extents
    // (0.5, 0.3, 0.2) m, faces aligned with cell faces and shifted to arbitrary sub-cell offsets.
    const Vec3d half(0.5, 0.3, 0.2);
    for (const Vec3 shift : {Vec3(0.0f), Vec3(0.5f), Vec3(0.37f, 0.21f, 0.13f), Vec3(0.8f, 0.05f, 0.66f)}) {
        const Body b = makeBody(box(Vec3(half)), 64, shift);
        const double V = 8.0 * half.x * half.y * half.z, M = kRho * V;
        const MassProperties sub = computeMassProperties(b.ls, b.rho, VolumeMethod::SubCell);
        // Flat faces sum exactly (the kernel's spectrum vanishes at the grid frequencies) and the
        // edges' O(eps^2) bias cancels; measured volume < 0.03 %, inertia < 0.09 % over these
        // offsets. Tolerances 0.1 % and 0.3 % (target 1 %).
        EXPECT_LT(relErr(sub.volume, V), 0.001) << shift.x << ": " << sub.volume / V - 1.0;
        EXPECT_LT(matRelErr(sub.inertia, boxInertia(M, half)), 0.003) << shift.x;
        // Cell count: each face may gain or miss up to half a cell layer, so the bound is
        // h (1/(2a) + 1/(2b) + 1/(2c)) = 9.6 % here (h = 1/54 m); measured up to 4 %; 10 %.
        const MassProperties cnt = computeMassProperties(b.ls, b.rho, VolumeMethod::CellCount);
        EXPECT_LT(relErr(cnt.volume, V), 0.10) << shift.x;
    }
}

TEST(Measures, RotatedBoxInertiaIsRotated) {
    // I_world = R I R^T (the rotation of the closed form); the grid sees a box at an angle.
    const Vec3d half(0.5, 0.3, 0.2);
    const Quat q = glm::angleAxis(0.6f, glm::normalize(Vec3(1.0f, 2.0f, 3.0f)));
    const Body b = makeBody(rotate(box(Vec3(half)), q), 64);
    const double M = kRho * 8.0 * half.x * half.y * half.z;
    const MassProperties sub = computeMassProperties(b.ls, b.rho, VolumeMethod::SubCell);
    const Mat3d expect = rotateInertia(boxInertia(M, half), q);
    // The rotated box spans the 64 cells diagonally, so it has fewer cells across (about 40 on
    // its long axis); measured inertia 0.013 %, mass 0.004 %; 0.3 % and 0.1 % (target 1 %).
    EXPECT_LT(matRelErr(sub.inertia, expect), 0.003);
    EXPECT_LT(relErr(sub.mass, M), 0.001);
    // Same as rotating the computed axis-aligned inertia (the sum of both errors above).
    const Body axis = makeBody(box(Vec3(half)), 64);
    const MassProperties a = computeMassProperties(axis.ls, axis.rho, VolumeMethod::SubCell);
    EXPECT_LT(matRelErr(sub.inertia, rotateInertia(a.inertia, q)), 0.006);
}

TEST(Measures, RotateInertiaMatchesRIRt) {
    Mat3d I(0.0);
    I[0][0] = 1.0;
    I[1][1] = 2.0;
    I[2][2] = 3.0;
    // 90 degrees about z: x -> y, so the x moment moves to the y axis.
    const Quat q = glm::angleAxis(float(kPi / 2), Vec3(0.0f, 0.0f, 1.0f));
    const Mat3d r = rotateInertia(I, q);
    EXPECT_NEAR(r[0][0], 2.0, 1e-6);  // float quaternion: ~1e-7 rounding
    EXPECT_NEAR(r[1][1], 1.0, 1e-6);
    EXPECT_NEAR(r[2][2], 3.0, 1e-6);
    EXPECT_NEAR(r[0][1], 0.0, 1e-6);
}

TEST(Measures, CentreOfMassOfOffsetAndLayeredShapes) {
    // An offset sphere: the centre of mass is its centre, in the grid's (local) frame.
    const Vec3 c(0.3f, -0.2f, 0.1f);
    const Body s = makeBody(translate(sphere(0.25f), c), 48);
    const MassProperties ms = computeMassProperties(s.ls, s.rho, VolumeMethod::SubCell);
    // Symmetric discretisation errors cancel: well under a hundredth of a cell.
    EXPECT_LT(glm::length(ms.centerOfMass - Vec3d(c)), 0.01 * s.ls.spacing());

    // A box of two materials split at x = 0: left 1000, right 3000 kg/m^3.
    // com_x = (1000 (-a/2) + 3000 (a/2)) / 4000 = a/4 for half extent a.
    const float a = 0.4f;
    Body l = makeBody(box(Vec3(a, 0.2f, 0.2f)), 48);
    fillDensity([](const Vec3& p) { return p.x < 0.0f ? 1000.0f : 3000.0f; }, l.ls.shape(), &l.rho);
    const MassProperties ml = computeMassProperties(l.ls, l.rho, VolumeMethod::SubCell);
    // The material boundary sits on cell faces (x = 0 is a face for this centred grid), so the
    // only error is the box's own (< 0.3 % of its extent).
    EXPECT_NEAR(ml.centerOfMass.x, a / 4.0, 0.003 * a);
    EXPECT_NEAR(ml.centerOfMass.y, 0.0, 1e-6);
    EXPECT_NEAR(ml.mass, 2000.0 * 8.0 * a * 0.2 * 0.2, 0.003 * ml.mass);
}

TEST(Measures, IdenticalForOneAndTwoThreads) {
    ThreadGuard guard;
    Body b = makeBody(smoothUnite(torus(0.4f, 0.15f), box(Vec3(0.2f, 0.5f, 0.1f)), 0.1f), 48);
    DensityDef d;
    d.kind = DensityKind::Noise;
    d.base = 2000.0f;
    d.amplitude = 800.0f;
    fillDensity(d, b.ls.shape(), &b.rho);
    for (VolumeMethod m : {VolumeMethod::CellCount, VolumeMethod::SubCell}) {
        setThreadCount(1);
        const MassProperties one = computeMassProperties(b.ls, b.rho, m);
        const double v1 = computeVolume(b.ls, m);
        setThreadCount(2);
        const MassProperties two = computeMassProperties(b.ls, b.rho, m);
        const double v2 = computeVolume(b.ls, m);
        // Bitwise: the reduction order is fixed by the slices, not the threads.
        EXPECT_EQ(one.volume, two.volume);
        EXPECT_EQ(one.mass, two.mass);
        EXPECT_EQ(one.centerOfMass, two.centerOfMass);
        EXPECT_EQ(one.inertia, two.inertia);
        EXPECT_EQ(v1, v2);
        EXPECT_EQ(v1, one.volume);
    }
}

}  // namespace
}  // namespace corrode
