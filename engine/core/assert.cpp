#include "core/assert.h"

#include <cstdio>
#include <cstdlib>

namespace corrode {
namespace {

void defaultHandler(const char* expr, const char* file, int line, const char* msg) {
    std::fprintf(stderr, "corrode: assertion failed: %s (%s) at %s:%d\n", expr, msg ? msg : "",
                 file, line);
    std::abort();
}

AssertHandler gHandler = &defaultHandler;

}  // namespace

AssertHandler setAssertHandler(AssertHandler handler) {
    AssertHandler old = gHandler;
    gHandler = handler ? handler : &defaultHandler;
    return old;
}

void assertFailed(const char* expr, const char* file, int line, const char* msg) {
    gHandler(expr, file, line, msg);
}

}  // namespace corrode
