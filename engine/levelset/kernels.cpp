#include "levelset/kernels.h"

#include <cstdlib>

#include "levelset/brick_kernels.h"

namespace corrode {
namespace {

bool& wideState() {
    static bool on = wideKernelsSupported() && !std::getenv("CORRODE_NO_WIDE");
    return on;
}

}  // namespace

bool wideKernelsSupported() {
#if defined(CORRODE_WIDE_KERNELS)
    static const bool supported = __builtin_cpu_supports("x86-64-v4");
    return supported;
#else
    return false;
#endif
}

bool wideKernelsEnabled() { return wideState(); }

bool setWideKernels(bool on) {
    const bool was = wideState();
    wideState() = on && wideKernelsSupported();
    return was;
}

}  // namespace corrode
