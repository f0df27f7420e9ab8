// AirModel: the coupling between the grains and the air (docs/model.md §4–6) that the DEM step
// loop calls. It owns the wind profile U_x(ζ) with the grains' feedback (wind_profile.hpp),
// the bed height h (bed_surface.hpp), the per-grain vertical air velocity u_z
// (lagrangian_turbulence.hpp), and the momentum bookkeeping between air and grains.
// A scene without wind never constructs one.
//
// How the DEM loop calls it, per step n → n+1 (docs/model.md §1):
//   (1) half-kick and drift; (2) contacts, which set `airborne`;
//   (3) air.maybe_update_wind(time, particles, airborne);   // every Δt_w; first call initialises
//   (4)+(5) air.add_forces(particles, airborne, time_step); // u_z update, then drag + lift,
//                                                            // ADDED to particles.force
//   (6) second half-kick with the total force; (7) diagnostics (accessors below).
// The forces are evaluated with the velocities the contact forces see (V^{n+1/2}).
//
// `airborne[i]` (1/0, size N) must mean [§6]: the grain's bottom z_c − R is above the bed
// surface and it has no contact. Only non-fixed airborne grains get drag and lift; grains in
// the bed get nothing (§4: they see U ≈ 0), their u_z is reset to 0, and a grain draws a
// fresh u_z ~ N(0, σ_w²) on the step it becomes airborne. Non-airborne grains (fixed ones
// included) form the bed whose solid fraction gives h.
//
// Drag uses the overshoot-free effective force of drag.hpp (exact relaxation over Δt), so the
// impulse per step is F Δt; that same F_x enters τ_p and the momentum budget.
//
// τ_p(ζ) [§5] = (1/(L_x L_y)) Σ_{k: ζ_k > ζ} F_d,x,k, time-averaged over the Δt_w window
// (impulse-weighted: Σ F_x Δt / window duration), evaluated at the wind nodes and fed to the
// profile at the next update; the drag used in a window is that of the previous profile (a lag
// of Δt_w, §1).
//
// u*(t) (wind.schedule, wind_profile.hpp): at initialize() and at every wind update the
// model takes u* of that time for the window that follows: the profile's eq. (4), u_τ,0 and
// σ_w = 1.3 u*. Eq. (4) is quasi-steady, so the profile follows u* at the next update
// (within Δt_w); τ_p still relaxes over T_r. Without a schedule nothing changes.
//
// Cost: add_forces is one OpenMP-parallel pass over the grains (per airborne grain: three
// profile lookups, one drag law, one OU step) and a serial fixed-order pass that sums the
// per-grain drag into the τ_p bins, so results are identical for any thread count. No
// allocation once the grain count is stable.
//
// Thread-safety: none; one AirModel per run, driven by the thread that runs the step loop.
#pragma once

#include <cstdint>
#include <vector>

#include "solver/bed/bed_surface.hpp"
#include "solver/core/checkpoint.hpp"
#include "solver/dem/dem_system.hpp"
#include "solver/air/drag.hpp"
#include "solver/air/lagrangian_turbulence.hpp"
#include "solver/dem/particles.hpp"
#include "solver/air/wind_profile.hpp"

namespace saltus::solver {

struct AirModelOptions {
  double initial_bed_height = 0.0;  // h (m, absolute) until a bed is found
  int profile_nodes = 200;          // [§5]
  double minimum_top_height = 0.1;  // ζ_top ≥ this (m) [§5]
  // h relaxes toward the measurement over this time (s) [§5].
  double bed_height_averaging_time = 1e-2;
  bool measure_bed_height = true;  // false: h stays at initial_bed_height (synthetic tests)
  // τ_p relaxation time T_r (s) [§5, T_r = 1-5 ms]: the profile
  // follows the window's τ_p through τ ← τ + (1 - exp(-Δt_w/T_r))(τ_window - τ). 0 = off
  // (τ_p of the last window as it is). The lagged explicit coupling has a loop gain of about
  // N β ln(z/z0) / (κ u* ρ_f L_x L_y) (N airborne grains, β their drag per slip, drag.hpp),
  // above 1 for ~160 grains in the paper's 700<d> x 40<d> box, where the profile then
  // oscillates and diverges; relaxation divides the gain by about T_r/Δt_w. The momentum
  // budget counts the raw window impulses either way.
  double stress_relaxation_time = 0.0;
  int threads = 0;                 // OpenMP threads of the per-grain loop, 0 = OpenMP default
};

// x-momentum exchanged between air and grains since the start, per unit bed area (N s/m²).
struct MomentumBudget {
  // Σ over windows of τ_p(h) × duration (+ the drag of airborne grains below h + z0).
  double air_loss_per_area = 0.0;
  double grain_gain_per_area = 0.0;  // Σ over steps and grains of F_d,x Δt / (L_x L_y)
};

// What the air needs of a job's configuration (config/job_config.hpp's air_settings()).
struct AirSettings {
  WindConfig wind;
  double diameter_mean = 2.0e-4;  // <d> (m), sets z0 = <d>/30 [§5]
  double wind_interval = 1.0e-4;  // Δt_w (s), numerics.wind_interval
};

class AirModel {
 public:
  // `box_length`, `box_width` = L_x, L_y (m). z0 = settings.diameter_mean / 30 [§5].
  AirModel(const AirSettings& settings, double box_length, double box_width, std::uint64_t seed,
           AirModelOptions options = {});

