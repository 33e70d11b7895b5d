#include "bench_shapes.h"

#include <map>
#include <utility>

#include "levelset/level_set_fill.h"
#include "levelset/reinit.h"

namespace corrode::bench {

ScalarGrid corrosionSpeedGrid(const GridShape& shape) {
    ScalarGrid speed(shape, 0.0f);
    const Vec3i n = shape.size;
    for (int k = 0; k < n.z; ++k)
        for (int j = 0; j < n.y; ++j)
            for (int i = 0; i < n.x; ++i) speed.at(i, j, k) = corrosionSpeed(shape.cellCenter(i, j, k));
    return speed;
}

const LevelSet& startField(Shape s, int resolution) {
    static std::map<std::pair<int, int>, LevelSet> cache;
    const auto key = std::make_pair(int(s), resolution);
    auto it = cache.find(key);
    if (it != cache.end()) return it->second;
    LevelSet ls;
    ls.reset(GridShape{Vec3i(resolution), Vec3(-1.0f), voxelSize(resolution)}, 3.0f);
    fillFromSdf([s](const Vec3& p) { return shapeSdf(s, p); }, &ls);
    // A cold field runs to convergence in one call; the second checks it stays put.
    reinitialize(&ls);
    reinitialize(&ls);
    return cache.emplace(key, std::move(ls)).first->second;
}

}  // namespace corrode::bench
