// The fluid's speed kernels against plain references (issue 24, Performance): each optimized
// kernel gives the same bits as a straightforward version of the same arithmetic.
//   ConservativeTransport: advectConservative (rows without an open cell skipped, raw strides)
//   against the per-face, per-cell version it replaced (kept here verbatim), on a box with
//   solids, stranded content, negative values, open and inflow faces, over several steps.
//   ExtrapolationLayer: fluidkernels::extrapolateRun (fluid_kernels.h) against the per-face loop
//   of one extrapolation layer it replaced in fluid.cpp, on whole rows and on runs that start and
//   end anywhere.
//   ViscosityRun: fluidkernels::viscosityRun against fluid.cpp's per-face viscosity loop (inner
//   faces), explicit and implicit, with liquid, air and closed (solid) neighbours.
//   AssembleRun: fluidkernels::assembleRun against project()'s per-cell Poisson assembly (inner
//   cells): couplings, diagonal (ghost-fluid air terms, sealed cells), rhs and the active mask.
//   SemiLagrangianSampling: fluidkernels::macVelocity4 and locate4 (advectFields' pass 1) against
//   fluid.cpp's VelocitySampler and Sampler::locate, one position at a time, kept here verbatim.
//   PhiSampling: fluidkernels::sampleClamped4 and rangeClamped4 (LiquidSurface::advectPhi)
//   against liquid_surface.cpp's GridView sample and range (verbatim).
//   VelocityLaneSample: fluidkernels::sampleLanes4 (advectPhi's velocity at the midpoints) against
//   liquid_surface.cpp's Vec4View::sample (verbatim, 8-lane vectors).
//   TrilinearFour: fluidkernels::tri4 (advectFields' field samples and ranges, four at a time)
//   against fluid.cpp's Sampler::at and rangeAt (verbatim), flat axes included.
//   CellVelocityRun: fluidkernels::cellVelocityRun (LiquidSurface::buildVelocity's inner cells)
//   against the per-cell loop it replaced, runs of every length and start, -0 and large values.
#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <cstdint>
#include <cstring>

#include "core/parallel.h"
#include "fluid/conservative_transport.h"
#include "fluid/fluid_kernels.h"

