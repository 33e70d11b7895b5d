// CORRODE_TEST_QUICK=1 (set by scripts/test.sh --sanitize, see README): the slowest engine tests
// run at reduced size, so the sanitizer suite covers their code paths in a fraction of the time.
// What a test drops in that mode is printed, and is run whole by the Release suite (which leaves
// the variable unset): a finer grid of a convergence table, a mode that is only printed, or, for
// physics bounds that need the full size, the bounds (the reduced run asserts a finite state).
#pragma once

#include <cstdio>
#include <cstdlib>

namespace corrode {

inline bool quickTests() {
    const char* e = std::getenv("CORRODE_TEST_QUICK");
    const bool quick = e != nullptr && *e != '\0' && *e != '0';
    return quick;
}

// Prints what the quick mode leaves out of the current test, and returns quickTests().
inline bool quickTestsSkipping(const char* what) {
    if (!quickTests()) return false;
    std::printf("CORRODE_TEST_QUICK: reduced, without %s (the Release suite runs it whole)\n", what);
    return true;
}

}  // namespace corrode
