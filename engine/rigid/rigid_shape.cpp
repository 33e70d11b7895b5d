#include "rigid/rigid_shape.h"

#include <algorithm>
#include <cmath>
#include <cstdint>
#include <tuple>

#include "core/assert.h"

namespace corrode {

void computeBounds(const std::vector<Vec3>& points, Vec3* outMin, Vec3* outMax) {
    if (points.empty()) {
        *outMin = Vec3(0.0f);
        *outMax = Vec3(0.0f);
        return;
    }
    Vec3 lo = points[0], hi = points[0];
    for (const Vec3& p : points) {
        lo = glm::min(lo, p);
        hi = glm::max(hi, p);
    }
    *outMin = lo;
    *outMax = hi;
}

void decimateSurfacePoints(const std::vector<Vec3>& points, float cellSize,
                           std::vector<Vec3>* out) {
    CORRODE_ASSERT(cellSize > 0.0f, "decimation cell size must be positive");
    CORRODE_ASSERT(out != &points, "decimateSurfacePoints cannot work in place");
    struct Entry {
        Vec3i cell;
        float dist2;
        uint32_t index;
    };
    std::vector<Entry> entries;
    entries.reserve(points.size());
    for (size_t n = 0; n < points.size(); ++n) {
        const Vec3 g = points[n] / cellSize;
        const Vec3 f = glm::floor(g);
        const Vec3 d = g - f - 0.5f;
        entries.push_back({Vec3i(f), glm::dot(d, d), uint32_t(n)});
    }
    std::sort(entries.begin(), entries.end(), [](const Entry& a, const Entry& b) {
        return std::tie(a.cell.z, a.cell.y, a.cell.x, a.dist2, a.index) <
               std::tie(b.cell.z, b.cell.y, b.cell.x, b.dist2, b.index);
    });
    out->clear();
    for (size_t n = 0; n < entries.size(); ++n)
        if (n == 0 || entries[n].cell != entries[n - 1].cell)
            out->push_back(points[entries[n].index]);
}

}  // namespace corrode