namespace corrode {
namespace {

// ---- reference: advectConservative as it was before the row skipping (plain loops) ----------

inline float minmod(float a, float b) {
    if (a * b <= 0.0f) return 0.0f;
    return std::abs(a) < std::abs(b) ? a : b;
}

double referenceAdvectConservative(const MacGrid& mac, const std::vector<uint8_t>& liquidCell,
                          const ScalarGrid& solidPhi, const ScalarGrid* const faceWeight[3],
                          const TransportBorder& border, float dt, ScalarGrid* conc,
                          ConservativeTransportScratch* scratch) {
    ScalarGrid& c = *conc;
    const GridShape& shape = c.shape();
    const Vec3i n = shape.size;
    const int64_t cells = shape.cellCount();
    if (cells == 0 || !(dt > 0.0f)) return 0.0;
    ConservativeTransportScratch& s = *scratch;
    const float h = shape.spacing;
    const float dth = dt / h;
    const int64_t sy = n.x, sz = int64_t(n.x) * n.y;
    const int64_t stride[3] = {1, sy, sz};
    const bool solids = solidPhi.cellCount() == cells;
    s.open.resize(size_t(cells));
    s.ratio.resize(size_t(cells));
    s.stranded.resize(size_t(cells));
    s.slab.assign(size_t(n.z), 0.0);
    for (int a = 0; a < 3; ++a) s.flux[a].resize(size_t(mac.component(a).cellCount()));
    uint8_t* open = s.open.data();
    parallelFor(0, n.z, 1, [&](int64_t k0, int64_t k1) {
        for (int64_t i = k0 * sz; i < k1 * sz; ++i)
            open[i] = liquidCell[size_t(i)] && (!solids || solidPhi[i] > 0.0f) ? 1 : 0;
    });
    // Calls fn(neighbour index) for each face neighbour of cell (i, j, k).
    auto neighbours = [&](int i, int j, int k, int64_t at, const auto& fn) {
        if (i > 0) fn(at - 1);
        if (i < n.x - 1) fn(at + 1);
        if (j > 0) fn(at - sy);
        if (j < n.y - 1) fn(at + sy);
        if (k > 0) fn(at - sz);
        if (k < n.z - 1) fn(at + sz);
    };

    // 0. Stranded content goes to the open neighbours.
    float* share = s.stranded.data();
    parallelFor(0, n.z, 1, [&](int64_t k0, int64_t k1) {
        for (int k = int(k0); k < int(k1); ++k)
            for (int j = 0; j < n.y; ++j)
                for (int i = 0; i < n.x; ++i) {
                    const int64_t at = c.index(i, j, k);
                    share[at] = 0.0f;
                    if (open[at] || c[at] == 0.0f) continue;
                    int m = 0;
                    neighbours(i, j, k, at, [&](int64_t nb) { m += open[nb]; });
                    if (m > 0) share[at] = c[at] / float(m);
                }
    });
    parallelFor(0, n.z, 1, [&](int64_t k0, int64_t k1) {
        for (int k = int(k0); k < int(k1); ++k)
            for (int j = 0; j < n.y; ++j)
                for (int i = 0; i < n.x; ++i) {
                    const int64_t at = c.index(i, j, k);
                    if (!open[at]) {
                        if (share[at] != 0.0f) c[at] = 0.0f;
                        continue;
                    }
                    float add = 0.0f;
                    neighbours(i, j, k, at, [&](int64_t nb) { add += share[nb]; });
                    if (add != 0.0f) c[at] += add;
                }
    });

    // 1. Face fluxes (concentration units: the change they make in a cell).
    for (int a = 0; a < 3; ++a) {
        const ScalarGrid& u = mac.component(a);
        const ScalarGrid& wgt = *faceWeight[a];
        const Vec3i fn = u.size();
        float* flux = s.flux[a].data();
        const int64_t st = stride[a];
        const bool passLo = border.passes[2 * a], passHi = border.passes[2 * a + 1];
        const float inLo = border.inflow[2 * a], inHi = border.inflow[2 * a + 1];
        parallelFor(0, fn.z, 1, [&](int64_t k0, int64_t k1) {
            for (int k = int(k0); k < int(k1); ++k)
                for (int j = 0; j < fn.y; ++j)
                    for (int i = 0; i < fn.x; ++i) {
                        const int64_t f = u.index(i, j, k);
                        const Vec3i cf(i, j, k);
                        const int along = cf[a];
                        float v = u[f] * wgt[f];
                        float out = 0.0f;
                        if (v != 0.0f) {
                            // Cells: R = the face's index, L = R - e_a.
                            const int64_t r = along < n[a] ? c.index(i, j, k) : -1;
                            const int64_t l =
                                along > 0 ? c.index(i - (a == 0), j - (a == 1), k - (a == 2)) : -1;
                            if (along == 0) {  // the - border face: outward is v < 0
                                if (passLo && open[r])
                                    out = v < 0.0f ? v * dth * std::max(c[r], 0.0f) : v * dth * inLo;
                            } else if (along == n[a]) {  // the + border face: outward is v > 0
                                if (passHi && open[l])
                                    out = v > 0.0f ? v * dth * std::max(c[l], 0.0f) : v * dth * inHi;
                            } else if (open[l] && open[r]) {
                                const float nu = std::min(std::abs(v) * dth, 1.0f);
                                int64_t up, down, upup;
                                bool hasUpup;
                                if (v > 0.0f) {
                                    up = l, down = r, upup = l - st, hasUpup = along - 1 > 0;
                                } else {
                                    up = r, down = l, upup = r + st, hasUpup = along + 1 < n[a];
                                }
                                const float cu = std::max(c[up], 0.0f);
                                float slope = 0.0f;
                                if (hasUpup && open[upup])
                                    slope = minmod(std::max(c[down], 0.0f) - cu, cu - std::max(c[upup], 0.0f));
                                const float face = std::max(cu + 0.5f * (1.0f - nu) * slope, 0.0f);
                                out = v * dth * face;
                            }
                        }
                        flux[f] = out;
                    }
        });
    }

    // 2. Limiter: outgoing fluxes of a cell at most its content.
    auto faceIndex = [&](int a, int i, int j, int k) { return mac.component(a).index(i, j, k); };
    float* ratio = s.ratio.data();
    parallelFor(0, n.z, 1, [&](int64_t k0, int64_t k1) {
        for (int k = int(k0); k < int(k1); ++k)
            for (int j = 0; j < n.y; ++j)
                for (int i = 0; i < n.x; ++i) {
                    const int64_t at = c.index(i, j, k);
                    float outgoing = 0.0f;
                    for (int a = 0; a < 3; ++a) {
                        const float fl = s.flux[a][size_t(faceIndex(a, i, j, k))];
                        const float fh = s.flux[a][size_t(faceIndex(a, i + (a == 0), j + (a == 1), k + (a == 2)))];
                        outgoing += std::max(-fl, 0.0f) + std::max(fh, 0.0f);
                    }
                    const float content = std::max(c[at], 0.0f);
                    ratio[at] = outgoing > content ? (outgoing > 0.0f ? content / outgoing : 0.0f) : 1.0f;
                }
    });

    // 3. Update, and the border's net outflow.
    const double cellVolume = double(h) * h * h;
    parallelFor(0, n.z, 1, [&](int64_t k0, int64_t k1) {
        for (int k = int(k0); k < int(k1); ++k) {
            double borderSum = 0.0;
            for (int j = 0; j < n.y; ++j)
                for (int i = 0; i < n.x; ++i) {
                    const int64_t at = c.index(i, j, k);
                    const Vec3i cell(i, j, k);
                    float d = 0.0f;
                    for (int a = 0; a < 3; ++a) {
                        const int64_t st = stride[a];
                        // The - face: flux > 0 comes in from L (scaled by L's ratio, 1 at the border).
                        const float fl = s.flux[a][size_t(faceIndex(a, i, j, k))];
                        if (fl > 0.0f) {
                            const float rl = cell[a] > 0 ? ratio[at - st] : 1.0f;
                            d += fl * rl;
                            if (cell[a] == 0) borderSum -= double(fl);
                        } else if (fl < 0.0f) {
                            d += fl * ratio[at];
                            if (cell[a] == 0) borderSum -= double(fl * ratio[at]);
                        }
                        // The + face: flux > 0 leaves to R, < 0 comes in from R.
                        const float fh =
                            s.flux[a][size_t(faceIndex(a, i + (a == 0), j + (a == 1), k + (a == 2)))];
                        if (fh > 0.0f) {
                            d -= fh * ratio[at];
                            if (cell[a] == n[a] - 1) borderSum += double(fh * ratio[at]);
                        } else if (fh < 0.0f) {
                            const float rr = cell[a] < n[a] - 1 ? ratio[at + st] : 1.0f;
                            d -= fh * rr;
                            if (cell[a] == n[a] - 1) borderSum += double(fh);
                        }
                    }
                    if (d != 0.0f) c[at] += d;
                }
            s.slab[size_t(k)] = borderSum;
        }
    });
    double out = 0.0;
    for (double b : s.slab) out += b;
    return out * cellVolume;
}


// ---- test data --------------------------------------------------------------------------------

uint64_t mix(uint64_t x) {
    x += 0x9E3779B97F4A7C15ull;
    x = (x ^ (x >> 30)) * 0xBF58476D1CE4E5B9ull;
    x = (x ^ (x >> 27)) * 0x94D049BB133111EBull;
    return x ^ (x >> 31);
}
// Uniform in [lo, hi) from (seed, index).
float rnd(uint64_t seed, int64_t i, float lo, float hi) {
    return lo + (hi - lo) * float(mix(seed * 0x100000001B3ull ^ uint64_t(i)) >> 40) * (1.0f / 16777216.0f);
}

bool sameBits(const ScalarGrid& a, const ScalarGrid& b, int64_t* firstDiff) {
    for (int64_t i = 0; i < a.cellCount(); ++i)
        if (std::memcmp(&a[i], &b[i], sizeof(float)) != 0) {
            *firstDiff = i;
            return false;
        }
    return true;
}

struct TransportCase {
    GridShape cells;
    MacGrid mac;
    ScalarGrid conc, solidPhi, weight[3];
    std::vector<uint8_t> liquid;
    TransportBorder border;

