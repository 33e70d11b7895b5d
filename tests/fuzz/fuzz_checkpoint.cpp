// libFuzzer harness: the checkpoint loader (scene/checkpoint.h readCheckpoint). The checksum
// would stop almost every mutation at the end, so the harness re-signs the payload before
// reading: the fuzzer then reaches the loader's size and range checks. Every input must give a
// message or a state, without allocating more than the file could hold (run with -rss_limit_mb).
#include <unistd.h>

#include <cstddef>
#include <cstdint>
#include <cstdio>
#include <cstring>
#include <string>
#include <vector>

#include "scene/checkpoint.h"

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
    std::string bytes(reinterpret_cast<const char*>(data), size);
    constexpr size_t kHeader = 8 + 4 + 4 + 8 + 8;
    if (bytes.size() >= kHeader + 4) {  // fix the payload size and the FNV-1a hash
        const uint64_t payload = bytes.size() - kHeader - 4;
        std::memcpy(&bytes[16], &payload, 8);
        uint64_t h = 1469598103934665603ull;
        for (size_t i = kHeader; i < bytes.size() - 4; ++i)
            h = (h ^ static_cast<unsigned char>(bytes[i])) * 1099511628211ull;
        std::memcpy(&bytes[24], &h, 8);
    }
    static const std::string path = "/tmp/corrode_fuzz_ckpt_" + std::to_string(::getpid()) + ".ckpt";
    FILE* f = std::fopen(path.c_str(), "wb");
    if (!f) return 0;
    std::fwrite(bytes.data(), 1, bytes.size(), f);
    std::fclose(f);
    corrode::CheckpointMeta meta;
    std::vector<corrode::Body> bodies;
    corrode::World::State state;
    (void)corrode::readCheckpoint(path, &meta, &bodies, &state);
    return 0;
}
