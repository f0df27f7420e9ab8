#include "solver/air/air_model.hpp"

#include <algorithm>
#include <cassert>
#include <cmath>
#include <limits>
#include <string>

#include <omp.h>

#include "solver/air/lift.hpp"

namespace saltus::solver {
namespace {

constexpr std::int32_t kNoCell = std::numeric_limits<std::int32_t>::min();
// Below this many grains the per-step loop runs serially (thread start-up costs more).
constexpr std::int64_t kParallelGrainThreshold = 4096;

WindProfileParams profile_params(const AirSettings& config, const AirModelOptions& options) {
  WindProfileParams p;
  p.shear_velocity = shear_velocity_at(config.wind, 0.0);
  p.air_density = config.wind.air_density;
  p.roughness_length = config.diameter_mean / 30.0;  // z0 = <d>/30 [§5]
  p.closure = config.wind.closure;
  p.nodes = options.profile_nodes;
  p.top_height = options.minimum_top_height;
  return p;
}

}  // namespace

AirModel::AirModel(const AirSettings& config, double box_length, double box_width, std::uint64_t seed,
                   AirModelOptions options)
    : air_{config.wind.air_density, config.wind.air_viscosity},
      wind_(config.wind),
      shear_velocity_(shear_velocity_at(config.wind, 0.0)),
      wind_interval_(config.wind_interval),
      area_(box_length * box_width),
      options_(options),
      profile_(profile_params(config, options)),
      bed_surface_(config.diameter_mean, box_length * box_width),
      turbulence_(shear_velocity_, config.diameter_mean / 30.0, seed),
      turbulence_on_(config.wind.turbulence && shear_velocity_ > 0.0),
      bed_height_(options.initial_bed_height),
      surface_shear_velocity_(shear_velocity_) {
  assert(area_ > 0.0 && wind_interval_ > 0.0);
  impulse_bins_.assign(static_cast<std::size_t>(profile_.node_count()) + 1, 0.0);
}

void AirModel::resize_for(const Particles& particles) {
  const std::size_t n = particles.size();
  if (drag_grain_.size() == n) return;
  vertical_velocity_.resize(n, 0.0);
  was_airborne_.resize(n, 0);
  drag_x_.resize(n, 0.0);
  cell_.resize(n, kNoCell);
  drag_grain_.resize(n);
  for (std::size_t i = 0; i < n; ++i) drag_grain_[i] = drag_grain(2.0 * particles.radius[i], air_);
}

void AirModel::set_shear_velocity(double shear_velocity) {
  if (shear_velocity == shear_velocity_) return;
  shear_velocity_ = shear_velocity;
  profile_.set_shear_velocity(shear_velocity);
  // σ_w = 1.3 u* [§6]; still air (u* = 0) has no turbulence, and T_L ∝ 1/σ_w would diverge.
  turbulence_on_ = wind_.turbulence && shear_velocity > 0.0;
  if (turbulence_on_) turbulence_.set_shear_velocity(shear_velocity);
}

void AirModel::initialize(double time, const Particles& particles,
                          const std::vector<std::uint8_t>& airborne) {
  resize_for(particles);
  if (!wind_.schedule.empty()) set_shear_velocity(shear_velocity_at(wind_, time));
  if (options_.measure_bed_height) {
    const BedSurfaceMeasurement m = bed_surface_.measure(particles, airborne);
    if (m.found) bed_height_ = m.height;
  }
  double highest = 0.0;
  for (std::size_t i = 0; i < particles.size(); ++i) {
    if (airborne[i] && !particles.is_fixed(i))
      highest = std::max(highest, particles.position[i].z + particles.radius[i] - bed_height_);
  }
  profile_.reset_to_log_law();
  profile_.extend_top(std::max(options_.minimum_top_height, 2.0 * highest));
  impulse_bins_.assign(static_cast<std::size_t>(profile_.node_count()) + 1, 0.0);
  surface_shear_velocity_ = shear_velocity_;
  window_start_ = time;
  window_duration_ = 0.0;
  initialized_ = true;
}

bool AirModel::maybe_update_wind(double time, const Particles& particles,
                                 const std::vector<std::uint8_t>& airborne) {
  if (!initialized_) {
    initialize(time, particles, airborne);
    return true;
  }
  // The relative tolerance keeps an update from slipping by one step through round-off in time.
  if (time - window_start_ < wind_interval_ * (1.0 - 1e-9)) return false;
  update_wind(time, particles, airborne);
  return true;
}

void AirModel::update_wind(double time, const Particles& particles,
                           const std::vector<std::uint8_t>& airborne) {
  // u* of the window that starts now (wind.schedule), for eq. (4), u_τ,0 and σ_w.
  if (!wind_.schedule.empty()) set_shear_velocity(shear_velocity_at(wind_, time));
  const int nodes = profile_.node_count();
  // τ_p at the nodes from the window: node j sees every grain above it [§5].
  if (window_duration_ > 0.0) {
    stress_scratch_.assign(static_cast<std::size_t>(nodes), 0.0);
    double running = 0.0;
    for (int j = nodes - 1; j >= 0; --j) {
      running += impulse_bins_[static_cast<std::size_t>(j) + 1];
      stress_scratch_[static_cast<std::size_t>(j)] = running / (window_duration_ * area_);
    }
    if (options_.stress_relaxation_time > 0.0) {
      const double weight = -std::expm1(-window_duration_ / options_.stress_relaxation_time);
      const std::vector<double>& previous = profile_.particle_stress();
      for (std::size_t j = 0; j < stress_scratch_.size(); ++j)
        stress_scratch_[j] = previous[j] + weight * (stress_scratch_[j] - previous[j]);
    }
    air_impulse_closed_ += running + impulse_bins_[0];
    std::fill(impulse_bins_.begin(), impulse_bins_.end(), 0.0);
  } else {
    stress_scratch_ = profile_.particle_stress();
  }
  window_duration_ = 0.0;

  // h, relaxed toward the measurement over bed_height_averaging_time [§5].
  if (options_.measure_bed_height) {
    const BedSurfaceMeasurement m = bed_surface_.measure(particles, airborne);
    if (m.found) {
      const double weight =
          -std::expm1(-(time - window_start_) / options_.bed_height_averaging_time);
      bed_height_ += weight * (m.height - bed_height_);
    }
  }

  double highest = 0.0;
  for (std::size_t i = 0; i < particles.size(); ++i) {
    if (airborne[i] && !particles.is_fixed(i))
      highest = std::max(highest, particles.position[i].z + particles.radius[i] - bed_height_);
  }
  profile_.solve(stress_scratch_);
  if (2.0 * highest > profile_.top_height()) profile_.extend_top(2.0 * highest);  // [§5]

  // u_τ,0 = sqrt(max(0, u*² − τ_p(h)/ρ_f)) [§5], τ_p(h) taken at the lowest node ζ = z0.
  const double tau_surface = profile_.particle_stress().front();
  surface_shear_velocity_ =
      std::sqrt(std::max(0.0, shear_velocity_ * shear_velocity_ - tau_surface / air_.density));
  window_start_ = time;
  ++wind_updates_;
}

// Drag + lift on airborne grain i over `time_step` [§4, §6]; updates its u_z (when
// advancing), drag_x_ and cell_.
Vec3 AirModel::grain_force(const Particles& particles, std::size_t i, double time_step,
                           std::uint64_t counter, bool advance) {
  const Vec3 v = particles.velocity[i];
  const double radius = particles.radius[i];
  const double height = particles.position[i].z - bed_height_;  // ζ of the centre
  const WindProfile::Lookup centre = profile_.lookup(height);

  double uz = 0.0;
  if (!advance) {
    uz = was_airborne_[i] ? vertical_velocity_[i] : 0.0;
  } else if (turbulence_on_) {
    if (!was_airborne_[i]) {
      uz = turbulence_.draw(i, counter);  // fresh u_z ~ N(0, σ_w²) on lift-off [§6]
    } else {
      uz = vertical_velocity_[i];
      const double slip = norm(Vec3{centre.velocity, 0.0, uz} - v);
      const double time_scale =
          turbulence_.particle_time(turbulence_.lagrangian_time(height, radius), slip);
      uz = turbulence_.step(uz, time_scale, time_step, i, counter);
    }
  }
  if (advance) {
    vertical_velocity_[i] = uz;
    was_airborne_[i] = 1;
  }

  const DragGrain& grain = drag_grain_[i];
  const Vec3 air_velocity{centre.velocity, 0.0, uz};
  const StepDrag step_drag = drag_over_step(grain, particles.mass[i], air_velocity, v, time_step);
  const Vec3& drag = step_drag.force;
  const double lift =
      lift_force(grain, step_drag.slip_speed, step_drag.drag_per_slip,
                 profile_.velocity_at(height + radius), profile_.velocity_at(height - radius),
                 v.x);  // [§4]
  drag_x_[i] = drag.x;
  cell_[i] = centre.cell;
  return {drag.x, drag.y, drag.z + lift};
}

double AirModel::free_flight_limit(const Particles& particles, std::size_t i) const {
  if (!initialized_ || i >= drag_grain_.size()) return 0.0;
  const double height = particles.position[i].z - bed_height_;
  if (height - particles.radius[i] <= 0.0) return 0.0;  // not airborne: no flight
  const Vec3 air{profile_.velocity_at(height), 0.0, vertical_velocity_[i]};
  double limit = 0.1 * drag_response_time(drag_grain_[i], particles.mass[i],
                                          norm(air - particles.velocity[i]));
  if (turbulence_on_)
    limit = std::min(limit, 0.1 * turbulence_.lagrangian_time(height, particles.radius[i]));
  return limit;
}

void AirModel::add_free_flight_forces(const Particles& particles,
                                      const std::vector<std::uint32_t>& grains,
                                      const std::vector<double>& steps, std::vector<Vec3>& force) {
  assert(initialized_ && grains.size() == steps.size() && force.size() == grains.size());
  resize_for(particles);
  // Draws keyed apart from the per-step ones: a grain lands at most once per step.
  const std::uint64_t counter = step_counter_ | (1ull << 63);
  for (std::size_t k = 0; k < grains.size(); ++k) {
    const std::size_t i = grains[k];
    const bool airborne = !particles.is_fixed(i) &&
                          particles.position[i].z - particles.radius[i] > bed_height_;
    if (!airborne) {
      vertical_velocity_[i] = 0.0;
      was_airborne_[i] = 0;
      drag_x_[i] = 0.0;
      cell_[i] = kNoCell;
      continue;
    }
    force[k] += grain_force(particles, i, steps[k], counter, true);
    // Its drag over the whole flight enters τ_p and the momentum budget now.
    const double dp = drag_x_[i] * steps[k];
    impulse_bins_[static_cast<std::size_t>(cell_[i] + 1)] += dp;
    grain_impulse_ += dp;
  }
}

void AirModel::classify_airborne(const Particles& particles,
                                 const std::vector<std::uint16_t>& contact_count,
                                 std::vector<std::uint8_t>& airborne,
                                 const std::vector<std::uint32_t>* moving) const {
  const std::size_t n = particles.size();
  if (moving && airborne.size() != n) moving = nullptr;  // first call: classify everyone
  airborne.resize(n);
  const double h = bed_height_;
  const std::size_t count = moving ? moving->size() : n;
  for (std::size_t k = 0; k < count; ++k) {
    const std::size_t i = moving ? (*moving)[k] : k;
    const bool free = (particles.flags[i] & (kFixed | kAsleep)) == 0;  // flyers are airborne
    const bool touching = i < contact_count.size() && contact_count[i] > 0;
    airborne[i] = free && !touching && particles.position[i].z - particles.radius[i] > h ? 1 : 0;
  }
}

void AirModel::add_forces(Particles& particles, const std::vector<std::uint8_t>& airborne,
                          double time_step) {
  add_forces(particles, airborne, time_step, particles.force);
}

void AirModel::add_forces(const Particles& particles, const std::vector<std::uint8_t>& airborne,
                          double time_step, std::vector<Vec3>& force,
                          const std::vector<std::uint32_t>* moving) {
  assert(initialized_ && airborne.size() == particles.size() && force.size() == particles.size());
  resize_for(particles);
  // Δt = 0 (DemSystem::refresh_forces after a resume or a placement) evaluates forces only:
  // no random draw, no change to u_z or to the budget, so a resumed run stays bit-for-bit.
  const bool advance = time_step > 0.0;
  if (advance) ++step_counter_;
  const std::uint64_t counter = step_counter_;
  const auto n = static_cast<std::int64_t>(moving ? moving->size() : particles.size());
  const std::uint32_t* subset = moving ? moving->data() : nullptr;
  const int threads = options_.threads > 0 ? options_.threads : omp_get_max_threads();
#pragma omp parallel for schedule(static) if (n >= kParallelGrainThreshold) num_threads(threads)
  for (std::int64_t k = 0; k < n; ++k) {
    const auto i = subset ? static_cast<std::size_t>(subset[k]) : static_cast<std::size_t>(k);
    if (particles.flags[i] & kFlying) continue;  // in a free-flight step: add_free_flight_forces
    if (!airborne[i] || particles.is_fixed(i)) {
      if (was_airborne_[i]) {  // landed: in the bed u_z = 0 [§6]; untouched otherwise (cheap)
        vertical_velocity_[i] = 0.0;
        was_airborne_[i] = 0;
        drag_x_[i] = 0.0;
        cell_[i] = kNoCell;
      }
      continue;
    }
    force[i] += grain_force(particles, i, time_step, counter, advance);
  }

  // Fixed-order reduction into the τ_p bins: independent of the thread count.
  double impulse = 0.0;
  for (std::int64_t k = 0; k < n; ++k) {
    const auto i = subset ? static_cast<std::size_t>(subset[k]) : static_cast<std::size_t>(k);
    if (!airborne[i] || cell_[i] == kNoCell || (particles.flags[i] & kFlying)) continue;
    const double dp = drag_x_[i] * time_step;
    impulse_bins_[static_cast<std::size_t>(cell_[i] + 1)] += dp;
    impulse += dp;
  }
  grain_impulse_ += impulse;
  window_duration_ += time_step;
}

void AirModel::sample_wind(const std::vector<double>& heights_above_bed,
                           std::vector<double>& velocity) const {
  velocity.resize(heights_above_bed.size());
  for (std::size_t k = 0; k < heights_above_bed.size(); ++k)
    velocity[k] = profile_.velocity_at(heights_above_bed[k]);
}

double AirModel::surface_shear_velocity_from_slope() const {
  return kVonKarman * profile_.heights().front() * profile_.gradient_at_node(0);
}

MomentumBudget AirModel::momentum() const {
  double open = 0.0;
  for (double b : impulse_bins_) open += b;
  return {(air_impulse_closed_ + open) / area_, grain_impulse_ / area_};
}

void AirModel::save(SolverState& state) const {
  state.header["air"] = {
      {"initialized", initialized_},
      {"bed_height", bed_height_},
      {"surface_shear_velocity", surface_shear_velocity_},
      {"window_start", window_start_},
      {"window_duration", window_duration_},
      {"wind_updates", wind_updates_},
      {"step_counter", std::to_string(step_counter_)},
      {"top_height", profile_.top_height()},
      {"grain_impulse", grain_impulse_},
      {"air_impulse_closed", air_impulse_closed_},
      {"shear_velocity", shear_velocity_},
  };
  state.reals["air/vertical_velocity"] = vertical_velocity_;
  state.reals["air/impulse_bins"] = impulse_bins_;
  state.reals["air/particle_stress"] = profile_.particle_stress();
  state.integers["air/was_airborne"].assign(was_airborne_.begin(), was_airborne_.end());
}

void AirModel::load(const SolverState& state) {
  const auto& h = state.header.at("air");
  initialized_ = h.at("initialized").get<bool>();
  bed_height_ = h.at("bed_height").get<double>();
  surface_shear_velocity_ = h.at("surface_shear_velocity").get<double>();
  window_start_ = h.at("window_start").get<double>();
  window_duration_ = h.at("window_duration").get<double>();
  wind_updates_ = h.at("wind_updates").get<std::int64_t>();
  step_counter_ = std::stoull(h.at("step_counter").get<std::string>());
  grain_impulse_ = h.at("grain_impulse").get<double>();
  air_impulse_closed_ = h.at("air_impulse_closed").get<double>();
  // u* of the saved window (a scheduled wind); checkpoints without it had a constant u*.
  if (const auto it = h.find("shear_velocity"); it != h.end())
    set_shear_velocity(it->get<double>());
  WindProfileParams params = profile_.params();
  params.top_height = h.at("top_height").get<double>();
  profile_ = WindProfile(params);
  profile_.solve(state.reals.at("air/particle_stress"));
  impulse_bins_ = state.reals.at("air/impulse_bins");
  vertical_velocity_ = state.reals.at("air/vertical_velocity");
  const auto& flags = state.integers.at("air/was_airborne");
  was_airborne_.assign(flags.begin(), flags.end());
  const std::size_t n = vertical_velocity_.size();
  drag_grain_.clear();  // recomputed from the radii at the next add_forces
  drag_x_.assign(n, 0.0);
  cell_.assign(n, kNoCell);
}

}  // namespace saltus::solver
