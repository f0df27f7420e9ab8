#include "solver/scenes/saltation_scene.hpp"

#include <algorithm>
#include <chrono>
#include <cmath>
#include <numbers>
#include <optional>
#include <stdexcept>
#include <string>

#include <spdlog/spdlog.h>

#include "solver/air/air_model.hpp"
#include "solver/scenes/bed_scene.hpp"
#include "solver/core/checkpoint.hpp"
#include "solver/dem/dem_state.hpp"
#include "solver/core/errors.hpp"
#include "solver/splash/impact_statistics.hpp"
#include "solver/scenes/saltation_summary.hpp"
#include "solver/scenes/scene_setup.hpp"
#include "solver/splash/splash_function.hpp"
#include "solver/scenes/splash_function_saltation.hpp"
#include "solver/splash/splash_table_recorder.hpp"
#include "solver/fits/thresholds.hpp"
#include "solver/core/version.hpp"

namespace saltus::solver {

namespace {

// Checkpoints are taken only at the end of a step that rebuilt the neighbour list: the
// rebuild wraps positions and sets the reference positions that decide the next rebuild,
// neither of which DemSystem exposes, and after a rebuild both are the current positions.
// A resumed run rebuilds at those positions again and so continues bit for bit.
constexpr const char* kDemPrefix = "dem/";

// The Q(X) series that the final fit needs, column by column: f(name, column).
template <class Series, class F>
void for_each_column(Series& s, F f) {
  f("time", s.time);
  f("flux", s.flux);
  f("flux_air", s.flux_air);
  f("shear", s.shear);
  f("height", s.height);
  f("cloud_velocity", s.cloud_velocity);
  f("airborne_mass", s.airborne_mass);
}
// Columns that checkpoints written before them lack: a resumed run fills them with `from`'s
// values (a checkpoint without cloud_velocity resumes with airborne_velocity as V_p).
template <class Series, class F>
void for_each_later_column(Series& s, F f) {
  f("airborne_velocity", s.airborne_velocity, s.cloud_velocity);
}

void save_series(const SaltationSeries& series, SolverState& state) {
  const auto save = [&](const char* name, const std::vector<double>& column, auto&&...) {
    state.reals[std::string("series/") + name] = column;
  };
  for_each_column(series, save);
  for_each_later_column(series, save);
  save("shear_velocity", series.shear_velocity);
  // The profile rows, band by band (mass, then momentum, of each row).
  std::vector<double>& profile = state.reals["series/profile"];
  profile.clear();
  for (const AirborneProfile& row : series.profile) {
    profile.insert(profile.end(), row.mass.begin(), row.mass.end());
    profile.insert(profile.end(), row.momentum.begin(), row.momentum.end());
  }
}

void load_series(const SolverState& state, const WindConfig& wind, SaltationSeries& series) {
  const auto time = state.reals.find("series/time");
  for_each_column(series, [&](const char* name, std::vector<double>& column) {
    const auto it = state.reals.find(std::string("series/") + name);
    if (time == state.reals.end() || it == state.reals.end() ||
        it->second.size() != time->second.size())
      throw std::invalid_argument(std::string("saltation checkpoint: series/") + name +
                                  " is missing or of the wrong length");
    column = it->second;
  });
  for_each_later_column(series, [&](const char* name, std::vector<double>& column,
                                    const std::vector<double>& from) {
    const auto it = state.reals.find(std::string("series/") + name);
    column = it != state.reals.end() && it->second.size() == from.size() ? it->second : from;
  });
  // u*(t): a checkpoint written before the column had the config's u* at every row.
  const auto shear = state.reals.find("series/shear_velocity");
  if (shear != state.reals.end() && shear->second.size() == series.time.size()) {
    series.shear_velocity = shear->second;
  } else {
    series.shear_velocity.clear();
    for (double t : series.time) series.shear_velocity.push_back(shear_velocity_at(wind, t));
  }
  // A checkpoint without the profile (written before it existed) resumes without it.
  series.profile.clear();
  const auto profile = state.reals.find("series/profile");
  constexpr std::size_t kRow = 2 * AirborneProfile::kBands;
  if (profile == state.reals.end() || profile->second.size() != kRow * series.time.size()) return;
  for (std::size_t k = 0; k < series.time.size(); ++k) {
    AirborneProfile row;
    const double* at = profile->second.data() + k * kRow;
    std::copy(at, at + AirborneProfile::kBands, row.mass.begin());
    std::copy(at + AirborneProfile::kBands, at + kRow, row.momentum.begin());
    series.profile.push_back(row);
  }
}

// Puts the checkpointed DEM state into `dem`, the same bed and trigger rebuilt from the seed.
void resume_dem(DemSystem& dem, const SolverState& state) {
  DemSystem saved = restore_dem_state(state, dem.settings(), kDemPrefix);
  if (saved.particles().size() != dem.particles().size())
    throw std::invalid_argument(
        "saltation checkpoint holds " + std::to_string(saved.particles().size()) +
        " grains, the bed of this config " + std::to_string(dem.particles().size()));
  dem.particles() = saved.particles();
  dem.neighbors() = saved.neighbors();
  dem.wall_contacts() = saved.wall_contacts();
  dem.set_step_count(saved.step_count());
  // The rebuild the checkpointed step did, at the same positions (wrapping is a no-op on
  // wrapped positions), then a force evaluation for the per-grain contact counts that the
  // air model reads at the next step. Without external forces: the air is restored apart.
  dem.invalidate_neighbors();
  dem.refresh_forces();
  // The refresh evaluated the contacts with a zero step (velocities V^n, not the step's
  // prediction) and may have touched their history: put the saved state back.
  NeighborList& list = dem.neighbors();
  const NeighborList& from = saved.neighbors();
  if (list.first != from.first || list.second != from.second)
    throw std::invalid_argument(
        "saltation checkpoint: the neighbour list rebuilt from its positions differs from the "
        "saved one (not taken right after a rebuild)");
  list.state = from.state;
  list.pair_force = from.pair_force;
  dem.particles() = saved.particles();
  dem.wall_contacts() = saved.wall_contacts();
  // Active-set bookkeeping (the asleep flags travel with the grains).
  const auto still_it = state.integers.find(std::string(kDemPrefix) + "still_steps");
  const auto sleep_it = state.reals.find(std::string(kDemPrefix) + "sleep_force");
  if (still_it == state.integers.end() || sleep_it == state.reals.end()) {
    if (dem.active_set().enabled)
      throw std::invalid_argument("saltation checkpoint: no active-set state (saved without it)");
    return;
  }
  const auto& still = still_it->second;
  const auto& sleep = sleep_it->second;
  const auto window_it = state.reals.find(std::string(kDemPrefix) + "still_force");
  if (window_it == state.reals.end())
    throw std::invalid_argument("saltation checkpoint: no active-set still-window forces");
  const auto& window = window_it->second;
  if (still.size() != dem.still_steps().size() || sleep.size() != 3 * still.size() ||
      window.size() != sleep.size())
    throw std::invalid_argument("saltation checkpoint: active-set arrays of the wrong size");
  for (std::size_t i = 0; i < still.size(); ++i) {
    dem.still_steps()[i] = static_cast<std::int32_t>(still[i]);
    dem.sleep_forces()[i] = {sleep[3 * i], sleep[3 * i + 1], sleep[3 * i + 2]};
    dem.still_forces()[i] = {window[3 * i], window[3 * i + 1], window[3 * i + 2]};
  }
  dem.set_active_set(dem.active_set());  // recompute the active lists from the flags
}

void save_dem_checkpoint(const DemSystem& dem, SolverState& state) {
  save_dem_state(dem, state, kDemPrefix);
  DemSystem& d = const_cast<DemSystem&>(dem);  // the accessors below have no const overload
  auto& still = state.integers[std::string(kDemPrefix) + "still_steps"];
  still.assign(d.still_steps().begin(), d.still_steps().end());
  auto& sleep = state.reals[std::string(kDemPrefix) + "sleep_force"];
  sleep.clear();
  for (const Vec3& f : d.sleep_forces()) sleep.insert(sleep.end(), {f.x, f.y, f.z});
  auto& window = state.reals[std::string(kDemPrefix) + "still_force"];
  window.clear();
  for (const Vec3& f : d.still_forces()) window.insert(window.end(), {f.x, f.y, f.z});
}

}  // namespace

nlohmann::json run_saltation_scene(const JobConfig& c, RunContext& context) {
  if (c.bed_model == BedModel::kSplashFunction) return run_splash_function_saltation(c, context);
  const auto start = std::chrono::steady_clock::now();
  SettledBed bed = build_settled_bed(
      c, context.threads,
      [&](double f) {
        if (context.on_progress) context.on_progress({0.1 * f, 0.0, 0, true});
      },
      context.bed_cache);
  DemSystem& dem = *bed.system;
  const double area = c.bed.length * c.bed.width;
  const double d = c.material.diameter_mean;

  // The trigger: one grain of the impactor config striking the bed at x = 0, started clear
  // of the highest grain top (grains stand up to 2 <d> above the surface h, so a start at
  // a fixed height over h could overlap one).
  const double theta = c.impactor.angle_deg * std::numbers::pi / 180.0;
  double top = bed.height;
  for (std::size_t i = 0; i < dem.particles().size(); ++i)
    top = std::max(top, dem.particles().position[i].z + dem.particles().radius[i]);
  const std::size_t trigger = dem.add_particle(
      {0.0, 0.5 * c.bed.width, std::max(bed.height + 1.5 * c.impactor.diameter, top + c.impactor.diameter)},
      0.5 * c.impactor.diameter, c.material.density, 0);
  dem.particles().velocity[trigger] = {c.impactor.speed * std::cos(theta), 0.0,
                                       -c.impactor.speed * std::sin(theta)};
  dem.rebuild_neighbors();
  dem.refresh_forces();
  if (c.numerics.active_set) {  // the resting bed sleeps until transport reaches it
    ActiveSetSettings active;
    active.enabled = true;
    dem.set_active_set(active);
    dem.sleep_resting_grains();
  }
  if (c.numerics.multirate) dem.set_multirate(c.numerics.multirate_max_ratio);

  AirModelOptions options;
  options.initial_bed_height = bed.height;
  options.threads = context.threads;
  // tau_p relaxed over 5 ms as in the splash-function bed: the lagged explicit coupling has a
  // loop gain ~ N / (L_x L_y) (air_model.hpp) above 1 in small boxes, where the profile then
  // oscillates, grains outrun the wind and the run stops on the overlap guard at ~7 ms.
  options.stress_relaxation_time = 5e-3;
  AirModel air(air_settings(c), c.bed.length, c.bed.width, c.seed, options);
  AirExternalForces air_forces(air, dem);

  // Resume: the bed and trigger above are rebuilt from the seed (deterministic); the moving
  // state, the air and the recorded series come from the checkpoint.
  SaltationSeries series;
  series.area = area;
  std::int64_t first_step = 1;
  // Breaks are counted from the start of the wind: a freshly settled bed carries those of
  // its settling, a bed from the cache none. On resume: the checkpoint's count minus those
  // of the rebuilt bed.
  BondCounts bond_offset;
  bond_offset.broken_tension = -dem.bonds().broken_tension;
  bond_offset.broken_shear = -dem.bonds().broken_shear;
  // Solver counters (rebuilds, flights) since the start of the wind, across resumes.
  struct Counters {
    std::int64_t rebuilds = 0, reanchors = 0, flights = 0, saved = 0;
  } counter_offset{-dem.neighbor_rebuilds(), -dem.neighbor_reanchors(), -dem.flights(),
                   -dem.flight_steps_saved()};
  const auto counters = [&] {
    return Counters{dem.neighbor_rebuilds() + counter_offset.rebuilds,
                    dem.neighbor_reanchors() + counter_offset.reanchors,
                    dem.flights() + counter_offset.flights,
                    dem.flight_steps_saved() + counter_offset.saved};
  };
  if (context.resume && context.checkpoints) {
    if (auto state = context.checkpoints->load()) {
      if (state->header.value("scene", std::string()) != "saltation")
        throw std::invalid_argument("the checkpoint is not of a saltation run");
      resume_dem(dem, *state);
      air.load(*state);
      load_series(*state, c.wind, series);
      first_step = state->header.at("step").get<std::int64_t>() + 1;
      spdlog::info("saltation: resuming at step {} (t = {} s)", first_step - 1, dem.time());
      const BondCounts now = dem.bonds();
      bond_offset.broken_tension =
          state->header.at("bonds_broken_tension").get<std::int64_t>() - now.broken_tension;
      bond_offset.broken_shear =
          state->header.at("bonds_broken_shear").get<std::int64_t>() - now.broken_shear;
      const auto& h = state->header;
      counter_offset = {h.value("neighbor_rebuilds", std::int64_t{0}) - dem.neighbor_rebuilds(),
                        h.value("neighbor_reanchors", std::int64_t{0}) - dem.neighbor_reanchors(),
                        h.value("flights", std::int64_t{0}) - dem.flights(),
                        h.value("flight_steps_saved", std::int64_t{0}) - dem.flight_steps_saved()};
    }
  }
  const auto bonds_broken = [&] {
    BondCounts b = dem.bonds();
    b.broken_tension += bond_offset.broken_tension;
    b.broken_shear += bond_offset.broken_shear;
    return b;
  };
  dem.set_external_forces(&air_forces);

  // A fixed grid for the wind_profile observable: log-spaced from z0 to 0.1 m above the bed.
  std::vector<double> wind_z;
  const double z0 = d / 30.0;
  for (int k = 0; k < 60; ++k) wind_z.push_back(z0 * std::pow(0.1 / z0, k / 59.0));

  // What the bed does with the grains that strike it (impact_statistics.hpp), for the
  // comparison with the splash-function bed.
  ImpactTracker tracker;
  ImpactStatistics impacts;
  std::optional<SplashTableRecorder> splash_table;
  if (c.output.splash_table) {
    splash_table.emplace(c.bed.length, c.bed.width, d);
    tracker.set_recorder(&*splash_table);
  }
  if (context.resume && context.checkpoints && first_step > 1) {
    if (auto state = context.checkpoints->load()) {
      tracker.load(*state, "impacts/tracker/");
      impacts.load(*state, "impacts/");
    }
  }

  const auto& p = dem.particles();
  if (context.sink) {
    RunDescription desc = describe_run(c, p, {c.bed.length, c.bed.width, 0.1}, dem.time_step());
    desc.wind_z = wind_z;
    context.sink->begin(desc);
  }

  const double dt = dem.time_step();
  const auto total = static_cast<std::int64_t>(std::ceil(c.numerics.duration / dt));
  const auto output_every =
      std::max<std::int64_t>(1, std::llround(c.numerics.output_interval / dt));
  const auto snapshot_every =
      std::max<std::int64_t>(1, std::llround(c.output.snapshot_interval / dt));
  const auto checkpoint_every =
      c.numerics.checkpoint_interval > 0.0
          ? std::max<std::int64_t>(1, std::llround(c.numerics.checkpoint_interval / dt))
          : std::int64_t{0};
  const auto save_checkpoint = [&](std::int64_t at) {
    if (context.sink) context.sink->flush();  // the file holds every row up to the checkpoint
    dem.land_all_flyers();  // none after a rebuild step; kept for safety
    const BondCounts b = bonds_broken();
    SolverState state;
    state.header = {{"scene", "saltation"},
                    {"step", at},
                    {"time", dem.time()},
                    {"total_steps", total},
                    {"bonds_broken_tension", b.broken_tension},
                    {"bonds_broken_shear", b.broken_shear},
                    {"config", to_json(c)}};
    const Counters k = counters();
    state.header["neighbor_rebuilds"] = k.rebuilds;
    state.header["neighbor_reanchors"] = k.reanchors;
    state.header["flights"] = k.flights;
    state.header["flight_steps_saved"] = k.saved;
    save_dem_checkpoint(dem, state);
    air.save(state);
    save_series(series, state);
    tracker.save(state, "impacts/tracker/");
    impacts.save(state, "impacts/");
    context.checkpoints->save(state);
  };
  // A checkpoint falls due every checkpoint_every steps or on a stop request (at an output
  // time) and is taken at the end of the next step that rebuilds the neighbour list; one
  // output interval without a rebuild forces one. Periodic checkpoints fall due whether or
  // not a store is given, so that the trajectory does not depend on it.
  bool checkpoint_due = false, stopping = false;
  std::int64_t due_since = 0;
  std::vector<double> profile;
  // One row of observables at step s (every output interval and at the end).
  const auto record = [&](std::int64_t s) {
    const auto& airborne = air_forces.airborne();
    double momentum = 0.0, momentum_air = 0.0, mass_air = 0.0;
    double momentum_saltating = 0.0, mass_saltating = 0.0;
    std::int64_t count_air = 0;
    AirborneProfile heights;
    const double h = air.bed_height(), d = c.material.diameter_mean;
    for (std::size_t i = 0; i < p.size(); ++i) {
      if (p.is_fixed(i)) continue;
      const double mv = p.mass[i] * p.velocity[i].x;
      momentum += mv;
      if (i < airborne.size() && airborne[i]) {
        momentum_air += mv;
        mass_air += p.mass[i];
        ++count_air;
        heights.add((p.position[i].z - p.radius[i] - h) / d, p.mass[i], p.velocity[i].x);
      }
      if (tracker.saltating(i)) {
        momentum_saltating += mv;
        mass_saltating += p.mass[i];
      }
    }
    series.profile.push_back(heights);
    const double t = dem.time();
    impacts.close_row(t);
    series.time.push_back(t);
    series.flux.push_back(momentum / area);  // Q = sum m V_x / (L_x L_y)
    series.flux_air.push_back(momentum_air / area);
    series.shear.push_back(air.surface_shear_velocity());
    series.height.push_back(air.bed_height());
    series.cloud_velocity.push_back(mass_saltating > 0 ? momentum_saltating / mass_saltating : 0.0);
    series.airborne_velocity.push_back(mass_air > 0 ? momentum_air / mass_air : 0.0);
    series.airborne_mass.push_back(mass_air / area);
    series.shear_velocity.push_back(air.shear_velocity());
    if (context.sink) {
      const BondCounts b = bonds_broken();
      const MomentumBudget m = air.momentum();
      ObservableRow row;
      row.step = s;
      row.time = t;
      row.values = {{"kinetic_energy", p.kinetic_energy()},
                    {"airborne_count", static_cast<double>(count_air)},
                    {"bonds_broken_tension", static_cast<double>(b.broken_tension)},
                    {"bonds_broken_shear", static_cast<double>(b.broken_shear)},
                    {"mass_flux", series.flux.back()},
                    {"mass_flux_airborne", series.flux_air.back()},
                    {"surface_shear_velocity", series.shear.back()},
                    {"shear_velocity", series.shear_velocity.back()},
                    {"bed_height", series.height.back()},
                    {"cloud_velocity", series.cloud_velocity.back()},
                    {"airborne_velocity", series.airborne_velocity.back()},
                    {"airborne_mass", series.airborne_mass.back()},
                    {"air_momentum_loss", m.air_loss_per_area},
                    {"grain_momentum_gain", m.grain_gain_per_area}};
      air.sample_wind(wind_z, profile);
      row.wind_profile = profile;
      context.sink->observables(row);
      context.sink->flush();
    }
    if (context.on_progress)
      context.on_progress({0.1 + 0.9 * static_cast<double>(s) / static_cast<double>(total), t, s});
  };
  // The initial state as frame 0 (a resumed run has it in its file already).
  if (context.sink && c.output.snapshots && first_step == 1)
    context.sink->frame(0, dem.time(), p, {});
  const auto loop_start = std::chrono::steady_clock::now();
  for (std::int64_t s = first_step; s <= total; ++s) {
    const std::int64_t rebuilds = dem.neighbor_rebuilds();
    if (checkpoint_due && s - due_since > output_every) dem.invalidate_neighbors();
    dem.step();
    tracker.observe(p, dem.contact_count(), dem.moving_grains(), air.bed_height(), d, c.gravity,
                    dem.time(), impacts);
    const bool rebuilt = dem.neighbor_rebuilds() != rebuilds;
    if (checkpoint_every > 0 && s % checkpoint_every == 0 && !checkpoint_due) {
      checkpoint_due = true;
      due_since = s;
    }
    // Frames every snapshot interval and at the last step (the final state); the initial
    // state is written before the loop.
    const bool frame =
        context.sink && c.output.snapshots && (s % snapshot_every == 0 || s == total);
    const bool row = s % output_every == 0 || s == total;
    if (frame || row) dem.land_all_flyers();  // multirate: everyone at the same time
    if (frame) context.sink->frame(s, dem.time(), p, {});
    if (row) record(s);
    if (!stopping && context.stop_requested && context.stop_requested->load() &&
        (s % output_every == 0)) {
      stopping = true;
      if (!checkpoint_due) due_since = s;
      checkpoint_due = true;
    }
    if (checkpoint_due && rebuilt && s < total) {
      if (context.checkpoints) save_checkpoint(s);
      checkpoint_due = false;
      if (stopping) throw RunStopped();
    }
  }
  const double loop_seconds =
      std::chrono::duration<double>(std::chrono::steady_clock::now() - loop_start).count();

  // Fits (eq. 6) and thresholds (§7), shared with the splash-function bed.
  const SaltationFitSummary fitted = saltation_fit_summary(series, c);
  const double eta = fragmentation_number(bed.mean_grain_mass, bed.mean_bond_stiffness,
                                          fitted.cloud_velocity, c.material.cohesion);

  const auto n = static_cast<std::int64_t>(p.size());
  nlohmann::json s = common_summary(total, dt, n, loop_seconds, eta);
  s.update(fitted.keys);
  s["bed_model"] = "dem";
  s["impact_statistics"] = impact_statistics_summary(impacts, series, fitted, area);
  if (splash_table) {
    const double eta_per_speed = fragmentation_number(bed.mean_grain_mass, bed.mean_bond_stiffness,
                                                      1.0, c.material.cohesion);
    // The whole run: the onset's fast impacts are the table's only fast ones.
    const SplashCalibration table = splash_table->table(
        0.0, eta_per_speed, c.gravity,
        "saltus " + saltus_version() + " saltation (DEM bed) seed " + std::to_string(c.seed));
    s["splash_table"] = {{"calibration", splash_calibration_to_json(table)},
                         {"impacts", table.impacts.size()},
                         {"ejecta_unattributed", splash_table->unattributed(0.0)}};
  }
  const Counters k = counters();
  s["neighbor_list"] = {{"rebuilds", k.rebuilds}, {"reanchored_grains", k.reanchors}};
  s["multirate"] = {{"enabled", c.numerics.multirate},
                    {"flights", k.flights},
                    {"flight_steps_saved", k.saved}};
  const MomentumBudget m = air.momentum();
  s["momentum_budget"] = {{"air_loss_per_area", m.air_loss_per_area},
                          {"grain_gain_per_area", m.grain_gain_per_area}};
  s["simulated_time"] = dem.time();
  s["bed"] = {{"porosity", bed.porosity}, {"height", bed.height}, {"bonds", bed.bonds}};
  s["wall_seconds_bed"] = std::chrono::duration<double>(loop_start - start).count();
  add_bed_cache_summary(s, bed);
  return s;
}

}  // namespace saltus::solver
