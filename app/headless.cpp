#include "headless.h"

#include "run.h"

namespace corrode {

int runHeadless(const HeadlessOptions& h) {
    RunOptions o;
    o.scene = h.scene;
    o.frames = h.frames;
    o.fps = h.fps;
    o.renderEvery = h.renderEvery;
    o.width = h.width;
    o.height = h.height;
    o.outDir = h.outDir;
    o.progress = h.progress;
    return runScene(o);
}

}  // namespace corrode
