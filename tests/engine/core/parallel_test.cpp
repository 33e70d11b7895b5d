#include <gtest/gtest.h>

#include <cmath>
#include <vector>

#include "core/parallel.h"

namespace corrode {
namespace {

struct ThreadGuard {
    int saved = threadCount();
    ~ThreadGuard() { setThreadCount(saved); }
};

TEST(Parallel, VisitsEveryIndexOnce) {
    ThreadGuard guard;
    for (int threads : {1, 2, 4}) {
        setThreadCount(threads);
        std::vector<int> hits(1000, 0);
        parallelFor(0, 1000, 7, [&](int64_t b, int64_t e) {
            for (int64_t i = b; i < e; ++i) ++hits[size_t(i)];
        });
        for (int h : hits) ASSERT_EQ(h, 1) << threads << " threads";
    }
}

TEST(Parallel, ReductionIsIdenticalForOneAndTwoThreads) {
    ThreadGuard guard;
    // Floating-point sums depend on the order of addition; the chunked reduction fixes it.
    auto sum = [] {
        return parallelReduce<double>(
            0, 100000, 333, 0.0,
            [](int64_t b, int64_t e) {
                double s = 0;
                for (int64_t i = b; i < e; ++i) s += std::sin(double(i)) * 1e-3;
                return s;
            },
            [](double a, double b) { return a + b; });
    };
    setThreadCount(1);
    const double one = sum();
    setThreadCount(2);
    const double two = sum();
    EXPECT_EQ(one, two);  // bitwise, not approximately
}

TEST(Parallel, NestedCallsRunSerially) {
    ThreadGuard guard;
    setThreadCount(2);
    std::vector<int> hits(64, 0);
    parallelFor(0, 8, 1, [&](int64_t b, int64_t e) {
        for (int64_t o = b; o < e; ++o)
            parallelFor(0, 8, 1, [&](int64_t ib, int64_t ie) {
                for (int64_t i = ib; i < ie; ++i) ++hits[size_t(o * 8 + i)];
            });
    });
    for (int h : hits) EXPECT_EQ(h, 1);
}

}  // namespace
}  // namespace corrode
