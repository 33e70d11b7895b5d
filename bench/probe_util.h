// What the step-by-step probes (corrode_wall_probe, corrode_castle_probe, corrode_lattice_probe)
// share: callgrind's range markers (no-ops without valgrind's header), the process's CPU clock,
// a quantile of a sample, and an FNV-1a hash for bitwise comparisons of two builds' results.
#pragma once

#include <time.h>

#include <algorithm>
#include <cstdint>
#include <cstring>
#include <vector>

#if __has_include(<valgrind/callgrind.h>)
#include <valgrind/callgrind.h>
#else
#define CALLGRIND_START_INSTRUMENTATION
#define CALLGRIND_STOP_INSTRUMENTATION
#define CALLGRIND_DUMP_STATS
#endif

namespace corrode_probe {

// CPU time of the whole process (all threads), ms.
inline double cpuMs() {
    timespec t{};
    clock_gettime(CLOCK_PROCESS_CPUTIME_ID, &t);
    return double(t.tv_sec) * 1e3 + double(t.tv_nsec) * 1e-6;
}

// The q-quantile (0..1, nearest rank) of v; 0 for an empty sample.
inline double quantile(std::vector<double> v, double q) {
    if (v.empty()) return 0.0;
    std::sort(v.begin(), v.end());
    return v[std::min(v.size() - 1, size_t(q * double(v.size() - 1) + 0.5))];
}

// FNV-1a, fed 32-bit floats or raw bytes.
struct Fnv {
    uint64_t h = 1469598103934665603ull;
    void mix(float v) {
        uint32_t bits;
        std::memcpy(&bits, &v, sizeof(bits));
        h = (h ^ bits) * 1099511628211ull;
    }
    void mixBytes(const void* p, size_t n) {
        const unsigned char* c = static_cast<const unsigned char*>(p);
        for (size_t i = 0; i < n; ++i) h = (h ^ c[i]) * 1099511628211ull;
    }
};

}  // namespace corrode_probe
