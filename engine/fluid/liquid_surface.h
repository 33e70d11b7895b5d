#pragma once
// The liquid's free surface: a particle level set (Enright, Fedkiw, Ferziger, Mitchell 2002,
// "A hybrid particle level set method for improved interface capturing", JCP 183), with the
// first-order semi-Lagrangian level set of Enright, Losasso, Fedkiw 2005. Paper section 3.
//
// State: the liquid level set phi on the fluid's cell grid (MacGrid::cells; cell centres; metres;
// phi < 0 inside the liquid, the solids' sign convention), a signed distance inside a narrow band
// of bandCells cells and clamped to +-bandCells * h past it (sign kept everywhere), and marker
// particles on both sides of the surface (sign -1 on the liquid side, +1 on the air side), each a
// sphere of radius r in [particleRadiusMin, particleRadiusMax] cells tangent to the surface.
//
// One advance(mac, solidPhi, dt), Enright 2002 sec. 3 (settings.particles == false skips every
// particle stage: the plain level set, kept to show the volume it loses):
//  0. Optional (airProjectionIterations > 0, for both modes): the velocity that moves phi and
//     the particles is first made divergence-free in the air within airBandCells of the liquid
//     (projectAirBand, on a copy). Found in session 17: the fluid's extrapolated air velocity is
//     not divergence-free, and a surface moving into those cells is compressed by it until the
//     next projection, a drift of order dt that no particle sees (it moves with the surface, by
//     less than rMin): the sloshing tank's -5.4% over 10 s (24 or 48 cells across alike; -1.8%,
//     -1.0%, -0.46% at 2 s with frames of 1/30, 1/60, 1/240 s) becomes +1.5%. Since session 19
//     the fluid makes its own air velocity divergence-free near the liquid
//     (FluidSettings::airDivergenceLayers; the tank's drift -0.4%), and this projection on top
//     changes the sloshing tank little (+0.7%) but the dam break's loss (49% -> 29% at 24 cells).
//  1. phi is advected in the band by a semi-Lagrangian step (RK2 back-trace through the
//     cell-centred velocity, trilinear phi), corrected by default to MacCormack with the min/max
//     limiter of Selle et al. 2008 (the plain semi-Lagrangian step loses the whole LeVeque sphere
//     at 64^3, see the tests).
//  2. Particles move with the velocity (RK2 midpoint, or RK3 of Shu-Osher), are kept inside the
//     box and pushed out of solids (to solidPhi = 0 along its gradient). Velocity is sampled
//     trilinearly from the cell-centred average of the faces (one set of weights for the three
//     components, second order like the face interpolation).
//  3. Escaped particles further than deleteEscapedCells on the wrong side are deleted (when that
//     is > 0; Enright's removal of escaped particles far from the interface): liquid particles
//     stranded in the air and air trapped in the liquid otherwise correct phi every step, which
//     left thin liquid hanging in the air and kept a settling tank moving (the bundled dam break
//     at 32 cells: 3655 escapes a step and 14 detached liquid cells at 3.5 s, 94 and none with
//     0.5 cells; ParticleLevelSet tests).
//     With deleteEscapedAir (off by default) every escaped air particle is deleted here too:
//     in the one-phase fluid an air pocket inside the liquid is p = 0, a hole the liquid drains
//     into, and an escaped air particle kept carving it open (session 20, see the setting).
//     Escaped particles (on the wrong side by more than their radius, s_p phi(x_p) < -r_p) correct
//     phi on the 8 cell centres around them: phi+ = max(phi+, +(r_p - |x - x_p|)) for air
//     particles, phi- = min(phi-, -(r_p - |x - x_p|)) for liquid ones, and phi takes whichever of
//     phi+ and phi- is smaller in magnitude (Enright's merge). The radii of the others are set to
//     clamp(s_p phi(x_p), rMin, rMax).
//  4. With solids, phi is extended into the solid cells next to the fluid (the mean of the
//     non-solid neighbours, two layers), so the surface meets a wall across it, not along it.
//  5. phi is redistanced in the band (levelset/reinit.h: the interface cells keep their zero
//     crossings, Jacobi sweeps of the Godunov update elsewhere) and clamped past it.
//  6. The particles within half a cell of escaping after step 3 are tested again on the
//     redistanced phi (redistancing keeps the crossings and moves phi far less than that near
//     them); the escaped ones correct phi again, the others' radii are set again.
//  7. Every reseedEvery steps (and on reset) the particle arrays are rebuilt in cell order
//     (Enright 2002 sec. 3.3): particles in cells outside the seeding band (|phi| >=
//     seedBandCells * h at the centre, or inside a solid) are deleted; a cell keeps at most
//     particlesPerCell, its escaped particles first (they carry what the grid lost; Enright keeps
//     them, and deleting them doubled the LeVeque test's loss); a band cell with fewer, and no
//     escaped particle (there the grid's sign is in dispute), is filled up with new particles at
//     random points of the cell, each taking the side it lands on (so the band fills evenly, half
//     on each side), attracted along the normal into s * [rMin, seedBandCells * h] when it lies
//     outside that range.
//
// Determinism: every parallel loop runs through core/parallel.h with chunk boundaries fixed by
// the sizes, the escaped particles correct phi in particle order on one thread (max and min are
// exact), and the random numbers are a hash of (seed, reseed count, cell, slot): the same results
// for any thread count, bit for bit. save()/load() hold every member that the next steps read,
// so a loaded surface resumes bit for bit.
//
// Cost: this file's code allocates nothing in advance() once the particle buffers have grown to
// their working size (they keep their capacity; counted with a replaced operator new: the 14
// allocations of a warm step all come from levelset's reinitialize()). Measured at
// 64x32x64 on the 2-core dev VM (Release, a wavy half-full tank under a swirl, mean over 60 steps
// with the reseeds): particle level set with 8 particles per cell (275k particles) 4.0 ms per
// advance on 2 threads (7.8 ms on 1), with 16 (551k) 6.1 ms; plain level set 1.9 ms. About
// 1.7 ms of the 4.0 are the particle loop, 1.3 ms phi's MacCormack advection, 0.6 ms the
// redistancing; a reseed step costs about 4 ms more (its counting sort is serial).