    TransportCase(bool withSolids, uint64_t seed) {
        cells.size = Vec3i(21, 13, 17);  // odd, unequal sizes: a stride mixed up shows
        cells.spacing = 0.05f;
        mac.reset(cells);
        conc.reset(cells, 0.0f);
        for (int a = 0; a < 3; ++a) {
            weight[a].reset(faceShape(cells, a), 1.0f);
            ScalarGrid& u = mac.component(a);
            for (int64_t f = 0; f < u.cellCount(); ++f) {
                u[f] = rnd(seed, f + 1000000 * a, -1.5f, 1.5f);  // up to Courant ~0.9 at dt 0.03
                const float w = rnd(seed + 7, f + 1000000 * a, -0.3f, 1.3f);
                weight[a][f] = std::clamp(w, 0.0f, 1.0f);
            }
        }
        liquid.assign(size_t(cells.cellCount()), 0);
        const Vec3i n = cells.size;
        for (int k = 0; k < n.z; ++k)
            for (int j = 0; j < n.y; ++j)
                for (int i = 0; i < n.x; ++i) {
                    const int64_t c = conc.index(i, j, k);
                    // A liquid slab in the lower part with holes, whole empty rows above it.
                    const bool in = j < 8 && rnd(seed + 3, c, 0.0f, 1.0f) < 0.85f;
                    liquid[size_t(c)] = in ? 1 : 0;
                    const float v = rnd(seed + 5, c, -0.2f, 3.0f);
                    // Content in the liquid, some stranded outside it, a few negative values.
                    conc[c] = in || rnd(seed + 9, c, 0.0f, 1.0f) < 0.1f ? v : 0.0f;
                }
        if (withSolids) {
            solidPhi.reset(cells, 1.0f);
            for (int64_t c = 0; c < cells.cellCount(); ++c)
                solidPhi[c] = rnd(seed + 11, c, -0.2f, 1.0f);
        }
        border.passes[0] = true;  // -x open
        border.passes[3] = true;  // +y inflow
        border.inflow[3] = 0.7f;
        border.passes[5] = true;  // +z inflow
        border.inflow[5] = 1.25f;
    }
};

// One sub-step of the fast transport on `a` and of the plain reference on `b` (the same case),
// the weights a's: adds a failure for the first cell whose bits differ (counted in *differ) and
// for a border outflow that differs; returns the fast one's outflow.
double transportBothAndCompare(TransportCase& a, TransportCase& b, ConservativeTransportScratch* sa,
                               ConservativeTransportScratch* sb, int step, int* differ) {
    const ScalarGrid* wa[3] = {&a.weight[0], &a.weight[1], &a.weight[2]};
    const double outFast = advectConservative(a.mac, a.liquid, a.solidPhi, wa, a.border, 0.03f, &a.conc, sa);
    const double outRef = referenceAdvectConservative(b.mac, b.liquid, b.solidPhi, wa, b.border, 0.03f, &b.conc, sb);
    int64_t at = -1;
    if (!sameBits(a.conc, b.conc, &at)) {
        ++*differ;
        ADD_FAILURE() << "step " << step << " cell " << at << ": " << a.conc[at] << " vs reference " << b.conc[at];
    }
    EXPECT_EQ(std::memcmp(&outFast, &outRef, sizeof(double)), 0) << "border outflow " << outFast << " vs " << outRef;
    return outFast;
}

TEST(FluidKernels, ConservativeTransportMatchesThePlainVersionBitForBit) {
    const int saved = threadCount();
    for (int solids = 0; solids < 2; ++solids)
        for (int threads : {1, 2}) {
            setThreadCount(threads);
            TransportCase a(solids != 0, 42 + uint64_t(solids));
            TransportCase b(solids != 0, 42 + uint64_t(solids));
            ConservativeTransportScratch sa, sb;
            int steps = 0, differ = 0;
            double worstOut = 0.0;
            for (int step = 0; step < 6; ++step) {
                worstOut = std::max(worstOut, std::abs(transportBothAndCompare(a, b, &sa, &sb, step, &differ)));
                ++steps;
            }
            std::printf("[ conservative transport ] solids %d, %d threads: %d steps, %d differ "
                        "(bitwise; tolerance 0), border outflow up to %.3g\n",
                        solids, threads, steps, differ, worstOut);
        }
    setThreadCount(saved);
}

// The rows without sediment skipped (advectConservative's rowLive): sediment in one corner of the
// liquid only (a few negative values elsewhere, which carry nothing either), the border's faces
// open or inflow of clean liquid; six sub-steps spread it. Bitwise the plain version.
TEST(FluidKernels, ConservativeTransportSkipsTheRowsWithoutSedimentBitForBit) {
    const int saved = threadCount();
    for (int solids = 0; solids < 2; ++solids)
        for (int threads : {1, 2}) {
            setThreadCount(threads);
            TransportCase a(solids != 0, 77 + uint64_t(solids));
            TransportCase b(solids != 0, 77 + uint64_t(solids));
            for (TransportCase* t : {&a, &b}) {
                t->border.inflow[3] = t->border.inflow[5] = 0.0f;  // clean liquid comes in
                const Vec3i n = t->cells.size;
                for (int k = 0; k < n.z; ++k)
                    for (int j = 0; j < n.y; ++j)
                        for (int i = 0; i < n.x; ++i) {
                            float& v = t->conc.at(i, j, k);
                            if (!(i < 6 && j < 4 && k < 5)) v = v < 0.0f ? v : 0.0f;
                        }
            }
            int64_t liveRows = 0, rows = 0;
            ConservativeTransportScratch sa, sb;
            int differ = 0;
            for (int step = 0; step < 6; ++step) {
                transportBothAndCompare(a, b, &sa, &sb, step, &differ);
                if (step == 0)
                    for (size_t r = 0; r < sa.rowOpen.size(); ++r) {
                        liveRows += sa.rowShare[r];  // (the rows with sediment, after the call)
                        rows += sa.rowOpen[r];
                    }
            }
            EXPECT_GT(liveRows, 0);
            EXPECT_LT(liveRows, rows);
            std::printf("[ conservative transport, rows skipped ] solids %d, %d threads: %lld of %lld open rows "
                        "hold sediment at the start; 6 steps, %d differ (bitwise; tolerance 0)\n",
                        solids, threads, (long long)liveRows, (long long)rows, differ);
        }
    setThreadCount(saved);
}

// One layer of the velocity extrapolation as fluid.cpp's loop did it, face by face.
void referenceExtrapolateRun(float* u, const uint8_t* valid, const float* wgt, uint8_t* next,
                             int64_t sy, int64_t sz, int64_t b, int count) {
    for (int64_t idx = b; idx < b + count; ++idx) {
        next[size_t(idx)] = valid[size_t(idx)];
        if (valid[size_t(idx)] || wgt[idx] == 0.0f) continue;
        float sum = 0;
        int cnt = 0;
        auto nb = [&](int64_t o) {
            if (valid[size_t(idx + o)]) {
                sum += u[idx + o];
                ++cnt;
            }
        };
        nb(-1);
        nb(1);
        nb(-sy);
        nb(sy);
        nb(-sz);
        nb(sz);
        if (cnt > 0) {
            u[idx] = sum / float(cnt);
            next[size_t(idx)] = 1;
        }
    }
}

TEST(FluidKernels, ExtrapolationLayerMatchesThePlainLoopBitForBit) {
    const int nx = 23, ny = 11, nz = 9;
    const int64_t sy = nx, sz = int64_t(nx) * ny, total = sz * nz;
    int checked = 0, written = 0, differ = 0;
    // Valid fractions 0.4 .. 0.9: the last seeds have many runs of four valid faces (the kernel's
    // early out).
    for (uint64_t seed = 1; seed <= 6; ++seed) {
        std::vector<float> u(static_cast<size_t>(total)), wgt(static_cast<size_t>(total));
        std::vector<uint8_t> valid(static_cast<size_t>(total)), nextA(valid.size(), 7), nextB(valid.size(), 7);
        for (int64_t f = 0; f < total; ++f) {
            u[size_t(f)] = rnd(seed, f, -2.0f, 2.0f);
            if (f % 17 == 0) u[size_t(f)] = -0.0f;  // signed zeros in the sums
            wgt[size_t(f)] = rnd(seed + 1, f, 0.0f, 1.0f) < 0.2f ? 0.0f : 1.0f;
            valid[size_t(f)] = rnd(seed + 2, f, 0.0f, 1.0f) < 0.3f + 0.1f * float(seed) ? 1 : 0;
        }
        std::vector<float> uA = u, uB = u;
        for (int k = 1; k < nz - 1; ++k)
            for (int j = 1; j < ny - 1; ++j) {
                // Whole rows for the first seeds, runs from and to anywhere for the others.
                int a = 1, e = nx - 2;
                if (seed > 2) {
                    a = 1 + int(mix(seed * 131 + uint64_t(j + ny * k)) % 9);
                    e = std::max(a, nx - 2 - int(mix(seed * 977 + uint64_t(j + ny * k)) % 9));
                }
                const int64_t b = sy * j + sz * k + a;
                fluidkernels::extrapolateRun(uA.data(), valid.data(), wgt.data(), nextA.data(), sy,
                                             sz, b, e - a + 1);
                referenceExtrapolateRun(uB.data(), valid.data(), wgt.data(), nextB.data(), sy, sz, b,
                                        e - a + 1);
                checked += e - a + 1;
            }
        for (int64_t f = 0; f < total; ++f) {
            written += std::memcmp(&uB[size_t(f)], &u[size_t(f)], sizeof(float)) != 0;
            if (std::memcmp(&uA[size_t(f)], &uB[size_t(f)], sizeof(float)) != 0 ||
                nextA[size_t(f)] != nextB[size_t(f)]) {
                if (differ++ < 5)
                    ADD_FAILURE() << "seed " << seed << " face " << f << ": u " << uA[size_t(f)]
                                  << " vs reference " << uB[size_t(f)] << ", next "
                                  << int(nextA[size_t(f)]) << " vs " << int(nextB[size_t(f)]);
            }
        }
    }
    std::printf("[ extrapolation layer ] %d faces checked, %d extrapolated, %d differ (bitwise; "
                "tolerance 0)\n",
                checked, written, differ);
    EXPECT_GT(written, 100);
}

// The per-face viscosity update of fluid.cpp's applyViscosity for a face with every neighbour
// inside the grid (its border branch never taken), as it was written.
void referenceViscosityRun(const float* cur, const float* u0, const uint8_t* liquid,
                           const float* wgt, const float* sv, float* out, int64_t sy, int64_t sz,
                           int64_t b, int count, float alpha, bool isExplicit) {
    const int64_t st[3] = {1, sy, sz};
    for (int64_t idx = b; idx < b + count; ++idx) {
        if (!liquid[size_t(idx)]) {
            out[idx] = cur[idx];
            continue;
        }
        float sum = 0, selfCoef = 0, m = 0;
        for (int d = 0; d < 3; ++d)
            for (int side = 0; side < 2; ++side) {
                const int64_t o = idx + (side ? st[d] : -st[d]);
                if (liquid[size_t(o)]) {
                    sum += cur[o];
                    m += 1.0f;
                } else if (wgt[o] == 0.0f) {
                    sum += sv[o];
                    m += 1.0f;
                }
            }
        if (isExplicit)
            out[idx] = u0[idx] + alpha * (sum - (m + selfCoef) * u0[idx]);
        else
            out[idx] = (u0[idx] + alpha * sum) / (1.0f + alpha * (m + selfCoef));
    }
}

TEST(FluidKernels, ViscosityRunMatchesThePlainLoopBitForBit) {
    const int nx = 22, ny = 10, nz = 8;
    const int64_t sy = nx, sz = int64_t(nx) * ny, total = sz * nz;
    int checked = 0, differ = 0;
    for (int mode = 0; mode < 2; ++mode)
        for (uint64_t seed = 11; seed <= 13; ++seed) {
            std::vector<float> cur(static_cast<size_t>(total)), u0(cur.size()), wgt(cur.size()),
                sv(cur.size()), outA(cur.size(), 9.0f), outB(cur.size(), 9.0f);
            std::vector<uint8_t> liquid(cur.size());
            for (int64_t f = 0; f < total; ++f) {
                cur[size_t(f)] = rnd(seed, f, -2.0f, 2.0f);
                u0[size_t(f)] = rnd(seed + 1, f, -2.0f, 2.0f);
                sv[size_t(f)] = rnd(seed + 2, f, -1.0f, 1.0f);
                wgt[size_t(f)] = rnd(seed + 3, f, 0.0f, 1.0f) < 0.25f ? 0.0f : 1.0f;
                liquid[size_t(f)] = wgt[size_t(f)] > 0.0f && rnd(seed + 4, f, 0.0f, 1.0f) < 0.6f;
            }
            const bool isExplicit = mode == 0;
            const float alpha = isExplicit ? 0.11f : 2.5f;
            for (int k = 1; k < nz - 1; ++k)
                for (int j = 1; j < ny - 1; ++j) {
                    const int64_t b = sy * j + sz * k + 1;
                    fluidkernels::viscosityRun(cur.data(), u0.data(), liquid.data(), wgt.data(),
                                               sv.data(), outA.data(), sy, sz, b, nx - 2, alpha,
                                               isExplicit);
                    referenceViscosityRun(cur.data(), u0.data(), liquid.data(), wgt.data(), sv.data(),
                                          outB.data(), sy, sz, b, nx - 2, alpha, isExplicit);
                    checked += nx - 2;
                }
            for (int64_t f = 0; f < total; ++f)
                if (std::memcmp(&outA[size_t(f)], &outB[size_t(f)], sizeof(float)) != 0 &&
                    differ++ < 5)
                    ADD_FAILURE() << (isExplicit ? "explicit" : "implicit") << " face " << f << ": "
                                  << outA[size_t(f)] << " vs reference " << outB[size_t(f)];
        }
    std::printf("[ viscosity run ] %d faces checked (explicit and implicit), %d differ (bitwise; "
                "tolerance 0)\n",
                checked, differ);
    EXPECT_EQ(differ, 0);
}

TEST(FluidKernels, AssembleRunMatchesThePlainLoopBitForBit) {
    const int nx = 19, ny = 9, nz = 7;
    const int64_t sy = nx, sz = int64_t(nx) * ny, cells = sz * nz;
    const int64_t faces[3] = {int64_t(nx + 1) * ny * nz, int64_t(nx) * (ny + 1) * nz,
                              int64_t(nx) * ny * (nz + 1)};
    int checked = 0, unknowns = 0, differ = 0;
    for (uint64_t seed = 21; seed <= 24; ++seed) {
        std::vector<uint8_t> liquid(static_cast<size_t>(cells));
        std::vector<float> phi(liquid.size());
        std::vector<float> w[3], u[3], sv[3];
        for (int a = 0; a < 3; ++a) {
            w[a].resize(size_t(faces[a]));
            u[a].resize(size_t(faces[a]));
            sv[a].resize(size_t(faces[a]));
            for (int64_t f = 0; f < faces[a]; ++f) {
                const float r = rnd(seed + 10 * uint64_t(a), f, -0.4f, 1.4f);
                w[a][size_t(f)] = std::clamp(r, 0.0f, 1.0f);  // closed, partial and open faces
                u[a][size_t(f)] = rnd(seed + 1 + 10 * uint64_t(a), f, -1.0f, 1.0f);
                sv[a][size_t(f)] = rnd(seed + 2 + 10 * uint64_t(a), f, -0.5f, 0.5f);
            }
        }
        for (int64_t c = 0; c < cells; ++c) {
            liquid[size_t(c)] = rnd(seed + 5, c, 0.0f, 1.0f) < 0.65f;
            phi[size_t(c)] = liquid[size_t(c)] ? rnd(seed + 6, c, -0.05f, -1e-6f)
                                               : rnd(seed + 6, c, 0.0f, 0.05f);
        }
        // Outputs: A by the kernel, B by the plain loop; both start with junk.
        std::vector<float> axA(liquid.size(), 5.0f), ayA = axA, azA = axA, dA = axA, rA = axA;
        std::vector<float> axB = axA, ayB = axA, azB = axA, dB = axA, rB = axA;
        std::vector<uint8_t> actA(liquid.size(), 3), actB = actA;
        const int64_t hiOff[3] = {1, nx, sz};
        const int64_t st[3] = {1, sy, sz};
        for (int k = 1; k < nz - 1; ++k)
            for (int j = 1; j < ny - 1; ++j) {
                const int64_t row = sy * j + sz * k;
                const int64_t faceRow[3] = {int64_t(nx + 1) * (j + int64_t(ny) * k),
                                            int64_t(nx) * (j + int64_t(ny + 1) * k), row};
                fluidkernels::AssembleRow ar;
                ar.liquid = liquid.data() + row;
                ar.phi = phi.data() + row;
                for (int a = 0; a < 3; ++a) {
                    ar.w[a] = w[a].data() + faceRow[a];
                    ar.u[a] = u[a].data() + faceRow[a];
                    ar.sv[a] = sv[a].data() + faceRow[a];
                    ar.hiOff[a] = hiOff[a];
                }
                ar.sy = sy;
                ar.sz = sz;
                ar.thetaMin = 0.01f;
                ar.ax = axA.data() + row;
                ar.ay = ayA.data() + row;
                ar.az = azA.data() + row;
                ar.diag = dA.data() + row;
                ar.rhs = rA.data() + row;
                ar.active = actA.data() + row;
                fluidkernels::assembleRun(ar, 1, nx - 2);
                // The plain loop (fluid.cpp project(), inner cells: no border branch).
                for (int i = 1; i <= nx - 2; ++i) {
                    const int64_t c = row + i;
                    float* cp[3] = {axB.data(), ayB.data(), azB.data()};
                    axB[size_t(c)] = ayB[size_t(c)] = azB[size_t(c)] = 0.0f;
                    dB[size_t(c)] = 0.0f;
                    rB[size_t(c)] = 0.0f;
                    actB[size_t(c)] = 0;
                    ++checked;
                    if (!liquid[size_t(c)]) continue;
                    float diag = 0;
                    for (int a = 0; a < 3; ++a)
                        for (int side = 0; side < 2; ++side) {
                            const int64_t f = faceRow[a] + i + (side ? hiOff[a] : 0);
                            const float wf = w[a][size_t(f)];
                            if (wf <= 0.0f) continue;
                            const int64_t o = c + (side ? st[a] : -st[a]);
                            if (liquid[size_t(o)]) {
                                diag += wf;
                                if (side) cp[a][c] = wf;
                            } else {
                                const float theta = std::max(
                                    phi[size_t(c)] / (phi[size_t(c)] - phi[size_t(o)]), 0.01f);
                                diag += wf / theta;
                            }
                        }
                    if (diag <= 0.0f) continue;
                    float d = 0;
                    for (int a = 0; a < 3; ++a) {
                        const size_t lo = size_t(faceRow[a] + i), hi = size_t(faceRow[a] + i + hiOff[a]);
                        d += w[a][hi] * u[a][hi] + (1.0f - w[a][hi]) * sv[a][hi];
                        d -= w[a][lo] * u[a][lo] + (1.0f - w[a][lo]) * sv[a][lo];
                    }
                    dB[size_t(c)] = diag;
                    actB[size_t(c)] = 1;
                    rB[size_t(c)] = -d;
                    ++unknowns;
                }
            }
        auto same = [](const std::vector<float>& x, const std::vector<float>& y) {
            return std::memcmp(x.data(), y.data(), x.size() * sizeof(float)) == 0;
        };
        const bool ok = same(axA, axB) && same(ayA, ayB) && same(azA, azB) && same(dA, dB) &&
                        same(rA, rB) && actA == actB;
        if (!ok) {
            ++differ;
            ADD_FAILURE() << "seed " << seed << ": the assembly differs from the plain loop";
        }
    }
    std::printf("[ assemble run ] %d cells checked, %d unknowns, %d cases differ (bitwise; "
                "tolerance 0)\n",
                checked, unknowns, differ);
    EXPECT_GT(unknowns, 100);
}

// ---- reference: fluid.cpp's VelocitySampler and Sampler::locate, one position at a time ------

struct ReferenceVelocitySampler {
    const float* d[3];
    int64_t sy[3], sz[3];
    Vec3i cells{0};
    Vec3 origin{0.0f};
    float inv = 1.0f;

