#pragma once
// Which compiled variant of the level-set row kernels (advectNormal, reinitialize) runs.
//
// With GCC on x86-64 Linux the kernels are built for the baseline, for AVX2 + FMA (x86-64-v3,
// 8 lanes: one brick row per vector) and for AVX-512 (x86-64-v4, 16 lanes: two brick rows or four
// half rows per vector), and the variant is chosen at run time. The 8- and 16-lane variants give
// the same results bit for bit (every lane does the same arithmetic); the baseline may differ
// from them in the last bit (no FMA). A machine always runs the same variant, so results never
// depend on the thread count.

namespace corrode {

// True when this build has the 16-lane kernels and this CPU can run them.
bool wideKernelsSupported();
// Whether the 16-lane kernels run: by default wherever they are supported, unless the
// environment variable CORRODE_NO_WIDE is set (to compare the two on one machine).
bool wideKernelsEnabled();
// Turns the 16-lane kernels on (where supported) or off, and returns the previous setting. Not
// to be called while a level-set call runs.
bool setWideKernels(bool on);

}  // namespace corrode