#include <cstdint>
#include <functional>
#include <string>
#include <utility>
#include <vector>

#include "fluid/mac_grid.h"
#include "levelset/level_set.h"
#include "levelset/reinit.h"

namespace corrode {

// Configuration of the liquid surface (read by reset(); a changed value takes effect on reset).
struct LiquidSurfaceSettings {
    bool particles = true;           // particle level set; false = plain level set (comparison)
    int particlesPerCell = 8;        // per band cell (both sides together); 2..256. 8, not 16:
                                     // the same volume loss in the tests (LeVeque 2.4% at 64^3
                                     // with 8 and with 16), half the cost
    float seedBandCells = 3.0f;      // particles are seeded in cells with |phi| < this many cells
    int reseedEvery = 20;            // steps between reseeds (Enright 2002); >= 1
    float particleRadiusMin = 0.1f;  // cells
    float particleRadiusMax = 0.5f;  // cells
    float bandCells = 4.0f;          // phi is a distance within this many cells, clamped past it;
                                     // seedBandCells + 1 .. 8
    bool macCormack = true;          // second-order phi advection (limited MacCormack); false =
                                     // plain semi-Lagrangian (far more diffusive at 64^3)
    int particleRk = 2;              // particle time integration: 2 (midpoint) or 3 (RK3)
    uint64_t seed = 1;               // deterministic seeding
    // Escaped particles further than this many cells on the wrong side of the advected phi are
    // deleted, not used (Enright 2002: escaped particles far from the interface are removed; here
    // they were liquid stranded in the air and air trapped in the liquid that kept correcting phi
    // every step). 0 = never. 0.1 .. 8.
    float deleteEscapedCells = 0.0f;
    // The same for the escaped air particles alone (inside the liquid by more than this many
    // cells); 0 = deleteEscapedCells for both signs (default). Session 24: the one-phase fluid
    // holds no air pocket thinner than a cell (its p = 0 is a hole the liquid drains into),
    // while a liquid sheet or drop thinner than a cell is moved by it and only its escaped
    // liquid particles keep it: deleteEscapedCells 1.25 with 0.3 for the air (the bundled 0.5
    // for both otherwise) makes the dam break's own worst drift over 10 s (no ledger, air
    // projection 30, airDivergenceLayers 3) 12% on average over cfl 1, 2, 3 x reseedEvery 10,
    // 20, 40 at a = 8 (at most 20%, no gain above 0.4%) against the plain level set's 22%
    // (at most 28%) and the bundled options' 25% (at most 39%); at a = 16 12-15% against
    // 14-21%. Sensitive to the air's distance: 0.2 gained 95% in one of the nine runs, 0.25 9%.
    // 0 or 0.1 .. 8.
    float deleteEscapedAirCells = 0.0f;
    // Red-black Gauss-Seidel sweeps that make the transporting velocity divergence-free in the
    // air cells within airBandCells of the liquid (the liquid's faces kept, p = 0 past the band),
    // on a copy (the fluid's velocity is not changed). The extrapolated air velocity is not
    // divergence-free, and a surface that moves into those cells in a step is compressed or
    // expanded by it until the next projection: a volume drift of order dt that does not shrink
    // with h. 0 = off (the velocity as given). 0 .. 1000.
    int airProjectionIterations = 0;
    float airBandCells = 3.0f;       // 1 .. 8
    // Particles move with the face velocities interpolated on their own staggered grids (the
    // MAC grid's interpolant) instead of the cell-centred average that phi's back-traces use.
    // Measured in session 17: no gain (the sloshing drift the same, the dam break worse: the
    // particles then disagree with phi's own transport), kept for comparison.
    bool particleFaceVelocity = false;
    // Escaped air particles (sign +1, inside the liquid by more than their radius) are deleted
    // instead of correcting phi (session 20; off by default). For the one-phase fluid: the air
    // is not simulated and its pressure is 0, so a pocket of air inside the liquid is a hole
    // that the liquid drains into (the ghost-fluid projection puts p = 0 there), not a bubble
    // that holds its volume. An escaped air particle kept that hole open (phi+ = max(phi+,
    // r - |x - x_p|) on its cell corners, after the advection and again after the
    // redistancing) and each step's inflow into it was liquid destroyed. Liquid particles
    // escaped into the air are drops and sheets, which the one-phase fluid does move: they keep
    // correcting (Enright 2002). Measured without the ledger (particle_level_set_test): with
    // the bundled scenes' options (deleteEscapedCells 0.5, airProjectionIterations 30, the
    // fluid's airDivergenceLayers 3) the dam break's worst drift over 10 s falls from 28% to
    // 14% (24 cells) and from 30% to 9% (48 cells). Only with a divergence-free transport
    // velocity and the far-escape deletion: then nothing removes the liquid that escaped liquid
    // particles add where that velocity spreads them, and without those options the dam break
    // gains 80-150% instead of losing 50%. Nor with more sub-steps: at cfl 1 (3 sub-steps a
    // frame) the same dam break gains 50-60% at 24 cells and 50-110% at 48 (each advance's
    // liquid corrections add a little more than its redistancing takes away, and nothing takes
    // it back); at cfl 2 and 3 the worst is 8-17% at 24 cells over reseedEvery 10..40 and
    // deleteEscapedCells 0.25..0.5 (the old correction: 16-39% lost). A diagnosis of the air
    // side's share of the loss, not yet a fix. Off (Enright's symmetric correction) is right for a
    // surface moved by a given divergence-free flow: the LeVeque and Zalesak tests gain 27% and
    // +2% and lose their shape without the air particles.
    bool deleteEscapedAir = false;
};

// Marker particles, structure of arrays (fluid frame, metres). A slot with sign 0 is dead (a
// seeding that failed, a particle removed with the liquid) and is skipped; reseeding compacts.
struct LiquidParticles {
    std::vector<Vec3> position;  // m
    std::vector<float> radius;   // m
    std::vector<int8_t> sign;    // -1 liquid side, +1 air side, 0 dead slot
    size_t size() const { return position.size(); }
};

// Counts and timings of the last advance() (milliseconds).
struct LiquidSurfaceStats {
    int64_t particles = 0;           // live particles after the step
    int64_t escaped = 0;             // escaped particles found after advection (step 3)
    int64_t escapedAfterReinit = 0;  // escaped particles found after redistancing (step 6)
    int64_t seeded = 0;              // particles added by a reseed this step (0 when none ran)
    int64_t deleted = 0;             // particles deleted by a reseed this step
    int64_t escapedDeleted = 0;      // escaped particles deleted (deleteEscapedCells or
                                     // deleteEscapedAir) this step
    bool reseeded = false;
    double advectPhi = 0;        // step 1
    double advectParticles = 0;  // step 2 (with the escape test of step 3)
    double correct = 0;          // steps 3 and 6 (the corrections) and 4
    double reinit = 0;           // step 5
    double radii = 0;            // the escape test of step 6 and the radii
    double reseed = 0;           // step 7
    double airProjection = 0;    // projectAirBand (before step 1)
    double total = 0;
    // The liquid volume's change (m^3, computeVolume()) over each stage of this step, measured
    // only when setMeasureStageVolumes(true) (diagnostics: each costs a pass over the grid).
    double dvAdvectPhi = 0;     // step 1
    double dvCorrect = 0;       // step 3
    double dvExtend = 0;        // step 4
    double dvRedistance = 0;    // step 5
    double dvRecorrect = 0;     // step 6
    // The corrections' change (steps 3 and 6 together) split by the side that won each cell:
    // phi+ (the air particles) and phi- (the liquid particles).
    double dvCorrectAir = 0, dvCorrectLiquid = 0;
    // The transport velocity's own volume change over the step (measureTransportDivergence):
    // sum of f div(u) h^3 dt over the liquid cells (phi < 0) and over the air cells holding a
    // part of a cell of liquid (0 <= phi < h / 2).
    double dvDivLiquid = 0, dvDivAir = 0;
};

class LiquidSurface {
public:
    // Starts a surface on `cells` (the MacGrid's cell grid) with phi = initialPhi at the cell
    // centres (any function negative inside the liquid; it is redistanced), seeding particles.
    void reset(const GridShape& cells, const std::function<float(const Vec3&)>& initialPhi,
               const LiquidSurfaceSettings& settings);

