#pragma once
// Invariant checks with a replaceable handler, so tests can turn a failed assert into a failure.
// CORRODE_ASSERT is active in every build type: the checks guard indexing and sizes, and they are
// cheap next to the work they protect. Bad *user input* is never reported through asserts: the
// boundary (scene loader, OBJ import) returns a clear error instead.

namespace corrode {

using AssertHandler = void (*)(const char* expr, const char* file, int line, const char* msg);

// Installs a handler and returns the previous one. The default prints and aborts.
AssertHandler setAssertHandler(AssertHandler handler);
void assertFailed(const char* expr, const char* file, int line, const char* msg);

}  // namespace corrode

#define CORRODE_ASSERT(expr, msg)                                                   \
    do {                                                                            \
        if (!(expr)) ::corrode::assertFailed(#expr, __FILE__, __LINE__, (msg));     \
    } while (false)
