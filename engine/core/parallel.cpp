#include "core/parallel.h"

#include <algorithm>
#include <atomic>
#include <chrono>
#include <condition_variable>
#include <mutex>
#include <thread>

namespace corrode {
namespace {

// A small persistent pool: workers wait for a job, then pull chunk indices from an atomic
// counter. Chunks are fixed by (begin, end, grain), so which thread runs a chunk never changes
// what the chunk computes.
//
// A simulation step is a few dozen parallel loops of a fraction of a millisecond each, back to
// back. Waking a sleeping thread through a condition variable takes tens of microseconds (more
// on a virtual machine), so a worker that slept between two loops would join each one late.
// Workers therefore spin for a while (kSpin) after a job before they sleep, and the caller
// spins while the last chunks finish.
class ThreadPool {
public:
    explicit ThreadPool(int workers) { start(workers); }
    ~ThreadPool() { stop(); }

    int size() const { return static_cast<int>(mThreads.size()) + 1; }

    void resize(int workers) {
        stop();
        start(workers);
    }

    void run(int64_t chunks, const std::function<void(int64_t)>& body) {
        std::lock_guard<std::mutex> runLock(mRunMutex);  // one job at a time
        mBody = &body;
        mChunks = chunks;
        mNext.store(0, std::memory_order_relaxed);
        mPending.store(static_cast<int>(mThreads.size()), std::memory_order_relaxed);
        mGeneration.fetch_add(1, std::memory_order_seq_cst);  // publishes the job
        if (mSleepers.load(std::memory_order_seq_cst) > 0) {
            std::lock_guard<std::mutex> lock(mMutex);
            mWake.notify_all();
        }
        drain();
        // The workers are finishing their last chunks: wait for them without sleeping.
        for (int spins = 0; mPending.load(std::memory_order_acquire) != 0; ++spins)
            if (spins > kSpinBeforeYield) std::this_thread::yield();
            else cpuRelax();
        mBody = nullptr;
    }

private:
    static constexpr auto kSpin = std::chrono::microseconds(300);
    static constexpr int kSpinBeforeYield = 1 << 14;

    static void cpuRelax() {
#if defined(__x86_64__) || defined(__i386__)
        __builtin_ia32_pause();
#endif
    }

    void start(int workers) {
        mQuit.store(false);
        // The generation is read here, not in the new thread: a job published before the
        // thread first runs must still count as new to it.
        const uint64_t now = mGeneration.load(std::memory_order_acquire);
        for (int i = 0; i < workers; ++i) mThreads.emplace_back([this, now] { workerLoop(now); });
    }
    void stop() {
        mQuit.store(true);
        {
            std::lock_guard<std::mutex> lock(mMutex);
            mGeneration.fetch_add(1, std::memory_order_seq_cst);
        }
        mWake.notify_all();
        for (auto& t : mThreads) t.join();
        mThreads.clear();
    }
    // Claims chunks in shrinking batches (guided scheduling): a batch is 1 / (2 * threads) of
    // what is left, so each thread touches the shared counter a few times per job instead of
    // once per chunk (on a virtual machine a cache line moving between cores costs far more
    // than a small chunk's work). Which thread runs a chunk still never changes its result.
    void drain() {
        const int64_t threads = static_cast<int64_t>(mThreads.size()) + 1;
        int64_t c = mNext.load(std::memory_order_relaxed);
        for (;;) {
            if (c >= mChunks) break;
            const int64_t batch = std::max<int64_t>(1, (mChunks - c) / (2 * threads));
            if (!mNext.compare_exchange_weak(c, c + batch, std::memory_order_relaxed)) continue;
            const int64_t end = std::min(c + batch, mChunks);
            for (int64_t i = c; i < end; ++i) (*mBody)(i);
            c = mNext.load(std::memory_order_relaxed);
        }
    }
    // Waits until the generation differs from `seen`: spins for kSpin, then sleeps.
    uint64_t awaitJob(uint64_t seen) {
        const auto until = std::chrono::steady_clock::now() + kSpin;
        for (int spins = 0;; ++spins) {
            const uint64_t g = mGeneration.load(std::memory_order_acquire);
            if (g != seen) return g;
            cpuRelax();
            if ((spins & 255) == 255 && std::chrono::steady_clock::now() > until) break;
        }
        std::unique_lock<std::mutex> lock(mMutex);
        mSleepers.fetch_add(1, std::memory_order_seq_cst);
        mWake.wait(lock, [&] { return mGeneration.load(std::memory_order_seq_cst) != seen; });
        mSleepers.fetch_sub(1, std::memory_order_relaxed);
        return mGeneration.load(std::memory_order_acquire);
    }
    void workerLoop(uint64_t seen) {
        for (;;) {
            seen = awaitJob(seen);
            if (mQuit.load()) return;
            drain();
            mPending.fetch_sub(1, std::memory_order_acq_rel);
        }
    }

    std::vector<std::thread> mThreads;
    std::mutex mRunMutex, mMutex;
    std::condition_variable mWake;
    // The job (written by the caller before it bumps the generation, read by the workers after)
    // and the counters each side spins on or claims from sit on cache lines of their own, so a
    // spinning thread is not disturbed by writes to its neighbours.
    alignas(64) std::atomic<uint64_t> mGeneration{0};
    const std::function<void(int64_t)>* mBody = nullptr;
    int64_t mChunks = 0;
    alignas(64) std::atomic<int64_t> mNext{0};
    alignas(64) std::atomic<int> mPending{0};
    alignas(64) std::atomic<int> mSleepers{0};
    std::atomic<bool> mQuit{false};
};

int defaultThreads() {
    const unsigned hw = std::thread::hardware_concurrency();
    return hw == 0 ? 1 : static_cast<int>(std::min(hw, 64u));
}

ThreadPool& pool() {
    static ThreadPool p(defaultThreads() - 1);
    return p;
}

thread_local bool tInsideParallel = false;

}  // namespace

int threadCount() { return pool().size(); }

void setThreadCount(int n) {
    n = std::clamp(n, 1, 64);
    if (n != pool().size()) pool().resize(n - 1);
}

void parallelFor(int64_t begin, int64_t end, int64_t grain,
                 const std::function<void(int64_t, int64_t)>& fn) {
    if (end <= begin) return;
    if (grain < 1) grain = 1;
    const int64_t chunks = (end - begin + grain - 1) / grain;
    auto chunk = [&](int64_t c) {
        const int64_t b = begin + c * grain;
        fn(b, std::min(b + grain, end));
    };
    // Serial when single-threaded, for a single chunk, or when nested inside another parallelFor.
    if (chunks == 1 || pool().size() == 1 || tInsideParallel) {
        for (int64_t c = 0; c < chunks; ++c) chunk(c);
        return;
    }
    const std::function<void(int64_t)> body = [&](int64_t c) {
        const bool was = tInsideParallel;
        tInsideParallel = true;
        chunk(c);
        tInsideParallel = was;
    };
    pool().run(chunks, body);
}

}  // namespace corrode
