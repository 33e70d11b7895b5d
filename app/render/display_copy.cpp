#include "render/display_copy.h"

namespace corrode {

namespace {

// What the renderer, the aim and the panels read of a body (see the header).
Body leanBody(const Body& b) {
    Body d;
    d.id = b.id;
    d.name = b.name;
    d.color = b.color;
    d.levelSet = b.levelSet;     // the aim's raycast, the etch grid's shape, the film's offset
    d.chem.acid = b.chem.acid;   // stain, fumes
    d.chem.temperature = b.chem.temperature;  // glow, sparks
    d.chem.gas = b.chem.gas;     // fumes
    d.material = b.material;
    d.ledger = b.ledger;
    d.erosion.erodible = b.erosion.erodible;
    d.erosion.acceptsDeposits = b.erosion.acceptsDeposits;
    d.erosion.material = b.erosion.material;
    d.erosion.depositDensity = b.erosion.depositDensity;
    d.erosion.criticalShear = b.erosion.criticalShear;  // the tau_c overlay
    d.erosion.move = b.erosion.move;
    d.rigid = b.rigid;
    d.mass = b.mass;
    d.mesher = b.mesher;         // the surface mesh
    d.meshVersion = b.meshVersion;
    d.localMin = b.localMin;
    d.localMax = b.localMax;
    return d;
}

}  // namespace

std::unique_ptr<World> displayCopy(const World& w, const DisplayCopyOptions& options) {
    auto d = std::make_unique<World>();
    d->settings = w.settings;
    d->gravity = w.gravity;
    d->camera = w.camera;
    if (options.full) {
        d->bodies() = w.bodies();
    } else {
        d->bodies().reserve(w.bodies().size());
        for (const Body& b : w.bodies()) d->bodies().push_back(leanBody(b));
    }
    World::State st = options.full ? w.saveState() : w.saveStateWithoutFluid();
    st.fluid.clear();   // the liquid's grids are copied below
    st.bubbles.clear();
    st.recorded = Replay{};
    st.playback = Replay{};
    d->loadState(std::move(st));
    d->restoreImpacts(w.impacts(), w.impactCount());
    const FluidPart& f = w.fluid();
    FluidPart& g = d->fluid();
    g.enabled = f.enabled;
    g.present = f.present;
    g.config = f.config;
    g.settings = f.settings;
    g.built = f.built;
    g.stats = f.stats;
    g.initialVolume = f.initialVolume;
    g.volume = f.volume;
    g.sediment = f.sediment;
    g.surfaceMesh = w.liquidMesh();  // meshed now if the liquid moved since
    g.surfaceMeshStale = false;
    g.twoWay = f.twoWay;
    g.damping = f.damping;
    g.hose = f.hose;
    g.surfaceVersion = f.surfaceVersion;
    g.liquidAcid = f.liquidAcid;
    g.state.time = f.state.time;
    if (f.enabled && f.built) {  // what the fumes read (liquidPhiAt: under the liquid, bubbles, not fumes)
        g.state.config = f.state.config;
        g.state.cells = f.state.cells;
        g.state.surface = f.state.surface;
        // What the ledgers (World::totals: sediment and acid in the liquid) and the panels read.
        g.state.steps = f.state.steps;
        g.state.temperature = f.state.temperature;
        g.state.acid = f.state.acid;
        g.state.sediment = f.state.sediment;
        g.state.solidPhi = f.state.solidPhi;
        if (options.full) {  // read by nothing the display draws or shows
            g.state.mac = f.state.mac;
            g.state.pressure = f.state.pressure;
            g.state.solidNodePhi = f.state.solidNodePhi;
            for (int a = 0; a < 3; ++a) g.state.faceWeight[a] = f.state.faceWeight[a];
        }
    }
    d->bubbles() = w.bubbles();
    return d;
}

}  // namespace corrode