    // One step of length dt (s) through the face velocities of `mac` (mac.cells must equal the
    // surface's cells). `solidPhi`: cell-centred on the same cells, phi < 0 inside solids; an
    // empty grid (cellCount() == 0) means no solids. A copy of it is kept for volume().
    void advance(const MacGrid& mac, const ScalarGrid& solidPhi, float dt);

    // The box's faces (-x, +x, -y, +y, -z, +z) that are open (outside them is air): phi's
    // back-traces that leave through one read air, particles that cross one are removed. Not
    // state (the fluid sets it before every advance from its boundary settings); default none.
    void setOpenFaces(const bool open[6]) {
        for (int f = 0; f < 6; ++f) mOpen[f] = open[f];
    }

    // The solid that volume() counts until the next advance (before the first one: the liquid
    // given at reset that lies inside solids is not counted).
    void setVolumeSolid(const ScalarGrid& solidPhi) { mSolid = solidPhi; }

    // The liquid level set (see the file comment). Code that edits it through the non-const
    // accessor keeps the sign convention; values past the band are clamped on the next step.
    const ScalarGrid& phi() const { return mLs.phi; }
    ScalarGrid& phi() { return mLs.phi; }
    const GridShape& cells() const { return mLs.phi.shape(); }
    float bandWidth() const { return mLs.bandWidth(); }  // m
    const LiquidParticles& particles() const { return mParticles; }
    const LiquidSurfaceSettings& settings() const { return mSettings; }
    const LiquidSurfaceStats& stats() const { return mStats; }
    int64_t stepCount() const { return mStep; }
    // Diagnostics, not state: LiquidSurfaceStats::dv* measured per stage (default off).
    void setMeasureStageVolumes(bool on) { mMeasureStageVolumes = on; }