  // Measures h and starts from the clear-air log law. Called by the first maybe_update_wind
  // if not called before.
  void initialize(double time, const Particles& particles,
                  const std::vector<std::uint8_t>& airborne);

  // Every Δt_w (numerics.wind_interval) since the last update: τ_p from the window's drag, h,
  // the grid top (2 × the highest airborne grain), U_x(ζ), u_τ,0. Returns true if it updated.
  bool maybe_update_wind(double time, const Particles& particles,
                         const std::vector<std::uint8_t>& airborne);

  // Updates u_z and adds drag + lift to particles.force of every non-fixed airborne grain.
  // time_step = 0 evaluates the forces without advancing u_z, the RNG counter or the budget.
  void add_forces(Particles& particles, const std::vector<std::uint8_t>& airborne,
                  double time_step);
  // The same, adding into `force` (size N) instead, e.g. DemSystem's external-force array.
  // `moving` (ascending indices), if given, holds every grain that can be airborne (the
  // active set's awake grains): the per-step passes then skip the sleeping bed. Results are
  // the same either way.
  void add_forces(const Particles& particles, const std::vector<std::uint8_t>& airborne,
                  double time_step, std::vector<Vec3>& force,
                  const std::vector<std::uint32_t>* moving = nullptr);

  // airborne[i] = 1 for a grain that is not fixed or asleep, has no contact, and whose bottom
  // z_c − R is above the current bed height h [§6]; resized to N.
  // With `moving` (as in add_forces), only those grains are classified; the others keep 0
  // (a grain falls asleep only after many steps in contact, so its entry is already 0).
  void classify_airborne(const Particles& particles,
                         const std::vector<std::uint16_t>& contact_count,
                         std::vector<std::uint8_t>& airborne,
                         const std::vector<std::uint32_t>* moving = nullptr) const;

  // Multirate (free_flight.hpp): the longest free-flight step of grain i the air allows (s),
  // a tenth of its drag response time and of the Lagrangian time scale at its height; 0 if
  // it is not airborne. add_forces skips grains in flight; their drag and lift over the
  // flight (steps[k] seconds, with the exact drag relaxation and OU step) are added into
  // force[k] when they land, and their impulse enters τ_p then.
  double free_flight_limit(const Particles& particles, std::size_t i) const;
  void add_free_flight_forces(const Particles& particles, const std::vector<std::uint32_t>& grains,
                              const std::vector<double>& steps, std::vector<Vec3>& force);

  bool initialized() const { return initialized_; }
  // u* of the current window (m/s): wind.shear_velocity, or the schedule's at the last update.
  double shear_velocity() const { return shear_velocity_; }
  double bed_height() const { return bed_height_; }  // h (m, absolute z)
  // u_τ,0 = sqrt(max(0, u*² − τ_p(h)/ρ_f)) [§5].
  double surface_shear_velocity() const { return surface_shear_velocity_; }
  // u_τ,0' = κ ζ dU_x/dζ at ζ = z0 [§5]; equals u_τ,0²/u* for the linear closure.
  double surface_shear_velocity_from_slope() const;
  const WindProfile& profile() const { return profile_; }
  // U_x at the wind nodes (m/s); their heights above the bed are profile().heights().
  const std::vector<double>& profile_velocity() const { return profile_.velocity(); }
  // U_x at the given heights above the bed (m/s) into `velocity` (resized). For the contract's
  // wind_profile observable use a fixed grid, e.g. profile().heights() copied once after the
  // first update into RunDescription::wind_z: the node grid itself grows with the highest grain.
  void sample_wind(const std::vector<double>& heights_above_bed,
                   std::vector<double>& velocity) const;
  // U_x at absolute height z (m/s).
  double wind_at(double z) const { return profile_.velocity_at(z - bed_height_); }
  // u_z per grain (m/s).
  const std::vector<double>& vertical_air_velocity() const { return vertical_velocity_; }
  const LagrangianTurbulence& turbulence() const { return turbulence_; }
  MomentumBudget momentum() const;
  std::int64_t wind_updates() const { return wind_updates_; }
  const AirProperties& air() const { return air_; }

