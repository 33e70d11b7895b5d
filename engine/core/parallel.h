#pragma once
// One parallel-for over index ranges, with a serial mode.
//
// Determinism contract: the range [begin, end) is cut into chunks whose boundaries depend only on
// the range and the grain, never on the thread count. Each chunk is run by exactly one thread.
// Code that writes each output from one chunk, and reductions that combine per-chunk partial
// results in chunk order (parallelReduce), give identical results for 1 and N threads.

#include <cstdint>
#include <functional>
#include <vector>

namespace corrode {

// Number of worker threads used by parallelFor (>= 1). Defaults to std::thread::hardware_concurrency.
int threadCount();
// Sets the thread count (clamped to [1, 64]); 1 runs everything on the calling thread. Also
// forgets whether the workers paid lately (parallelJobsRunAlone).
void setThreadCount(int n);

// Keeps the thread count of a scope: restores on exit the count it found, and with n sets n for
// the scope (tests and probes that compare 1 and 2 threads, or run on one).
class ScopedThreadCount {
public:
    ScopedThreadCount() : mSaved(threadCount()) {}
    explicit ScopedThreadCount(int n) : mSaved(threadCount()) { setThreadCount(n); }
    ~ScopedThreadCount() { setThreadCount(mSaved); }
    ScopedThreadCount(const ScopedThreadCount&) = delete;
    ScopedThreadCount& operator=(const ScopedThreadCount&) = delete;

private:
    int mSaved;
};

// Parallel jobs the calling thread ran alone since the start because the workers did not pay
// (a machine busy with other programs: see parallel.cpp). Which thread runs a chunk never
// changes its result, so this tells about speed only.
int64_t parallelJobsRunAlone();

// Calls fn(chunkBegin, chunkEnd) over [begin, end) cut into chunks of `grain` indices. Thread t of
// n first runs the t-th of n equal runs of consecutive chunks, then helps with the others': two
// loops over the same range run mostly the same indices on the same thread (its cache still holds
// what the first loop wrote), unless the work was uneven.
void parallelFor(int64_t begin, int64_t end, int64_t grain,
                 const std::function<void(int64_t, int64_t)>& fn);

// Deterministic reduction: fn(chunkBegin, chunkEnd) -> T for each chunk, combined left to right
// in chunk order with combine(T, T). The result does not depend on the thread count.
template <class T, class Fn, class Combine>
T parallelReduce(int64_t begin, int64_t end, int64_t grain, T identity, const Fn& fn,
                 const Combine& combine) {
    if (end <= begin) return identity;
    if (grain < 1) grain = 1;
    const int64_t chunks = (end - begin + grain - 1) / grain;
    std::vector<T> partial(static_cast<size_t>(chunks), identity);
    parallelFor(0, chunks, 1, [&](int64_t c0, int64_t c1) {
        for (int64_t c = c0; c < c1; ++c) {
            const int64_t b = begin + c * grain;
            const int64_t e = b + grain < end ? b + grain : end;
            partial[static_cast<size_t>(c)] = fn(b, e);
        }
    });
    T result = identity;
    for (const T& p : partial) result = combine(result, p);
    return result;
}

}  // namespace corrode
