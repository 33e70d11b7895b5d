#include "grid/grid3.h"

#if defined(__linux__)
#include <sys/mman.h>
#include <unistd.h>
#endif

namespace corrode {

void adviseHugePages(void* data, size_t bytes) {
#if defined(__linux__) && defined(MADV_HUGEPAGE)
    // madvise wants a page-aligned start: advise the whole pages inside the range.
    const uintptr_t page = uintptr_t(sysconf(_SC_PAGESIZE));
    const uintptr_t begin = (uintptr_t(data) + page - 1) & ~(page - 1);
    const uintptr_t end = (uintptr_t(data) + bytes) & ~(page - 1);
    if (end > begin) madvise(reinterpret_cast<void*>(begin), end - begin, MADV_HUGEPAGE);  // a hint
#else
    (void)data;
    (void)bytes;
#endif
}

}  // namespace corrode