  // Checkpoint: the state that a bit-for-bit resume needs, under keys "air/...".
  void save(SolverState& state) const;
  void load(const SolverState& state);

 private:
  void resize_for(const Particles& particles);
  Vec3 grain_force(const Particles& particles, std::size_t i, double time_step,
                   std::uint64_t counter, bool advance);
  void update_wind(double time, const Particles& particles,
                   const std::vector<std::uint8_t>& airborne);
  // u*, the profile's and σ_w's, for a scheduled wind.
  void set_shear_velocity(double shear_velocity);

  AirProperties air_;
  WindConfig wind_;
  double shear_velocity_;
  double wind_interval_;
  double area_;
  AirModelOptions options_;
  WindProfile profile_;
  BedSurface bed_surface_;
  LagrangianTurbulence turbulence_;
  bool turbulence_on_;

  bool initialized_ = false;
  double bed_height_;
  double surface_shear_velocity_;
  double window_start_ = 0.0;
  double window_duration_ = 0.0;
  std::int64_t wind_updates_ = 0;
  std::uint64_t step_counter_ = 0;

  // Per grain.
  std::vector<double> vertical_velocity_;  // u_z (m/s)
  std::vector<std::uint8_t> was_airborne_;
  std::vector<DragGrain> drag_grain_;
  std::vector<double> drag_x_;      // F_d,x of the last step (N)
  std::vector<std::int32_t> cell_;  // wind cell of the grain centre, kNoCell if no force

  // τ_p accumulation over the window: bin 0 = below z0, bin j+1 = cell j (N s).
  std::vector<double> impulse_bins_;
  std::vector<double> stress_scratch_;
  double grain_impulse_ = 0.0;       // Σ F_x Δt since the start (N s)
  double air_impulse_closed_ = 0.0;  // Σ of the bins over completed windows (N s)
};

// The AirModel as DemSystem's ExternalForces (dem_system.hpp): per step it classifies the
// airborne grains from the contact counts DemSystem passes (those of the previous step, a lag
// of one Δt), updates the wind when Δt_w has elapsed and adds drag + lift. DemSystem calls it
// after the pair forces with positions x^{n+1} and velocities V^{n+1/2}, i.e. at time
// dem.time() + Δt. Usage: AirExternalForces air_forces(air, dem);
// dem.set_external_forces(&air_forces);
class AirExternalForces final : public ExternalForces {
 public:
  AirExternalForces(AirModel& air, const DemSystem& dem) : air_(air), dem_(dem) {}
  void add(const Particles& particles, const std::vector<std::uint16_t>& contact_count,
           double time_step, std::vector<Vec3>& force) override {
    const bool first = !air_.initialized();
    const std::vector<std::uint32_t>* moving = first ? nullptr : dem_.moving_grains();
    air_.classify_airborne(particles, contact_count, airborne_, moving);
    air_.maybe_update_wind(dem_.time() + time_step, particles, airborne_);
    if (first) air_.classify_airborne(particles, contact_count, airborne_);  // with the measured h
    air_.add_forces(particles, airborne_, time_step, force, moving);
  }
  // The last classification (1 = airborne), e.g. for the airborne_count observable.
  const std::vector<std::uint8_t>& airborne() const { return airborne_; }

  bool supports_free_flight() const override { return true; }
  double free_flight_limit(const Particles& particles, std::size_t i) const override {
    return air_.free_flight_limit(particles, i);
  }
  void add_free_flight(const Particles& particles, const std::vector<std::uint32_t>& grains,
                       const std::vector<double>& steps, std::vector<Vec3>& force) override {
    air_.add_free_flight_forces(particles, grains, steps, force);
  }

 private:
  AirModel& air_;
  const DemSystem& dem_;
  std::vector<std::uint8_t> airborne_;
};

}  // namespace saltus::solver