    static inline void axis(float g, int n, int* i, float* t) {
        g = std::min(std::max(g, 0.0f), float(n - 1));
        int ii = int(g);
        if (ii > n - 2) ii = n - 2;
        *i = ii;
        *t = g - float(ii);
    }
    static inline float tri(const float* c, int64_t sy, int64_t sz, float tx, float ty, float tz) {
        const float c00 = c[0] + (c[1] - c[0]) * tx;
        const float c10 = c[sy] + (c[sy + 1] - c[sy]) * tx;
        const float c01 = c[sz] + (c[sz + 1] - c[sz]) * tx;
        const float c11 = c[sz + sy] + (c[sz + sy + 1] - c[sz + sy]) * tx;
        const float c0 = c00 + (c10 - c00) * ty;
        const float c1 = c01 + (c11 - c01) * ty;
        return c0 + (c1 - c0) * tz;
    }
    inline Vec3 operator()(const Vec3& p) const {
        int full[3], half[3];
        float tf[3], th[3];
        for (int a = 0; a < 3; ++a) {
            const float g = (p[a] - origin[a]) * inv;  // face index coordinate along a
            axis(g, cells[a] + 1, &full[a], &tf[a]);
            axis(g - 0.5f, cells[a], &half[a], &th[a]);
        }
        Vec3 v;
        for (int a = 0; a < 3; ++a) {
            const int i = a == 0 ? full[0] : half[0], j = a == 1 ? full[1] : half[1],
                      k = a == 2 ? full[2] : half[2];
            const float tx = a == 0 ? tf[0] : th[0], ty = a == 1 ? tf[1] : th[1],
                        tz = a == 2 ? tf[2] : th[2];
            v[a] = tri(d[a] + i + sy[a] * j + sz[a] * k, sy[a], sz[a], tx, ty, tz);
        }
        return v;
    }
};

struct ReferenceLocate {
    int nx = 0, ny = 0, nz = 0;
    int64_t sy = 0, sz = 0;
    Vec3 first{0.0f};
    float inv = 1.0f;
    inline void locate(const Vec3& p, int64_t* base, float* tx, float* ty, float* tz) const {
        auto axis = [](float g, int n, int* i, float* t) {
            g = std::min(std::max(g, 0.0f), float(n - 1));
            int ii = int(g);
            if (ii > n - 2) ii = std::max(n - 2, 0);
            *i = ii;
            *t = g - float(ii);
        };
        int i, j, k;
        axis((p.x - first.x) * inv, nx, &i, tx);
        axis((p.y - first.y) * inv, ny, &j, ty);
        axis((p.z - first.z) * inv, nz, &k, tz);
        *base = i + sy * j + sz * k;
    }
};

inline bool sameBits(float a, float b) {
    return std::memcmp(&a, &b, sizeof(float)) == 0;
}

// Positions inside, on and past every border, on sample lines exactly (signed zeros of the
// weights) and at random, on an odd-sized MAC grid (and a flat axis for the locate).
TEST(FluidKernels, SemiLagrangianSamplingMatchesThePlainVersionBitForBit) {
    const Vec3i cells(7, 5, 9);
    const float h = 0.13f;
    const Vec3 origin(-0.4f, 0.25f, 0.1f);
    std::vector<float> comp[3];
    ReferenceVelocitySampler ref;
    ref.cells = cells;
    ref.origin = origin;
    ref.inv = 1.0f / h;
    for (int a = 0; a < 3; ++a) {
        Vec3i n = cells;
        n[a] += 1;
        comp[a].resize(size_t(n.x) * n.y * n.z);
        for (size_t f = 0; f < comp[a].size(); ++f)
            comp[a][f] = f % 13 == 0 ? -0.0f : rnd(uint64_t(a + 1), int64_t(f), -3.0f, 3.0f);
        ref.d[a] = comp[a].data();
        ref.sy[a] = n.x;
        ref.sz[a] = int64_t(n.x) * n.y;
    }
    const fluidkernels::MacView view{{ref.d[0], ref.d[1], ref.d[2]},
                                     {ref.sy[0], ref.sy[1], ref.sy[2]},
                                     {ref.sz[0], ref.sz[1], ref.sz[2]},
                                     {cells.x, cells.y, cells.z},
                                     {origin.x, origin.y, origin.z},
                                     ref.inv};
    const Vec3i gridSizes[2] = {Vec3i(7, 5, 9), Vec3i(8, 1, 6)};  // cell grid; a flat axis
    int checked = 0, differ = 0;
    for (int pass = 0; pass < 2; ++pass) {
        const Vec3i gn = gridSizes[pass];
        ReferenceLocate loc;
        loc.nx = gn.x;
        loc.ny = gn.y;
        loc.nz = gn.z;
        loc.sy = gn.x;
        loc.sz = int64_t(gn.x) * gn.y;
        loc.first = origin + 0.5f * h;
        loc.inv = ref.inv;
        const fluidkernels::CellLocator cl{{gn.x, gn.y, gn.z}, loc.sy, loc.sz,
                                           {loc.first.x, loc.first.y, loc.first.z}, loc.inv};
        for (int64_t q0 = 0; q0 < 4000; q0 += 4) {
            Vec3 p[4];
            for (int l = 0; l < 4; ++l) {
                const int64_t q = q0 + l;
                for (int a = 0; a < 3; ++a) {
                    const float len = float(cells[a]) * h;
                    float x = origin[a] + rnd(uint64_t(10 + a), q, -0.3f, 1.3f) * len;
                    if (q % 5 == 1) x = origin[a] + h * float(int(q / 5 % (cells[a] + 3)) - 1);
                    if (q % 5 == 2) x = loc.first[a] + h * float(int(q / 5 % (cells[a] + 3)) - 1);
                    p[l][a] = x;
                }
            }
            fluidkernels::F4 pv[3], vv[3], tx, ty, tz;
            for (int a = 0; a < 3; ++a) pv[a] = fluidkernels::F4{p[0][a], p[1][a], p[2][a], p[3][a]};
            fluidkernels::macVelocity4(view, pv, vv);
            int64_t base[4];
            fluidkernels::locate4(cl, pv, base, &tx, &ty, &tz);
            for (int l = 0; l < 4; ++l) {
                const Vec3 v = ref(p[l]);
                int64_t b;
                float rx, ry, rz;
                loc.locate(p[l], &b, &rx, &ry, &rz);
                ++checked;
                bool ok = b == base[l] && sameBits(rx, tx[l]) && sameBits(ry, ty[l]) &&
                          sameBits(rz, tz[l]);
                for (int a = 0; a < 3; ++a) ok = ok && sameBits(v[a], vv[a][l]);
                if (!ok) ++differ;
            }
        }
    }
    std::printf("semi-Lagrangian sampling: %d positions checked, %d differ (want 0)\n", checked,
                differ);
    EXPECT_EQ(differ, 0);
    EXPECT_EQ(checked, 8000);
}

// ---- reference: liquid_surface.cpp's GridView sample and range, one position at a time -------

struct ReferenceGridView {
    const float* d = nullptr;
    int nx = 0, ny = 0, nz = 0;
    int64_t sy = 0, sz = 0;
    struct Corner {
        const float* p;
        int64_t ox, oy, oz;
        float tx, ty, tz;
    };
    Corner corner(float x, float y, float z) const {
        x = std::min(std::max(x, 0.0f), float(nx - 1));
        y = std::min(std::max(y, 0.0f), float(ny - 1));
        z = std::min(std::max(z, 0.0f), float(nz - 1));
        const int i = int(x), j = int(y), k = int(z);
        Corner c;
        c.p = d + i + sy * j + sz * k;
        c.ox = i + 1 < nx ? 1 : 0;
        c.oy = j + 1 < ny ? sy : 0;
        c.oz = k + 1 < nz ? sz : 0;
        c.tx = x - float(i);
        c.ty = y - float(j);
        c.tz = z - float(k);
        return c;
    }
    float sample(float x, float y, float z) const {
        const Corner c = corner(x, y, z);
        const float* p = c.p;
        auto lerp = [](float a, float b, float t) { return a + (b - a) * t; };
        const float c00 = lerp(p[0], p[c.ox], c.tx);
        const float c10 = lerp(p[c.oy], p[c.oy + c.ox], c.tx);
        const float c01 = lerp(p[c.oz], p[c.oz + c.ox], c.tx);
        const float c11 = lerp(p[c.oz + c.oy], p[c.oz + c.oy + c.ox], c.tx);
        return lerp(lerp(c00, c10, c.ty), lerp(c01, c11, c.ty), c.tz);
    }
    void range(const Vec3& g, float* lo, float* hi) const {
        const Corner c = corner(g.x, g.y, g.z);
        const float* p = c.p;
        const float v[8] = {p[0],    p[c.ox],        p[c.oy],        p[c.oy + c.ox],
                            p[c.oz], p[c.oz + c.ox], p[c.oz + c.oy], p[c.oz + c.oy + c.ox]};
        float a = v[0], b = v[0];
        for (int n = 1; n < 8; ++n) {
            a = std::min(a, v[n]);
            b = std::max(b, v[n]);
        }
        *lo = a;
        *hi = b;
    }
};

// Index-space positions inside, on the last samples and past every border (signed zeros among
// the coordinates and the values), on odd sizes and a flat axis.
TEST(FluidKernels, PhiSamplingMatchesThePlainGridViewBitForBit) {
    const Vec3i sizes[2] = {Vec3i(9, 7, 5), Vec3i(6, 1, 11)};
    int checked = 0, differ = 0;
    for (int pass = 0; pass < 2; ++pass) {
        const Vec3i n = sizes[pass];
        std::vector<float> phi(size_t(n.x) * n.y * n.z);
        for (size_t c = 0; c < phi.size(); ++c)
            phi[c] = c % 11 == 0 ? -0.0f : rnd(uint64_t(20 + pass), int64_t(c), -2.0f, 2.0f);
        ReferenceGridView ref;
        ref.d = phi.data();
        ref.nx = n.x;
        ref.ny = n.y;
        ref.nz = n.z;
        ref.sy = n.x;
        ref.sz = int64_t(n.x) * n.y;
        const fluidkernels::ClampedGrid g{phi.data(), {n.x, n.y, n.z}, ref.sy, ref.sz};
        for (int64_t q0 = 0; q0 < 4000; q0 += 4) {
            Vec3 p[4];
            for (int l = 0; l < 4; ++l) {
                const int64_t q = q0 + l;
                for (int a = 0; a < 3; ++a) {
                    float x = rnd(uint64_t(30 + a), q, -1.5f, float(n[a]) + 0.5f);
                    if (q % 4 == 1) x = float(int(q / 4 % (n[a] + 2)) - 1);  // on samples
                    if (q % 7 == 3) x = -0.0f;
                    p[l][a] = x;
                }
            }
            fluidkernels::F4 pv[3];
            for (int a = 0; a < 3; ++a) pv[a] = fluidkernels::F4{p[0][a], p[1][a], p[2][a], p[3][a]};
            float v[4], lo[4], hi[4];
            fluidkernels::sampleClamped4(g, pv, v);
            fluidkernels::rangeClamped4(g, pv, lo, hi);
            for (int l = 0; l < 4; ++l) {
                float rlo, rhi;
                ref.range(p[l], &rlo, &rhi);
                ++checked;
                if (!sameBits(v[l], ref.sample(p[l].x, p[l].y, p[l].z)) || !sameBits(lo[l], rlo) ||
                    !sameBits(hi[l], rhi))
                    ++differ;
            }
        }
    }
    std::printf("phi sampling: %d positions checked, %d differ (want 0)\n", checked, differ);
    EXPECT_EQ(differ, 0);
    EXPECT_EQ(checked, 8000);
}

// ---- reference: liquid_surface.cpp's Vec4View::sample (8-lane vectors), verbatim -------------

#pragma GCC diagnostic ignored "-Wpsabi"
typedef float RefV8 __attribute__((vector_size(32)));
typedef float RefV4 __attribute__((vector_size(16)));
inline __attribute__((always_inline)) RefV8 refLoad8(const float* p) {
    RefV8 v;
    __builtin_memcpy(&v, p, sizeof(v));
    return v;
}
struct ReferenceVec4View {
    const float* d = nullptr;
    float hx = 0, hy = 0, hz = 0;
    int64_t sy = 0, sz = 0;
    inline __attribute__((always_inline)) RefV4 sample(const Vec3& g) const {
        const float x = std::min(std::max(g.x, -1.0f), hx) + 1.0f;
        const float y = std::min(std::max(g.y, -1.0f), hy) + 1.0f;
        const float z = std::min(std::max(g.z, -1.0f), hz) + 1.0f;
        const int i = int(x), j = int(y), k = int(z);
        const float* p = d + 4 * int64_t(i) + sy * j + sz * k;
        const float* q = p + sz;
        const float fx = x - float(i), fy = y - float(j), fz = z - float(k);
        const RefV8 ty = {fy, fy, fy, fy, fy, fy, fy, fy}, tz = {fz, fz, fz, fz, fz, fz, fz, fz};
        const RefV4 tx = {fx, fx, fx, fx};
        const RefV8 r00 = refLoad8(p), r10 = refLoad8(p + sy), r01 = refLoad8(q),
                    r11 = refLoad8(q + sy);
        const RefV8 a = r00 + (r10 - r00) * ty;
        const RefV8 b = r01 + (r11 - r01) * ty;
        const RefV8 c = a + (b - a) * tz;
        const RefV4 c0 = __builtin_shufflevector(c, c, 0, 1, 2, 3);
        const RefV4 c1 = __builtin_shufflevector(c, c, 4, 5, 6, 7);
        return c0 + (c1 - c0) * tx;
    }
};

// A ghost-padded 4-lane grid of odd size, positions inside, on cells and past every border.
TEST(FluidKernels, VelocityLaneSampleMatchesThePlainVec4ViewBitForBit) {
    const Vec3i n(7, 5, 9);
    const int64_t sy = 4 * int64_t(n.x + 2), sz = sy * (n.y + 2);
    std::vector<float> lanes(size_t(sz * (n.z + 2) + 8));
    for (size_t c = 0; c < lanes.size(); ++c)
        lanes[c] = c % 9 == 0 ? -0.0f : rnd(40, int64_t(c), -2.0f, 2.0f);
    ReferenceVec4View ref;
    ref.d = lanes.data();
    ref.hx = float(n.x) - 1e-3f;
    ref.hy = float(n.y) - 1e-3f;
    ref.hz = float(n.z) - 1e-3f;
    ref.sy = sy;
    ref.sz = sz;
    int checked = 0, differ = 0;
    for (int64_t q = 0; q < 6000; ++q) {
        Vec3 g;
        for (int a = 0; a < 3; ++a) {
            g[a] = rnd(uint64_t(50 + a), q, -2.5f, float(n[a]) + 1.5f);
            if (q % 4 == 1) g[a] = float(int(q / 4 % (n[a] + 3)) - 2);
            if (q % 9 == 2) g[a] = -0.0f;
        }
        const RefV4 r = ref.sample(g);
        const fluidkernels::F4 v =
            fluidkernels::sampleLanes4(ref.d, sy, sz, ref.hx, ref.hy, ref.hz, g.x, g.y, g.z);
        ++checked;
        for (int l = 0; l < 4; ++l)
            if (!sameBits(r[l], v[l])) {
                ++differ;
                break;
            }
    }
    std::printf("velocity lane sample: %d positions checked, %d differ (want 0)\n", checked,
                differ);
    EXPECT_EQ(differ, 0);
    EXPECT_EQ(checked, 6000);
}

// ---- reference: LiquidSurface::buildVelocity's inner cells (the per-cell loop it replaced) ---

TEST(FluidKernels, CellVelocityRunMatchesThePlainLoopBitForBit) {
    const int nx = 13, ny = 4, nz = 3;
    const int64_t vsy = nx, wsz = int64_t(nx) * ny;
    std::vector<float> u(size_t((nx + 1) * ny * nz)), v(size_t(nx * (ny + 1) * nz)),
        w(size_t(nx * ny * (nz + 1))), phi(size_t(nx * ny * nz));
    auto fill = [](std::vector<float>* f, uint64_t seed) {
        for (size_t c = 0; c < f->size(); ++c)
            (*f)[c] = c % 7 == 0 ? -0.0f : (c % 11 == 3 ? 1e30f : rnd(seed, int64_t(c), -3.0f, 3.0f));
    };
    fill(&u, 60);
    fill(&v, 61);
    fill(&w, 62);
    fill(&phi, 63);
    int checked = 0, differ = 0;
    for (int j = 0; j < ny; ++j)
        for (int k = 0; k < nz; ++k)
            for (int start = 0; start < nx; start += 3)
                for (int count = 0; start + count <= nx; count += 2) {
                    const float* pu = u.data() + (nx + 1) * (j + int64_t(ny) * k) + start;
                    const float* pv = v.data() + nx * (j + int64_t(ny + 1) * k) + start;
                    const float* pw = w.data() + nx * (j + int64_t(ny) * k) + start;
                    const float* pp = phi.data() + nx * (j + int64_t(ny) * k) + start;
                    std::vector<float> got(size_t(4 * count + 4), 7.0f), want = got;
                    fluidkernels::cellVelocityRun(pu, pv, pw, pp, vsy, wsz, count, got.data());
                    for (int q = 0; q < count; ++q) {  // the loop it replaced, verbatim
                        float* o = want.data() + 4 * q;
                        o[0] = 0.5f * (pu[q] + pu[q + 1]);
                        o[1] = 0.5f * (pv[q] + pv[q + vsy]);
                        o[2] = 0.5f * (pw[q] + pw[q + wsz]);
                        o[3] = pp[q];
                    }
                    ++checked;
                    for (size_t l = 0; l < got.size(); ++l)
                        if (!sameBits(got[l], want[l])) {
                            ++differ;
                            break;
                        }
                }
    std::printf("cell velocity run: %d runs checked, %d differ (want 0)\n", checked, differ);
    EXPECT_EQ(differ, 0);
    EXPECT_GT(checked, 100);
}

// ---- reference: fluid.cpp's Sampler::at and Sampler::rangeAt, one sample at a time ----------

struct ReferenceSamplerAt {
    const float* d = nullptr;
    int64_t ox = 0, oy = 0, oz = 0;
    inline float at(int64_t b, float tx, float ty, float tz) const {
        const float* c = d + b;
        const float c00 = c[0] + (c[ox] - c[0]) * tx;
        const float c10 = c[oy] + (c[oy + ox] - c[oy]) * tx;
        const float c01 = c[oz] + (c[oz + ox] - c[oz]) * tx;
        const float c11 = c[oz + oy] + (c[oz + oy + ox] - c[oz + oy]) * tx;
        const float c0 = c00 + (c10 - c00) * ty;
        const float c1 = c01 + (c11 - c01) * ty;
        return c0 + (c1 - c0) * tz;
    }
    inline float rangeAt(int64_t b, float tx, float ty, float tz, float* lo, float* hi) const {
        const float* c = d + b;
        const float v[8] = {c[0],  c[ox],      c[oy],      c[oy + ox],
                            c[oz], c[oz + ox], c[oz + oy], c[oz + oy + ox]};
        float mn = v[0], mx = v[0];
        for (int n = 1; n < 8; ++n) {
            mn = std::min(mn, v[n]);
            mx = std::max(mx, v[n]);
        }
        *lo = mn;
        *hi = mx;
        const float c00 = v[0] + (v[1] - v[0]) * tx;
        const float c10 = v[2] + (v[3] - v[2]) * tx;
        const float c01 = v[4] + (v[5] - v[4]) * tx;
        const float c11 = v[6] + (v[7] - v[6]) * tx;
        const float c0 = c00 + (c10 - c00) * ty;
        const float c1 = c01 + (c11 - c01) * ty;
        return c0 + (c1 - c0) * tz;
    }
};

// tri4 (advectFields' samples of the fields, four at a time) against Sampler::at and rangeAt:
// random cells and weights (0, 1, -0 included; 4 x 3000 x 4 samples), values with -0 and ties, flat axes (offset 0).
TEST(FluidKernels, TrilinearFourMatchesThePlainSamplerBitForBit) {
    const int nx = 9, ny = 6, nz = 5;
    std::vector<float> g(size_t(nx * ny * nz + 8));
    for (size_t c = 0; c < g.size(); ++c)
        g[c] = c % 13 == 0 ? -0.0f : (c % 17 == 5 ? 0.0f : rnd(70, int64_t(c), -4.0f, 4.0f));
    int checked = 0, differ = 0;
    for (int flat = 0; flat < 4; ++flat) {
        ReferenceSamplerAt ref;
        ref.d = g.data();
        ref.ox = flat == 1 ? 0 : 1;
        ref.oy = flat == 2 ? 0 : nx;
        ref.oz = flat == 3 ? 0 : int64_t(nx) * ny;
        for (int64_t q = 0; q < 3000; ++q) {
            int64_t b[4];
            fluidkernels::F4 t[3];
            for (int l = 0; l < 4; ++l) {
                const int64_t r = int64_t(mix(uint64_t(q * 4 + l) + 911u * uint64_t(flat)) %
                                          uint64_t((nx - 1) * (ny - 1) * (nz - 1)));
                const int i = int(r % (nx - 1)), j = int(r / (nx - 1) % (ny - 1)),
                          k = int(r / ((nx - 1) * (ny - 1)));
                b[l] = i + int64_t(nx) * (j + int64_t(ny) * k);
                for (int a = 0; a < 3; ++a) {
                    float w = rnd(uint64_t(80 + a), q * 4 + l, 0.0f, 1.0f);
                    if ((q + a) % 7 == 0) w = 0.0f;
                    if ((q + a) % 7 == 1) w = 1.0f;
                    if ((q + a) % 7 == 2) w = -0.0f;
                    t[a][l] = w;
                }
            }
            fluidkernels::F4 lo, hi;
            const fluidkernels::F4 v =
                fluidkernels::tri4(g.data(), b, ref.ox, ref.oy, ref.oz, t[0], t[1], t[2], &lo, &hi);
            const fluidkernels::F4 v2 =
                fluidkernels::tri4(g.data(), b, ref.ox, ref.oy, ref.oz, t[0], t[1], t[2]);
            for (int l = 0; l < 4; ++l) {
                float rl, rh;
                const float rv = ref.rangeAt(b[l], t[0][l], t[1][l], t[2][l], &rl, &rh);
                const float ra = ref.at(b[l], t[0][l], t[1][l], t[2][l]);
                ++checked;
                if (!sameBits(rv, v[l]) || !sameBits(rl, lo[l]) || !sameBits(rh, hi[l]) ||
                    !sameBits(ra, v2[l]))
                    ++differ;
            }
        }
    }
    std::printf("trilinear four: %d samples checked (at and rangeAt), %d differ (want 0)\n",
                checked, differ);
    EXPECT_EQ(differ, 0);
    EXPECT_EQ(checked, 48000);
}

}  // namespace
}  // namespace corrode
