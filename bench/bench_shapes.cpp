#include "bench_shapes.h"

#include <map>
#include <utility>

#include "levelset/level_set_fill.h"
#include "levelset/reinit.h"

namespace corrode::bench {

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
