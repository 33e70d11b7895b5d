#include "levelset/diagnostics.h"

#include <cmath>
#include <sstream>

namespace corrode {
namespace {

// Fraction of checked cells allowed outside the |grad phi| range: ridge (medial-axis) cells and
// the cells next to clamped corners of a healthy field stay well below it.
constexpr double kGradFailFraction = 0.01;

}  // namespace

std::string checkLevelSet(const LevelSet& ls, float gradTolerance) {
    const float kGradMin = 1.0f - gradTolerance, kGradMax = 1.0f + gradTolerance;
    std::ostringstream msg;
    const ScalarGrid& phi = ls.phi;
    const Vec3i n = phi.size();
    if (phi.cellCount() == 0) return "level set grid is empty";
    if (ls.bricks.bricks() != (n + (kBrickSize - 1)) / kBrickSize)
        return "brick mask does not match the grid size";
    const float h = phi.spacing();
    const float w = ls.bandWidth();

    // Non-finite values first: the other checks are meaningless with them.
    int64_t bad = 0;
    Vec3i firstBad(-1);
    float firstVal = 0.0f;
    for (int k = 0; k < n.z; ++k)
        for (int j = 0; j < n.y; ++j)
            for (int i = 0; i < n.x; ++i)
                if (!std::isfinite(phi.at(i, j, k))) {
                    if (bad++ == 0) {
                        firstBad = Vec3i(i, j, k);
                        firstVal = phi.at(i, j, k);
                    }
                }
    if (bad > 0) {
        msg << "non-finite phi: " << bad << " cells, first at cell (" << firstBad.x << ", "
            << firstBad.y << ", " << firstBad.z << ") = " << firstVal << "\n";
        return msg.str();
    }

    const float clampTol = w * 1e-5f;  // float rounding of +-w
    auto inBand = [&](float v) { return std::abs(v) < w - clampTol; };
    int64_t overClamp = 0, bareCrossings = 0, staleActive = 0, thinCells = 0;
    int64_t gradChecked = 0, gradBad = 0;
    double gradMinSeen = 1e30, gradMaxSeen = 0;
    float worstOver = 0.0f;
    Vec3i overAt(-1), bareAt(-1), staleAt(-1), thinAt(-1);
    for (int k = 0; k < n.z; ++k)
        for (int j = 0; j < n.y; ++j)
            for (int i = 0; i < n.x; ++i) {
                const float v = phi.at(i, j, k);
                const float u = std::abs(v);
                if (u > w + clampTol) {
                    if (overClamp++ == 0) overAt = Vec3i(i, j, k);
                    worstOver = std::max(worstOver, u);
                }
                if (inBand(v)) {
                    const int64_t b =
                        ls.bricks.brickIndex(i / kBrickSize, j / kBrickSize, k / kBrickSize);
                    if (!ls.bricks.active(b) && staleActive++ == 0) staleAt = Vec3i(i, j, k);
                }
                // Neighbours.
                const bool inside = v < 0.0f;
                bool iface = false;
                float umin[3] = {1e30f, 1e30f, 1e30f};
                bool sameClamped = false;
                for (int axis = 0; axis < 3; ++axis)
                    for (int side = -1; side <= 1; side += 2) {
                        Vec3i q(i, j, k);
                        q[axis] += side;
                        if (q[axis] < 0 || q[axis] >= n[axis]) continue;
                        const float pv = phi.at(q.x, q.y, q.z);
                        if ((pv < 0.0f) != inside) {
                            iface = true;
                            if (!inBand(v) && !inBand(pv) && side > 0 && bareCrossings++ == 0)
                                bareAt = Vec3i(i, j, k);
                        } else {
                            umin[axis] = std::min(umin[axis], std::abs(pv));
                            if (!inBand(pv)) sameClamped = true;
                        }
                    }
                if (iface && sameClamped && thinCells++ == 0) thinAt = Vec3i(i, j, k);
                if (!iface && u < w - 0.5f * h) {
                    double g2 = 0;
                    for (int axis = 0; axis < 3; ++axis)
                        if (umin[axis] < 1e29f) {
                            const double d = std::max(double(u) - umin[axis], 0.0);
                            g2 += d * d;
                        }
                    const double g = std::sqrt(g2) / h;
                    ++gradChecked;
                    gradMinSeen = std::min(gradMinSeen, g);
                    gradMaxSeen = std::max(gradMaxSeen, g);
                    if (g < kGradMin || g > kGradMax) ++gradBad;
                }
            }
    auto cellStr = [](const Vec3i& c) {
        std::ostringstream s;
        s << "(" << c.x << ", " << c.y << ", " << c.z << ")";
        return s.str();
    };
    if (overClamp > 0)
        msg << "wrong clamping: " << overClamp << " cells exceed the band width " << w
            << " (max |phi| " << worstOver << ", first at cell " << cellStr(overAt) << ")\n";
    if (bareCrossings > 0)
        msg << "wrong clamping: " << bareCrossings
            << " sign changes between two clamped cells (no band around the surface), first at "
               "cell "
            << cellStr(bareAt) << "\n";
    if (staleActive > 0)
        msg << "stale Active flags: " << staleActive
            << " band cells lie in bricks not marked Active, first at cell " << cellStr(staleAt)
            << "\n";
    if (ls.bandCells < 2.0f)
        msg << "band too thin: bandCells = " << ls.bandCells << " (need >= 2 cells per side)\n";
    if (thinCells > 0)
        msg << "band too thin: " << thinCells
            << " interface cells have a clamped neighbour (fewer than 2 band cells on that side), "
               "first at cell "
            << cellStr(thinAt) << "\n";
    if (gradChecked > 0 && double(gradBad) > kGradFailFraction * double(gradChecked))
        msg << "not a signed distance: |grad phi| outside [" << kGradMin << ", " << kGradMax
            << "] in " << gradBad << " of " << gradChecked << " band cells ("
            << 100.0 * double(gradBad) / double(gradChecked) << "%, range " << gradMinSeen << " .. "
            << gradMaxSeen << ")\n";
    std::string out = msg.str();
    if (!out.empty() && out.back() == '\n') out.pop_back();
    return out;
}

}  // namespace corrode
