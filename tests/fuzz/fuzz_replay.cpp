// libFuzzer harness: the replay reader (shoot/replay.h Replay::load); every shot it accepts
// must pass validateShot.
#include <unistd.h>

#include <cstddef>
#include <cstdint>
#include <cstdio>
#include <cstdlib>
#include <string>

#include "shoot/replay.h"

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
    static const std::string path = "/tmp/corrode_fuzz_replay_" + std::to_string(::getpid()) + ".replay";
    FILE* f = std::fopen(path.c_str(), "wb");
    if (!f) return 0;
    std::fwrite(data, 1, size, f);
    std::fclose(f);
    corrode::Replay r;
    if (r.load(path).empty())
        for (const corrode::Shot& s : r.shots)
            if (!corrode::validateShot(s).empty()) std::abort();  // accepted a shot out of range
    return 0;
}
