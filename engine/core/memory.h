#pragma once
// Large dense buffers (the 256^3 level sets are 64 MiB each) are read brick by brick: an 8^3
// brick with its halo spans a dozen z-planes, each on its own 4 KiB page, so with ordinary pages
// nearly every row a kernel touches misses the TLB. Backing such buffers with 2 MiB transparent
// huge pages removes those misses. This is only advice to the kernel: where it is not Linux, the
// kernel's THP mode is "never", or the range is too small, nothing changes but speed.

#include <cstddef>
#include <vector>

namespace corrode {

// Buffers of at least this many bytes are worth huge pages.
constexpr size_t kHugePageMinBytes = size_t(4) << 20;

// Advises the kernel to back the 2 MiB-aligned part of [data, data + bytes) with huge pages.
// Call before the memory is first written, so the first touch already maps huge pages.
void adviseHugePages(void* data, size_t bytes);

// Gives `v` room for exactly `count` elements, on fresh memory advised for huge pages when it is
// large, unless it already has room. Contents are kept only if no new memory was needed; callers
// assign all elements afterwards.
template <class T>
void reserveLarge(std::vector<T>* v, size_t count) {
    if (v->capacity() >= count) return;
    std::vector<T> fresh;
    fresh.reserve(count);
    if (count * sizeof(T) >= kHugePageMinBytes) adviseHugePages(fresh.data(), count * sizeof(T));
    v->swap(fresh);
}

}  // namespace corrode
