#include "grid/storage_pool.h"

#include <utility>

#include "core/memory.h"

namespace corrode {
namespace {

size_t bytesOf(const std::vector<float>& v) { return v.capacity() * sizeof(float); }

}  // namespace

std::vector<float> GridStoragePool::take(size_t count) {
    size_t best = mBuffers.size();
    bool bestSized = false;  // best's size() covers count: no write needed to use it
    for (size_t n = 0; n < mBuffers.size(); ++n) {
        const std::vector<float>& b = mBuffers[n];
        if (b.capacity() < count) continue;
        const bool sized = b.size() >= count;
        if (best == mBuffers.size() || (sized && !bestSized) ||
            (sized == bestSized && b.capacity() < mBuffers[best].capacity())) {
            best = n;
            bestSized = sized;
        }
    }
    if (best == mBuffers.size()) return {};
    std::vector<float> out = std::move(mBuffers[best]);
    mBuffers.erase(mBuffers.begin() + std::ptrdiff_t(best));
    mBytes -= bytesOf(out);
    return out;
}

void GridStoragePool::give(std::vector<float>&& storage) {
    std::vector<float> v = std::move(storage);
    storage = std::vector<float>();
    const size_t bytes = bytesOf(v);
    if (bytes < kHugePageMinBytes || bytes > mCap) return;  // freed here
    trimTo(mCap - bytes);
    mBytes += bytes;
    mBuffers.push_back(std::move(v));
}

void GridStoragePool::reshape(const GridShape& shape, ScalarGrid* grid) {
    const size_t count = size_t(shape.cellCount());
    if (grid->data().capacity() >= count) {  // its own storage will do
        grid->adopt(shape, grid->releaseStorage());
        return;
    }
    std::vector<float> pooled = take(count);
    give(grid);
    if (pooled.capacity() >= count) grid->adopt(shape, std::move(pooled));
    else grid->reset(shape);
}

int GridStoragePool::reserve(size_t count, int buffers) {
    int have = 0;
    for (const std::vector<float>& b : mBuffers) have += b.capacity() >= count;
    int added = 0;
    for (; have + added < buffers; ++added) {
        std::vector<float> fresh = freshLarge<float>(count);
        const size_t bytes = fresh.capacity() * sizeof(float);
        if (bytes < kHugePageMinBytes || mBytes + bytes > mCap) break;
        fresh.resize(count);  // the one write that maps its pages
        mBytes += bytes;
        mBuffers.push_back(std::move(fresh));
    }
    return added;
}

std::vector<const float*> GridStoragePool::bufferData() const {
    std::vector<const float*> out;
    for (const std::vector<float>& b : mBuffers) out.push_back(b.data());
    return out;
}

void GridStoragePool::setCapacityBytes(size_t bytes) {
    mCap = bytes;
    trimTo(mCap);
}

void GridStoragePool::clear() {
    mBuffers.clear();
    mBytes = 0;
}

void GridStoragePool::trimTo(size_t bytes) {
    size_t drop = 0;
    while (drop < mBuffers.size() && mBytes > bytes) mBytes -= bytesOf(mBuffers[drop++]);
    mBuffers.erase(mBuffers.begin(), mBuffers.begin() + std::ptrdiff_t(drop));
}

}  // namespace corrode