    // Liquid volume (m^3): the sum over cells of the liquid fraction clamp(1/2 - phi / h, 0, 1)
    // (exact for a level plane) times the open fraction clamp(1/2 + solidPhi / h, 0, 1) of the
    // solid last passed to advance() (none before the first).
    double computeVolume() const;
    double volume() const { return computeVolume(); }
    int64_t particleCount() const { return mLive; }

    // Optional volume correction, for callers that keep a ledger (initial + emitted - drained):
    // offsets phi in the band by one uniform distance so that computeVolume() returns
    // `targetVolume` (Newton on the estimator, whose derivative is h^2 times the open fraction
    // of each cell with |phi| < h / 2; at most maxShiftCells per call). Not part of Enright's
    // method and not called by advance(): the particle level set's own drift is what the tests
    // measure. Returns the offset applied (m, > 0 adds liquid); *volumeBefore, when given, gets
    // the volume it started from (computeVolume()'s value, bitwise, from its own first pass).
    double correctVolume(double targetVolume, float maxShiftCells = 0.25f, double* volumeBefore = nullptr);

    // Adds liquid: phi = min(phi, shapePhi) (emitters, hoses); the new liquid is seeded on the
    // next reseed, and air particles inside the shape (shapePhi < r) are deleted so they do not
    // carve it back. Only cells and particles inside the box [lo, hi] (fluid frame, m) are
    // visited when one is given (pass the shape's bounds plus a cell for speed).
    void addLiquid(const std::function<float(const Vec3&)>& shapePhi);
    void addLiquid(const std::function<float(const Vec3&)>& shapePhi, const Vec3& lo,
                   const Vec3& hi);
    // Removes liquid (drains): phi = max(phi, -shapePhi); liquid particles inside are deleted.
    void removeLiquid(const std::function<float(const Vec3&)>& shapePhi);
    void removeLiquid(const std::function<float(const Vec3&)>& shapePhi, const Vec3& lo,
                      const Vec3& hi);

