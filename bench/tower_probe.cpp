// corrode_tower_probe: RigidStacking.TowerOfTenBoxesStandsTenSecondsWithinTwoMillimetres's tower
// (ten 20 x 10 x 16 cm boxes of 2 cm cells stacked exactly on the ground, sleep off, 1/60 s
// steps, 10 s), printing the largest sideways drift of any box so far every PERIOD steps, the
// deepest sink, and the solver's median solve time (ms; instructions under callgrind).
//   corrode_tower_probe [SUBSTEPS=4] [STEPS=600] [PERIOD=60]
// The environment: SLOP, VEL_IT, RELAX_IT, HERTZ, MAX_CONTACTS set RigidSettings; FIRST_IT (with
// FIRST_N=1) the velocity and relax iterations of the first FIRST_N steps; TOWER_SEED=k shifts the
// boxes by up to 0.1 mm sideways (the drift's spread: seeds 0-7 give 6.6-13.8 mm at 4 sub-steps);
// DUMP=n prints box 5's contacts for the first n steps, BOXES=n every box's offset and tilt at n.
#include <algorithm>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <vector>

#include "rigid/rigid_solver.h"

#include "../tests/engine/rigid/rigid_test_boxes.h"
#include "probe_util.h"

using namespace corrode;
using testing_boxes::lowestY;
using testing_boxes::TestBox;

int main(int argc, char** argv) {
    const int substeps = argc > 1 ? std::atoi(argv[1]) : 4;
    const int steps = argc > 2 ? std::atoi(argv[2]) : 600;
    const int period = argc > 3 ? std::max(1, std::atoi(argv[3])) : 60;
    const TestBox box(Vec3(0.0f), Vec3(0.1f, 0.05f, 0.08f), 0.02f);
    const std::vector<RigidShape> shapes(10, box.shape());
    RigidSettings settings;
    settings.allowSleep = false;
    settings.substeps = substeps;
    // Settings to try, by environment: SLOP (m), VEL_IT, RELAX_IT, HERTZ, MAX_CONTACTS.
    if (const char* e = std::getenv("SLOP")) settings.slop = float(std::atof(e));
    if (const char* e = std::getenv("VEL_IT")) settings.velocityIterations = std::atoi(e);
    if (const char* e = std::getenv("RELAX_IT")) settings.relaxIterations = std::atoi(e);
    if (const char* e = std::getenv("HERTZ")) settings.contactHertz = float(std::atof(e));
    if (const char* e = std::getenv("MAX_CONTACTS")) settings.maxContactsPerPair = std::atoi(e);
    if (const char* e = std::getenv("BLOCK")) settings.blockNormals = std::atoi(e) != 0;
    std::vector<RigidBody> bodies;
    const int seed = std::getenv("TOWER_SEED") ? std::atoi(std::getenv("TOWER_SEED")) : 0;
    for (int k = 0; k < 10; ++k) {
        const float jx = seed ? 1e-4f * std::sin(float(seed * 13 + k * 7)) : 0.0f;
        const float jz = seed ? 1e-4f * std::cos(float(seed * 17 + k * 3)) : 0.0f;
        bodies.push_back(box.body(1000.0f, Vec3(jx, 0.05f + 0.1f * float(k), jz)));
    }
    const std::vector<RigidBody> start = bodies;
    RigidSolver solver;
    RigidStats stats;
    float drift = 0.0f, sink = 0.0f;
    std::vector<double> solve;
    for (int n = 1; n <= steps; ++n) {
        CALLGRIND_START_INSTRUMENTATION;
        RigidSettings st = settings;
        if (std::getenv("FIRST_IT") && n <= std::atoi(std::getenv("FIRST_N") ? std::getenv("FIRST_N") : "1")) {
            st.velocityIterations = std::atoi(std::getenv("FIRST_IT"));
            st.relaxIterations = std::atoi(std::getenv("FIRST_IT"));
        }
        solver.step(st, 1.0f / 60.0f, Vec3(0.0f, -9.81f, 0.0f), shapes, &bodies, &stats);
        CALLGRIND_STOP_INSTRUMENTATION;
        solve.push_back(stats.solveMs);
        if (std::getenv("DUMP") && n <= std::atoi(std::getenv("DUMP")))
            for (const RigidContact& c : solver.contacts())
                if (c.bodyA == 5)
                    std::printf("  step %d A %d B %d local (%.3f %.3f %.3f) sep %.5f n (%.2f %.2f %.2f) imp %.4f\n", n, c.bodyA,
                                c.bodyB, c.localPointA.x, c.localPointA.y, c.localPointA.z, c.separation, c.normal.x,
                                c.normal.y, c.normal.z, c.normalImpulse);
        for (int k = 0; k < 10; ++k) {
            const Vec3 d = bodies[size_t(k)].worldCom() - start[size_t(k)].worldCom();
            drift = std::max(drift, std::hypot(d.x, d.z));
            float below = 0.0f;
            if (k > 0)
                for (int c = 0; c < 8; ++c) {
                    const Vec3 s((c & 1) ? 1.0f : -1.0f, (c & 2) ? 1.0f : -1.0f, (c & 4) ? 1.0f : -1.0f);
                    below = std::max(below, bodies[size_t(k - 1)].pose.toWorld(box.center + s * box.half).y);
                }
            sink = std::max(sink, k == 0 ? -lowestY(box, bodies[size_t(k)]) : below - lowestY(box, bodies[size_t(k)]));
        }
        if (std::getenv("BOXES") && n == std::atoi(std::getenv("BOXES")))
            for (int k = 0; k < 10; ++k) {
                const Vec3 d = bodies[size_t(k)].worldCom() - start[size_t(k)].worldCom();
                const Vec3 up = bodies[size_t(k)].pose.rotation * Vec3(0.0f, 1.0f, 0.0f);
                // Slide: the offset from the box below, less what the below's tilt explains.
                std::printf("  box %d com (%.3f %.3f %.3f) mm tilt (%.3f %.3f) mrad\n", k, 1e3 * d.x, 1e3 * d.y, 1e3 * d.z,
                            1e3 * up.x, 1e3 * up.z);
            }
        if (n % period == 0) {
            const Vec3 top = bodies[9].worldCom() - start[9].worldCom();
            std::printf("t %5.2f drift %.3f mm, top (%.3f %.3f %.3f) mm, sink %.3f mm, contacts %d warm %d\n", float(n) / 60.0f, 1e3 * drift,
                        1e3 * top.x, 1e3 * top.y, 1e3 * top.z, 1e3 * sink, stats.contacts, stats.warmStarted);
        }
    }
    std::printf("substeps %d: drift %.3f mm sink %.3f mm solve median %.4f ms\n", substeps, 1e3 * drift, 1e3 * sink,
                corrode_probe::quantile(solve, 0.5));
}
