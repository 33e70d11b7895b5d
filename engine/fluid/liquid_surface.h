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
//  1. phi is advected semi-Lagrangian (RK2 back-trace through the MAC velocity, trilinear phi;
//     optionally MacCormack with the min/max limiter of Selle et al. 2008) in the band only.
//  2. Particles move with the MAC velocity (RK2 midpoint, or RK3 of Shu-Osher), are kept inside
//     the box and pushed out of solids (to solidPhi = 0 along its gradient).
//  3. Escaped particles (on the wrong side by more than their radius, s_p phi(x_p) < -r_p) correct
//     phi on the 8 cell centres around them: phi+ = max(phi+, +(r_p - |x - x_p|)) for air
//     particles, phi- = min(phi-, -(r_p - |x - x_p|)) for liquid ones, and phi takes whichever of
//     phi+ and phi- is smaller in magnitude (Enright's merge, eq 13-15).
//  4. With solids, phi is extended into the solid cells next to the fluid (the mean of the
//     non-solid neighbours, two layers), so the surface meets a wall across it, not along it.
//  5. phi is redistanced in the band (levelset/reinit.h: the interface cells keep their zero
//     crossings, Jacobi sweeps of the Godunov update elsewhere) and clamped past it.
//  6. Escaped particles correct phi again; the others' radii are set to
//     clamp(s_p phi(x_p), rMin, rMax) (from phi after step 5).
//  7. Every reseedEvery steps (and on reset): particles far past the band, escaped by more than
//     1.5 r, or inside solids are deleted; every band cell (|phi| < seedBandCells * h at its
//     centre, outside solids) is filled up to particlesPerCell / 2 particles per side (extras
//     deleted) with new ones placed at random in the cell and attracted along the normal to a
//     random phi in s * [rMin, seedBandCells] cells (Enright 2002 sec. 3.3); the particle arrays
//     are rebuilt in cell order (the advection then walks the grids in memory order).
//
// Determinism: every parallel loop runs through core/parallel.h with chunk boundaries fixed by
// the sizes, the escaped particles correct phi in particle order on one thread (max and min are
// exact), and the random numbers are a hash of (seed, reseed count, cell, slot): the same results
// for any thread count, bit for bit. save()/load() hold every member that the next steps read,
// so a loaded surface resumes bit for bit.
//
// Cost: nothing is allocated in advance() once the particle buffers have grown to their working
// size (they keep their capacity).

#include <cstdint>
#include <functional>
#include <string>
#include <vector>

#include "fluid/mac_grid.h"
#include "levelset/level_set.h"
#include "levelset/reinit.h"

namespace corrode {

// Configuration of the liquid surface (read by reset(); a changed value takes effect on reset).
struct LiquidSurfaceSettings {
    bool particles = true;          // particle level set; false = plain level set (comparison)
    int particlesPerCell = 16;      // per band cell, half on each side; 2..256
    float seedBandCells = 3.0f;     // particles are seeded in cells with |phi| < this many cells
    int reseedEvery = 20;           // steps between reseeds (Enright 2002); >= 1
    float particleRadiusMin = 0.1f; // cells
    float particleRadiusMax = 0.5f; // cells
    float bandCells = 5.0f;         // phi is a distance within this many cells, clamped past it;
                                    // seedBandCells + 1 .. 8
    bool macCormack = false;        // second-order phi advection (limited MacCormack)
    int particleRk = 2;             // particle time integration: 2 (midpoint) or 3 (RK3)
    uint64_t seed = 1;              // deterministic seeding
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
    int64_t particles = 0;   // live particles after the step
    int64_t escaped = 0;     // escaped particles found after advection (step 3)
    int64_t escapedAfterReinit = 0;  // escaped particles found after redistancing (step 6)
    int64_t seeded = 0;      // particles added by a reseed this step (0 when none ran)
    int64_t deleted = 0;     // particles deleted by a reseed this step
    bool reseeded = false;
    double advectPhi = 0;    // step 1
    double advectParticles = 0;  // step 2 (with the escape test of step 3)
    double correct = 0;      // steps 3 and 6 (the corrections) and 4
    double reinit = 0;       // step 5
    double radii = 0;        // the escape test of step 6 and the radii
    double reseed = 0;       // step 7
    double total = 0;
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

    // Liquid volume (m^3): the sum over cells of the liquid fraction clamp(1/2 - phi / h, 0, 1)
    // (exact for a level plane) times the open fraction clamp(1/2 + solidPhi / h, 0, 1) of the
    // solid last passed to advance() (none before the first).
    double computeVolume() const;
    double volume() const { return computeVolume(); }
    int64_t particleCount() const { return mLive; }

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
    void advectPhi(const MacGrid& mac, float dt);
    void advectParticles(const MacGrid& mac, const ScalarGrid* solid, float dt);
    void findEscaped(bool adjustRadii);
    void correct();
    void extendIntoSolid(const ScalarGrid& solid);
    void redistance();
    void reseed(const ScalarGrid* solid);

    LiquidSurfaceSettings mSettings;
    LevelSet mLs;                 // phi and its brick flags (for the redistancing)
    ScalarGrid mSolid;            // the solid phi of the last advance (empty: none)
    LiquidParticles mParticles;
    int64_t mStep = 0;            // steps since reset
    int64_t mReseedCount = 0;     // reseeds since reset (feeds the random numbers)
    int64_t mLive = 0;            // live particles
    LiquidSurfaceStats mStats;

    // Scratch (no state between steps).
    ScalarGrid mTmp, mTmp2;       // advection buffers
    ScalarGrid mPlus, mMinus;     // phi+ and phi- on the cells an escaped particle touched
    std::vector<uint8_t> mTouched;      // per cell: in mTouchedList
    std::vector<int32_t> mTouchedList;  // cells touched by the correction
    std::vector<int32_t> mEscaped;      // per particle chunk: its escaped particles
    std::vector<int32_t> mEscapedCount; // per particle chunk
    std::vector<int32_t> mCellOf;       // per particle: its cell, or -1 (deleted)
    std::vector<int32_t> mCellStart;    // per cell + 1: first particle in mOrder
    std::vector<int32_t> mOrder;        // particles by cell
    std::vector<int32_t> mKeep;         // per cell: kept liquid, kept air, new liquid, new air
    std::vector<int64_t> mOutStart;     // per cell + 1: first slot of the rebuilt arrays
    std::vector<int64_t> mFailedPerChunk;  // per cell chunk: seedings that failed
    std::vector<uint8_t> mSolidState;   // per cell: 0 solid, 1 fluid or extended, 2 this layer
    LiquidParticles mNext;              // rebuilt arrays (swapped in)
    ReinitScratch mReinit;
};

}  // namespace corrode
