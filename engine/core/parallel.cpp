#include "core/parallel.h"

#include <algorithm>
#include <atomic>
#include <condition_variable>
#include <mutex>
#include <thread>

namespace corrode {
namespace {

// A small persistent pool: workers wait for a job, then pull chunk indices from an atomic
// counter. Chunks are fixed by (begin, end, grain), so which thread runs a chunk never changes
// what the chunk computes.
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
        {
            std::lock_guard<std::mutex> lock(mMutex);
            mBody = &body;
            mChunks = chunks;
            mNext.store(0);
            mPending = static_cast<int>(mThreads.size());
            ++mGeneration;
        }
        mWake.notify_all();
        drain();
        std::unique_lock<std::mutex> lock(mMutex);
        mDone.wait(lock, [&] { return mPending == 0; });
        mBody = nullptr;
    }

private:
    void start(int workers) {
        mQuit = false;
        for (int i = 0; i < workers; ++i) mThreads.emplace_back([this] { workerLoop(); });
    }
    void stop() {
        {
            std::lock_guard<std::mutex> lock(mMutex);
            mQuit = true;
            ++mGeneration;
        }
        mWake.notify_all();
        for (auto& t : mThreads) t.join();
        mThreads.clear();
    }
    void drain() {
        for (;;) {
            const int64_t c = mNext.fetch_add(1);
            if (c >= mChunks) break;
            (*mBody)(c);
        }
    }
    void workerLoop() {
        uint64_t seen = 0;
        for (;;) {
            {
                std::unique_lock<std::mutex> lock(mMutex);
                mWake.wait(lock, [&] { return mGeneration != seen; });
                seen = mGeneration;
                if (mQuit) return;
            }
            drain();
            {
                std::lock_guard<std::mutex> lock(mMutex);
                --mPending;
            }
            mDone.notify_one();
        }
    }

    std::vector<std::thread> mThreads;
    std::mutex mRunMutex, mMutex;
    std::condition_variable mWake, mDone;
    const std::function<void(int64_t)>* mBody = nullptr;
    int64_t mChunks = 0;
    std::atomic<int64_t> mNext{0};
    int mPending = 0;
    uint64_t mGeneration = 0;
    bool mQuit = false;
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
