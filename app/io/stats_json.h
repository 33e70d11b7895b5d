#pragma once
// stats.jsonl: one JSON object per frame (keys in a fixed order; numbers printed so that the same
// state always gives the same text, so runs can be compared with diff). Timings are the only
// values that differ between identical runs; they come last, under "timings_ms".
//
//   frame            index of the frame (0 is the state after the first frame's steps)
//   time             s, simulated time at the end of the frame
//   steps            World::step calls in this frame
//   bodies[]         id, name, dynamic, sleeping, volume (m^3), mass (kg), com (m, world),
//                    velocity (m/s, of the COM), angular_velocity (rad/s, world)
//   totals           solid_volume (m^3), solid_mass (kg), acid (mol HCl on the solids),
//                    acid_in_flight (mol, in acid balls), acid_consumed (mol, since the start),
//                    metal_removed (kg, by the reaction), geometry_removed (kg the surfaces'
//                    motion took off the grids: solid_mass + dissolved_mass + geometry_removed
//                    is the initial mass), mass_debt (kg reacted, not yet taken off the grids:
//                    metal_removed - geometry_removed), heat (J released), dissolved_mass (kg,
//                    pieces too small to keep), dissolved_acid (mol that went with them),
//                    acid_deposited (mol landed from balls and pours, since the start),
//                    acid_from_baths (mol, net, baths added to the film), acid_poured (mol
//                    delivered by pours), acid_fired (mol on the balls fired), acid_missed
//                    (mol on balls that hit nothing), acid_spilled (mol of balls and pours
//                    that landed on no film); acid_fired + acid_poured = acid_in_flight +
//                    acid_deposited + acid_missed + acid_spilled. With a fluid, the sediment
//                    ledger (kg): eroded_mass (measured off erodible solids), suspended_mass (in
//                    the liquid now), deposited_mass (measured onto solids that accept
//                    deposits), outflow_mass (net, out through open faces, drains and emitters,
//                    with the transport's error in such a domain), sediment_initial:
//                    sediment_initial + eroded_mass = suspended_mass + deposited_mass + outflow_mass.
//                    With a fluid, the acid ledger across films and liquid (mol; WorldTotals):
//                    acid_in_liquid (in the fluid's acid field now), acid_liquid_initial (put in
//                    by baths as acid liquid when the fluid was built), acid_outflow (net, out
//                    through open and inflow faces), acid_discarded (in the liquid when it was
//                    rebuilt), acid_from_liquid (of acid_consumed, drawn from the liquid),
//                    acid_balls_dissolved and acid_films_dissolved (balls and film acid that
//                    went into the liquid: internal moves), acid_corrected (sum of the
//                    transport's |rescale|), acid_ledger_error: acid_fired + acid_poured +
//                    acid_from_baths + acid_liquid_initial - (acid_in_flight + acid_in_liquid +
//                    acid + acid_consumed + acid_outflow + acid_missed + acid_spilled +
//                    dissolved_acid + acid_discarded); acid_poured includes acid liquid from
//                    emitters, pours (rate x time) and the hose (concentration x volume flow x
//                    time)
//                    sediment_initial + eroded_mass = suspended_mass + deposited_mass + outflow_mass
//                    (+ sediment_corrected, the flux-form transport's float rounding, ~0, on the
//                    left)
//   triangles        surface triangles of all bodies
//   flags            substep_cap_hit, non_finite (any step of the frame), pieces_created,
//                    pieces_dissolved, projectile_hits (summed over the frame's steps)
//   fluid            only when the scene has a fluid: enabled, liquid_volume (m^3, the liquid
//                    level set's), liquid_volume_drift (relative to the volume when it was built),
//                    volume_ledger (m^3 since it was built, FluidPart::VolumeLedger: initial,
//                    added by emitters, the hose and inflow layers, drained, outflow (net through
//                    open and inflow faces), expected = initial + added - drained - outflow, drift
//                    = liquid_volume - expected (the surface's numerical part), corrected (what the
//                    volume ledger put back against that drift)),
//                    kinetic_energy (J), max_speed (m/s), substeps (summed over the frame's
//                    steps), substep_cap_hit, speed_limited_faces and speed_limited_energy (J;
//                    both summed: the faces fluid.speed_limit clamped; written only with a limit),
//                    pressure_iterations (summed), pressure_residual
//                    (worst relative max-norm residual), pressure_converged (every solve),
//                    max_divergence (m/s: max |div u| h after the last projection), particles
//   timings_ms       StepProfile stages summed over the frame's steps; with a fluid, also
//                    fluid (the whole stage) and its parts fluid_advect, fluid_forces,
//                    fluid_project, fluid_surface, fluid_scalars, fluid_solids, fluid_extrapolate

#include <cstdint>
#include <string>

#include "core/profile.h"
#include "world.h"

namespace corrode {

struct FrameRecord {
    int64_t frame = 0;
    int steps = 0;
    StepProfile profile;    // summed over the frame's steps
    bool substepCapHit = false;
    bool nonFinite = false;
    int piecesCreated = 0;
    int piecesDissolved = 0;
    int projectileHits = 0;

    // The fluid's, over the frame's steps (FluidStats of the last step, counters summed).
    FluidStats fluid;
    int fluidSteps = 0;

    // Adds one step's profile and flags (and the fluid's stats when it ran).
    void add(const StepProfile& p, const StepFlags& f);
    void add(const World& world);  // the profile, flags and fluid stats of the world's last step
};

// The frame's JSON object on one line (no trailing newline).
std::string frameStatsLine(const World& world, const FrameRecord& record);

// The "frame" value of a stats line, or -1 when the line is not a complete JSON object with one.
int64_t statsLineFrame(const std::string& line);

}  // namespace corrode
