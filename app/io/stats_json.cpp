#include "io/stats_json.h"

#include <nlohmann/json.hpp>

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <cstdlib>

namespace corrode {
namespace {

using ojson = nlohmann::ordered_json;

// A float as the shortest decimal that reads back to the same float (9 significant digits at
// most), so files stay readable; non-finite values become null (JSON has no NaN).
ojson num(float v) {
    if (!std::isfinite(v)) return nullptr;
    char buf[32];
    std::snprintf(buf, sizeof buf, "%.9g", double(v));
    for (int p = 6; p < 9; ++p) {  // shorter forms when they round-trip
        char s[32];
        std::snprintf(s, sizeof s, "%.*g", p, double(v));
        if (std::strtof(s, nullptr) == v) return ojson(std::strtod(s, nullptr));
    }
    return ojson(std::strtod(buf, nullptr));
}
ojson num(double v) {
    if (!std::isfinite(v)) return nullptr;
    return ojson(v);
}
ojson vec(const Vec3& v) { return ojson::array({num(v.x), num(v.y), num(v.z)}); }

}  // namespace

void FrameRecord::add(const StepProfile& p, const StepFlags& f) {
    ++steps;
    profile.total += p.total;
    profile.chemistry += p.chemistry;
    profile.advect += p.advect;
    profile.reinit += p.reinit;
    profile.mesh += p.mesh;
    profile.measures += p.measures;
    profile.pieces += p.pieces;
    profile.rigid += p.rigid;
    profile.fluid += p.fluid;
    profile.erosion += p.erosion;
    profile.bubbles += p.bubbles;
    substepCapHit |= f.substepCapHit;
    nonFinite |= f.nonFinite;
    piecesCreated += f.piecesCreated;
    piecesDissolved += f.piecesDissolved;
    projectileHits += f.projectileHits;
}

namespace {
// The fluid's stage timings: summed over a frame's steps, written as timings_ms.fluid_<name>.
struct FluidStage {
    const char* name;
    double FluidStats::*ms;
};
constexpr FluidStage kFluidStages[] = {
    {"fluid_advect", &FluidStats::advectMs},   {"fluid_forces", &FluidStats::forcesMs},
    {"fluid_project", &FluidStats::projectMs}, {"fluid_surface", &FluidStats::surfaceMs},
    {"fluid_scalars", &FluidStats::scalarsMs}, {"fluid_solids", &FluidStats::solidsMs},
    {"fluid_extrapolate", &FluidStats::extrapolateMs}, {nullptr, &FluidStats::totalMs}};
}  // namespace

void FrameRecord::add(const World& world) {
    add(world.profile(), world.flags());
    const FluidPart& f = world.fluid();
    if (!f.enabled) return;
    // The last step's state (volume, energy, ...), with the counters summed over the frame,
    // the worst residual, and the flags of any step.
    FluidStats next = f.stats;
    if (fluidSteps > 0) {
        next.substeps += fluid.substeps;
        next.pressureIterations += fluid.pressureIterations;
        next.pressureResidual = std::max(fluid.pressureResidual, next.pressureResidual);
        next.pressureConverged = fluid.pressureConverged && next.pressureConverged;
        next.substepCapHit = fluid.substepCapHit || next.substepCapHit;
        next.speedLimitedFaces += fluid.speedLimitedFaces;
        next.speedLimitedEnergy += fluid.speedLimitedEnergy;
        for (const FluidStage& st : kFluidStages) next.*st.ms += fluid.*st.ms;
    }
    fluid = next;
    ++fluidSteps;
}

std::string frameStatsLine(const World& world, const FrameRecord& r) {
    ojson j;
    j["frame"] = r.frame;
    j["time"] = num(world.time());
    j["steps"] = r.steps;
    ojson bodies = ojson::array();
    for (const Body& b : world.bodies()) {
        ojson o;
        o["id"] = b.id;
        o["name"] = b.name;
        o["dynamic"] = b.dynamic();
        o["sleeping"] = b.rigid.sleeping;
        o["volume"] = num(b.mass.volume);
        o["mass"] = num(b.mass.mass);
        o["com"] = vec(b.rigid.worldCom());
        o["velocity"] = vec(b.rigid.linearVelocity);
        o["angular_velocity"] = vec(b.rigid.angularVelocity);
        bodies.push_back(std::move(o));
    }
    j["bodies"] = std::move(bodies);
    const WorldTotals t = world.totals();
    ojson totals;
    totals["solid_volume"] = num(t.solidVolume);
    totals["solid_mass"] = num(t.solidMass);
    totals["acid"] = num(t.acid);
    totals["acid_in_flight"] = num(t.acidInFlight);
    totals["acid_consumed"] = num(t.acidConsumed);
    totals["metal_removed"] = num(t.metalRemoved);
    totals["geometry_removed"] = num(t.geometryRemoved);
    totals["mass_debt"] = num(t.massDebt);
    totals["heat"] = num(t.heat);
    totals["dissolved_mass"] = num(t.dissolvedMass);
    totals["dissolved_acid"] = num(t.dissolvedAcid);
    totals["acid_deposited"] = num(t.acidDeposited);
    totals["acid_from_baths"] = num(t.acidFromBaths);
    totals["acid_fired"] = num(t.acidFired);
    totals["acid_missed"] = num(t.acidMissed);
    totals["acid_poured"] = num(t.acidPoured);
    totals["acid_spilled"] = num(t.acidSpilled);
    if (world.fluid().present) {
        totals["eroded_mass"] = num(t.erodedMass);
        totals["suspended_mass"] = num(t.suspendedMass);
        totals["deposited_mass"] = num(t.depositedMass);
        totals["outflow_mass"] = num(t.outflowMass);
        totals["sediment_initial"] = num(t.sedimentInitial);
        totals["acid_in_liquid"] = num(t.acidInLiquid);
        totals["acid_liquid_initial"] = num(t.acidLiquidInitial);
        totals["acid_outflow"] = num(t.acidOutflow);
        totals["acid_discarded"] = num(t.acidDiscarded);
        totals["acid_from_liquid"] = num(t.acidFromLiquid);
        totals["acid_balls_dissolved"] = num(t.acidBallsDissolved);
        totals["acid_films_dissolved"] = num(t.acidFilmsDissolved);
        totals["acid_corrected"] = num(t.acidCorrected);
        totals["acid_ledger_error"] = num(t.acidLedgerError);
        totals["sediment_corrected"] = num(t.sedimentCorrected);
    }
    // The gas ledger (WorldTotals): gas_produced = gas_in_films + gas_in_bubbles + gas_popped +
    // gas_to_air + gas_dissolved (mol).
    totals["gas_produced"] = num(t.gasProduced);
    totals["gas_in_films"] = num(t.gasInFilms);
    totals["gas_in_bubbles"] = num(t.gasInBubbles);
    totals["gas_popped"] = num(t.gasPopped);
    totals["gas_to_air"] = num(t.gasToAir);
    totals["gas_dissolved"] = num(t.gasDissolved);
    totals["bubbles"] = t.bubbles;
    j["totals"] = std::move(totals);
    j["triangles"] = world.triangleCount();
    ojson flags;
    flags["substep_cap_hit"] = r.substepCapHit;
    flags["non_finite"] = r.nonFinite;
    flags["pieces_created"] = r.piecesCreated;
    flags["pieces_dissolved"] = r.piecesDissolved;
    flags["projectile_hits"] = r.projectileHits;
    j["flags"] = std::move(flags);
    {  // the rigid solver's last step (issue 29)
        const RigidStats& rs = world.rigidStats();
        ojson rigid;
        rigid["awake"] = rs.awakeBodies;
        rigid["asleep"] = rs.sleepingBodies;
        rigid["islands"] = rs.islands;
        rigid["pairs"] = rs.pairsOverlapping;
        rigid["pairs_reused"] = rs.pairsReused;
        rigid["contacts"] = rs.contacts;
        j["rigid"] = std::move(rigid);
    }
    const FluidPart& fp = world.fluid();
    if (fp.present) {
        ojson fl;
        const FluidStats& s = r.fluidSteps > 0 ? r.fluid : fp.stats;
        fl["enabled"] = fp.enabled;
        fl["liquid_volume"] = num(s.liquidVolume);
        fl["liquid_volume_drift"] = num(fp.initialVolume > 0.0 ? s.liquidVolume / fp.initialVolume - 1.0 : 0.0);
        ojson vl;
        vl["initial"] = num(fp.initialVolume);
        vl["added"] = num(fp.volume.added);
        vl["drained"] = num(fp.volume.drained);
        vl["outflow"] = num(fp.volume.outflow);
        vl["expected"] = num(fp.volumeExpected());
        vl["drift"] = num(fp.volumeDrift());
        vl["corrected"] = num(fp.volume.corrected);
        fl["volume_ledger"] = std::move(vl);
        fl["kinetic_energy"] = num(s.kineticEnergy);
        fl["max_speed"] = num(s.maxSpeed);
        fl["substeps"] = r.fluidSteps > 0 ? s.substeps : 0;
        fl["substep_cap_hit"] = r.fluidSteps > 0 && s.substepCapHit;
        if (fp.settings.speedLimit > 0.0f) {  // only with a limit: other scenes' lines are as they were
            fl["speed_limited_faces"] = r.fluidSteps > 0 ? s.speedLimitedFaces : 0;
            fl["speed_limited_energy"] = num(r.fluidSteps > 0 ? s.speedLimitedEnergy : 0.0);
        }
        fl["pressure_iterations"] = r.fluidSteps > 0 ? s.pressureIterations : 0;
        fl["pressure_residual"] = num(s.pressureResidual);
        fl["pressure_converged"] = s.pressureConverged;
        fl["max_divergence"] = num(s.maxDivergence);
        fl["particles"] = s.particles;
        j["fluid"] = std::move(fl);
    }
    ojson tm;
    const StepProfile& p = r.profile;
    tm["total"] = num(float(p.total));
    tm["chemistry"] = num(float(p.chemistry));
    tm["advect"] = num(float(p.advect));
    tm["reinit"] = num(float(p.reinit));
    tm["mesh"] = num(float(p.mesh));
    tm["measures"] = num(float(p.measures));
    tm["pieces"] = num(float(p.pieces));
    tm["rigid"] = num(float(p.rigid));
    if (fp.present) {
        tm["fluid"] = num(float(p.fluid));
        tm["erosion"] = num(float(p.erosion));
        tm["bubbles"] = num(float(p.bubbles));
        for (const FluidStage& st : kFluidStages)  // flat keys: the stats stay one level deep
            if (st.name) tm[st.name] = num(float(r.fluid.*st.ms));
    }
    j["timings_ms"] = std::move(tm);
    return j.dump();
}

int64_t statsLineFrame(const std::string& line) {
    const ojson j = ojson::parse(line, nullptr, false);
    if (j.is_discarded() || !j.is_object()) return -1;
    const auto f = j.find("frame");
    if (f == j.end() || !f->is_number_integer()) return -1;
    return f->get<int64_t>();
}

}  // namespace corrode
