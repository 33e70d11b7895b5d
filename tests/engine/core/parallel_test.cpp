#include <gtest/gtest.h>

#include <atomic>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <thread>
#include <vector>

#include "core/parallel.h"

namespace corrode {
namespace {

using ThreadGuard = ScopedThreadCount;  // restores the thread count on exit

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

// Each thread owns an equal run of consecutive chunks (the caller the first; here 40 each) and,
// once done, takes chunks from the back of the others': with the caller's run slow, the other
// threads run part of it, and every chunk still runs exactly once (every attempt). Who runs what
// depends on when the machine schedules the workers: on a loaded machine (the CI runs tests side
// by side) a worker may not run within the caller's 20 ms, so the sharing must be seen in one of
// up to five attempts, not in each.
TEST(Parallel, UnevenChunksAreShared) {
    ThreadGuard guard;
    for (int threads : {2, 3, 4}) {
        setThreadCount(threads);
        const int64_t chunks = 40 * threads;
        const std::thread::id caller = std::this_thread::get_id();
        const size_t count = static_cast<size_t>(chunks);
        bool shared = false;
        for (int attempt = 0; attempt < 5 && !shared; ++attempt) {
            std::vector<std::thread::id> ranOn(count);
            std::vector<std::atomic<int>> hits(count);
            parallelFor(0, chunks, 1, [&](int64_t b, int64_t e) {
                for (int64_t c = b; c < e; ++c) {
                    ++hits[size_t(c)];
                    ranOn[size_t(c)] = std::this_thread::get_id();
                    if (c < 40) std::this_thread::sleep_for(std::chrono::microseconds(500));
                }
            });
            int helped = 0;
            for (int64_t c = 0; c < chunks; ++c) {
                ASSERT_EQ(hits[size_t(c)].load(), 1) << threads << " threads, chunk " << c;
                if (c < 40 && ranOn[size_t(c)] != caller) ++helped;
            }
            EXPECT_EQ(ranOn[0], caller) << "the caller starts at the front of its own run";
            // Worker 1 starts at the front of its own run, which the caller reaches last; and
            // somebody helped with the caller's slow run.
            shared = ranOn[size_t(chunks / threads)] != caller && helped > 0;
            if (!shared) std::printf("%d threads, attempt %d: no worker ran in time (helped %d)\n", threads, attempt, helped);
        }
        EXPECT_TRUE(shared) << threads << " threads: in five attempts nobody helped with the caller's slow run";
    }
}

// A worker that the machine does not schedule in time (here: each chunk it takes sleeps 5 ms,
// while the caller's take 50 us) makes a job slower than the caller alone. After one window of
// such jobs the pool runs them alone; every chunk still runs exactly once. With its chunks as fast
// as the caller's it would be asked again after the pause (tested by the speed of `corrode run`
// on a busy machine, see issue 28's note: not by a timed test). The caller's 50 us are wall time:
// on a loaded machine it may be descheduled inside them too, so the pool's choice is asked of one
// of up to three rounds of 200 jobs.
TEST(Parallel, WorkersThatDoNotPayAreLeftAlone) {
    ThreadGuard guard;
    setThreadCount(2);
    const std::thread::id caller = std::this_thread::get_id();
    constexpr int kJobs = 200;
    bool leftAlone = false;
    for (int round = 0; round < 3 && !leftAlone; ++round) {
        const int64_t aloneBefore = parallelJobsRunAlone();
        int byWorkers = 0;
        for (int job = 0; job < kJobs; ++job) {
            std::atomic<int> worker{0};
            std::vector<int> hits(2, 0);
            parallelFor(0, 2, 1, [&](int64_t b, int64_t e) {
                for (int64_t c = b; c < e; ++c) {
                    ++hits[size_t(c)];
                    if (std::this_thread::get_id() != caller) {
                        ++worker;
                        std::this_thread::sleep_for(std::chrono::milliseconds(5));
                    } else {
                        const auto until = std::chrono::steady_clock::now() + std::chrono::microseconds(50);
                        while (std::chrono::steady_clock::now() < until) {
                        }
                    }
                }
            });
            ASSERT_EQ(hits[0], 1);
            ASSERT_EQ(hits[1], 1);
            byWorkers += worker.load();
        }
        const int64_t alone = parallelJobsRunAlone() - aloneBefore;
        std::printf("round %d: jobs run alone %lld of %d, chunks taken by the worker %d\n", round,
                    (long long)alone, kJobs, byWorkers);
        leftAlone = alone > kJobs / 3 && byWorkers < kJobs / 2;
    }
    EXPECT_TRUE(leftAlone) << "the pool kept waiting for a worker that made every job slower";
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
