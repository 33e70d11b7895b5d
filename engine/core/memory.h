#pragma once
// Large dense buffers (a 128^3 body's grids are 8 MiB each, a 256^3 one's 64 MiB) are backed by
// 2 MiB transparent huge pages where the kernel allows it. A fresh grid is otherwise thousands of
// 4 KiB first-touch page faults, which on the 2-core dev VM cost ~25 us each (a 128^3 body's five
// grids took ~150 ms to fill for the first time, ~40 ms with huge pages), and an 8^3 brick with
// its halo spans a dozen z-planes, each on its own small page, for the TLB. This is only advice:
// where it is not Linux, or the kernel's THP mode is "never", nothing changes but speed.

#include <cstddef>
#include <vector>

namespace corrode {

// Buffers of at least this many bytes are worth huge pages (one huge page).
constexpr size_t kHugePageMinBytes = size_t(2) << 20;

// Advises the kernel to back the 2 MiB-aligned part of [data, data + bytes) with huge pages.
// Call before the memory is first written, so the first touch already maps huge pages.
void adviseHugePages(void* data, size_t bytes);

// An empty vector with room for `count` elements, on fresh memory advised for huge pages when it
// is large. A large buffer gets one huge page of slack, so that the whole huge pages inside the
// allocation cover all of it but its unaligned ends.
template <class T>
std::vector<T> freshLarge(size_t count) {
    std::vector<T> fresh;
    if (count * sizeof(T) >= kHugePageMinBytes) {
        const size_t slack = kHugePageMinBytes / sizeof(T);
        fresh.reserve(count + slack);
        adviseHugePages(fresh.data(), (count + slack) * sizeof(T));
    } else {
        fresh.reserve(count);
    }
    return fresh;
}

// Gives `v` room for at least `count` elements (freshLarge), unless it already has room.
// Contents are kept only if no new memory was needed; callers assign all elements afterwards.
template <class T>
void reserveLarge(std::vector<T>* v, size_t count) {
    if (v->capacity() >= count) return;
    std::vector<T> fresh = freshLarge<T>(count);
    v->swap(fresh);
}

// Resizes `v` to `count` elements keeping its contents, like std::vector::resize, but a buffer
// that must grow and is large moves to fresh memory advised for huge pages (as reserveLarge).
// For scratch that grows during a call: per-brick slot buffers of a 256^3 level set are tens of
// MiB, and on 4 KiB pages each brick touches its own pages (TLB misses).
template <class T>
void resizeLarge(std::vector<T>* v, size_t count) {
    if (v->capacity() < count && count * sizeof(T) >= kHugePageMinBytes) {
        std::vector<T> fresh = freshLarge<T>(count);
        fresh.assign(v->begin(), v->end());
        v->swap(fresh);
    }
    v->resize(count);
}

}  // namespace corrode
