#pragma once
// Per-stage wall-clock timings of one World::step, shown by the UI, written to stats, and read by
// the benchmarks (Box2D's b2Profile). All values are milliseconds.

#include <chrono>

namespace corrode {

struct StepProfile {
    double total = 0;      // whole step
    double chemistry = 0;  // reaction, acid and heat transport
    double advect = 0;     // level-set motion along the normal
    double reinit = 0;     // redistancing
    double mesh = 0;       // marching cubes of the changed bricks
    double measures = 0;   // volume, mass, centre of mass, inertia
    double pieces = 0;     // connected components and splitting
    double rigid = 0;      // rigid-body dynamics and contacts
    double fluid = 0;      // the liquid: solids sampled into it, its step, its surface mesh
    double erosion = 0;    // settling, erosion and deposition speeds, their surface motion, the
                           // exchange with the liquid's sediment (paper 5.1-5.2)
    double bubbles = 0;    // the films' gas venting, bubbles spawned, risen and popped (figure 1)
};

// Adds the elapsed time of its scope to a millisecond counter.
class ScopedTimer {
public:
    explicit ScopedTimer(double* ms) : mMs(ms), mStart(std::chrono::steady_clock::now()) {}
    ~ScopedTimer() {
        const auto end = std::chrono::steady_clock::now();
        *mMs += std::chrono::duration<double, std::milli>(end - mStart).count();
    }
    ScopedTimer(const ScopedTimer&) = delete;
    ScopedTimer& operator=(const ScopedTimer&) = delete;

private:
    double* mMs;
    std::chrono::steady_clock::time_point mStart;
};

}  // namespace corrode