    // Checkpoint: every member the next steps read (settings, phi, particles, counters, the
    // kept solid), as bytes; load() resumes bit for bit, or returns false with a message.
    void save(std::vector<uint8_t>* out) const;
    bool load(const uint8_t* data, size_t size, std::string* error);

private:
    void editLiquid(const std::function<float(const Vec3&)>& shapePhi, const Vec3& lo,
                    const Vec3& hi, bool add);
    void buildVelocity(const MacGrid& mac);
    const MacGrid& projectAirBand(const MacGrid& mac, const ScalarGrid* solid);
    void advectPhi(float dt);
    void refreshGhostPhi();
    void advectParticles(const MacGrid& mac, const ScalarGrid* solid, float dt);
    void recheckEscaped();
    void correct();
    void extendIntoSolid(const ScalarGrid& solid);
    void redistance();
    void keepOpenRows(int rows);
    void restoreOpenRows();
    void measureTransportDivergence(const MacGrid& vel, float dt, LiquidSurfaceStats* st) const;
    void reseed(const ScalarGrid* solid);

    LiquidSurfaceSettings mSettings;
    LevelSet mLs;       // phi and its brick flags (for the redistancing)
    ScalarGrid mSolid;  // the solid phi of the last advance (empty: none)
    LiquidParticles mParticles;
    int64_t mStep = 0;         // steps since reset
    int64_t mReseedCount = 0;  // reseeds since reset (feeds the random numbers)
    int64_t mLive = 0;         // live particles
    int64_t mEscapedDeleted = 0;  // this step's escaped particles deleted (stats)
    LiquidSurfaceStats mStats;
    bool mMeasureStageVolumes = false;  // diagnostics (not state)
    double mDvAir = 0, mDvLiquid = 0;   // diagnostics: this step's corrections, by side

    // Scratch (no state between steps).
    ScalarGrid mTmp, mTmp2;             // advection buffers
    std::vector<Vec3> mSrc;             // per band cell: the forward back-trace's foot (MacCormack)
    ScalarGrid mPlus, mMinus;           // phi+ and phi- on the cells an escaped particle touched
    std::vector<uint8_t> mTouched;      // per cell: in mTouchedList
    std::vector<int32_t> mTouchedList;  // cells touched by the correction
    std::vector<int32_t> mEscaped;      // per particle chunk: its escaped particles
    std::vector<int32_t> mEscapedCount;    // per particle chunk
    std::vector<int32_t> mNear;            // per particle chunk: particles near escaping
    std::vector<int32_t> mNearCount;       // per particle chunk
    std::vector<int32_t> mDeadCount;       // per particle chunk: removed at open faces
    bool mOpen[6] = {false, false, false, false, false, false};
    std::vector<std::pair<int32_t, float>> mOpenKeep;  // keepOpenRows' cells and values
    std::vector<uint8_t> mRowAir;  // correctVolume: per (j, k) row, 1 = every phi >= bandWidth
    std::vector<int64_t> mOpenRowStart;  // keepOpenRows: each cell row's first entry
    std::vector<float> mVel4;              // per cell and a ghost layer: velocity (m/s) and phi
    std::vector<int32_t> mCellOf;          // per particle: its cell, or -1 (deleted)
    std::vector<uint8_t> mEscapedFlag;     // per particle: escaped (reseed)
    std::vector<int32_t> mCellStart;       // per cell + 1: first particle in mOrder
    std::vector<int32_t> mOrder;           // particles by cell
    std::vector<int32_t> mKeep;            // per cell: kept liquid, kept air, new liquid, new air
    std::vector<int64_t> mOutStart;        // per cell + 1: first slot of the rebuilt arrays
    std::vector<int64_t> mFailedPerChunk;  // per cell chunk: seedings that failed
    std::vector<uint8_t> mSolidState;  // per cell: 0 solid, 1 fluid, 2 / 3 filled in layer 0 / 1
    LiquidParticles mNext;                 // rebuilt arrays (swapped in)
    ReinitScratch mReinit;
    MacGrid mAirMac;                // projectAirBand's velocity
    std::vector<float> mAirP;       // per cell: its pressure-like potential (band air cells)
    std::vector<float> mAirDiv;     // per cell: the divergence of the given velocity
    std::vector<uint8_t> mAirKind;  // per cell: 0 fixed (liquid, solid), 1 band air, 2 far air
    std::vector<int> mAirRowLo, mAirRowHi;  // per row (j, k): its band cells' range
    std::vector<int32_t> mAirRows;          // rows with a band cell
};

}  // namespace corrode
