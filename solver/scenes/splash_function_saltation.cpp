#include "solver/scenes/splash_function_saltation.hpp"

#include <algorithm>
#include <chrono>
#include <cmath>
#include <limits>
#include <numbers>
#include <optional>
#include <random>
#include <set>

#include "solver/air/air_model.hpp"
#include "solver/dem/airborne_collisions.hpp"
#include "solver/core/errors.hpp"
#include "solver/splash/impact_statistics.hpp"
#include "solver/air/lagrangian_turbulence.hpp"
#include "solver/scenes/saltation_summary.hpp"
#include "solver/scenes/scene_setup.hpp"
#include "solver/dem/size_distribution.hpp"
#include "solver/splash/splash_function.hpp"
#include "solver/fits/statistics.hpp"
#include "solver/fits/thresholds.hpp"
#include "solver/core/uniform01.hpp"
#include "solver/air/wind_profile.hpp"

namespace saltus::solver {

namespace {

constexpr double kDegree = std::numbers::pi / 180.0;

// v_z of an outgoing grain of speed V (m/s) at angle α (deg, splash_function.hpp's geometry).
double vertical_speed(double speed, double angle_deg) { return speed * std::sin(angle_deg * kDegree); }
// A run whose airborne grains grow past this is stopped: far beyond any saturated state of
// the paper's box (about 10^3 grains at u* = 0.25 m/s), it means runaway transport.
constexpr std::size_t kMaxGrains = 2'000'000;
constexpr double kStressRelaxationTime = 5e-3;  // T_r (s), docs/model.md §5

// A horizontal unit vector (x, y).
struct Heading {
  double x = 1.0, y = 0.0;
};

// An outgoing grain not yet counted in impact_statistics: it counts once its flight lifts
// its bottom to h + <d>, as the DEM bed's tracker counts its grains (impact_statistics.hpp).
struct PendingOutcome {
  enum Kind : std::uint8_t { kNone, kRebound, kEjection };
  Kind kind = kNone;
  double impact_speed = 0.0, impact_angle_deg = 0.0, impact_time = 0.0;  // kRebound's impact
  double speed = 0.0, angle_deg = 0.0, streamwise = 0.0;  // at launch: V, elevation, V_x
};

// Cumulative bookkeeping of the grain list (counts and kg).
struct GrainBudget {
  std::int64_t impacts = 0, rebounds = 0, ejected = 0, deposited = 0, not_lifted = 0;
  std::int64_t collisions = 0;  // grain-grain, in the air
  double ejected_mass = 0.0, deposited_mass = 0.0;
};

class SplashFunctionRun {
 public:
  SplashFunctionRun(const JobConfig& c, RunContext& context)
      : c_(c),
        context_(context),
        splash_(c.splash_function.calibration
                    ? SplashFunction::from_calibration(*c.splash_function.calibration)
                    : SplashFunction::kok_renno_2009(c.material.diameter_mean, c.gravity)),
        area_(c.bed.length * c.bed.width),
        surface_(c.bed.height),
        min_liftoff_speed_(
            std::sqrt(2.0 * c.gravity * splash_.liftoff_height() * c.material.diameter_mean)),
        rng_(c.seed ^ 0x5f1a54ull),
        air_(air_settings(c), c.bed.length, c.bed.width, c.seed, air_options(c, context)) {
    if (c.splash_function.airborne_collisions)
      collider_.emplace(AirborneCollisionParameters{.restitution = c.material.restitution,
                                                    .friction = c.material.friction,
                                                    .length = c.bed.length,
                                                    .width = c.bed.width});
  }

  nlohmann::json run() {
    const double dt = splash_function_time_step(c_);
    const auto total = static_cast<std::int64_t>(std::ceil(c_.numerics.duration / dt));
    const auto output_every =
        std::max<std::int64_t>(1, std::llround(c_.numerics.output_interval / dt));

    // The trigger, as with the DEM bed: one impactor at x = 0 whose bottom starts d_i above
    // the surface (docs/model.md §10).
    const double theta = c_.impactor.angle_deg * kDegree;
    const std::size_t trigger =
        p_.add({0.0, 0.5 * c_.bed.width, surface_ + 1.5 * c_.impactor.diameter},
               0.5 * c_.impactor.diameter, c_.material.density);
    p_.velocity[trigger] = {c_.impactor.speed * std::cos(theta), 0.0,
                            -c_.impactor.speed * std::sin(theta)};
    initial_mass_ = p_.mass[trigger];
    airborne_.assign(1, 1);
    risen_.assign(1, 1);  // its bottom starts at h + d_i
    pending_.assign(1, PendingOutcome{});
    air_.initialize(0.0, p_, airborne_);
    air_.add_forces(p_, airborne_, 0.0);  // forces only: no draw, no budget

    const double d = c_.material.diameter_mean;
    std::vector<double> wind_z;
    const double z0 = d / 30.0;
    for (int k = 0; k < 60; ++k) wind_z.push_back(z0 * std::pow(0.1 / z0, k / 59.0));
    if (context_.sink) {
      // The grains at the start (the trigger); the list changes at every impact, so no frames.
      RunDescription desc = describe_run(c_, p_, {c_.bed.length, c_.bed.width, 0.1}, dt);
      desc.wind_z = wind_z;
      context_.sink->begin(desc);
    }

    SaltationSeries series;
    series.area = area_;
    std::vector<double> wall_at_output;
    std::vector<double> profile;
    const auto loop_start = std::chrono::steady_clock::now();
    double time = 0.0;
    double grain_steps = 0.0;
    std::size_t most_grains = 1;
    for (std::int64_t s = 1; s <= total; ++s) {
      grain_steps += static_cast<double>(live_);
      step(dt, time);
      time = static_cast<double>(s) * dt;
      most_grains = std::max(most_grains, live_);
      if (p_.size() > kMaxGrains)
        throw SimulationError(s, static_cast<std::int64_t>(p_.size()),
                              "more than " + std::to_string(kMaxGrains) +
                                  " airborne grains: runaway transport; lower wind.shear_velocity");
      if (s % output_every != 0 && s != total) continue;

      compact();
      impacts_.close_row(time);
      double momentum = 0.0, mass = 0.0, kinetic = 0.0;
      double momentum_saltating = 0.0, mass_saltating = 0.0;
      AirborneProfile heights;
      const double d = c_.material.diameter_mean;
      for (std::size_t i = 0; i < p_.size(); ++i) {
        momentum += p_.mass[i] * p_.velocity[i].x;
        mass += p_.mass[i];
        kinetic += 0.5 * p_.mass[i] * norm2(p_.velocity[i]);
        heights.add((p_.position[i].z - p_.radius[i] - surface_) / d, p_.mass[i],
                    p_.velocity[i].x);
        if (risen_[i]) {
          momentum_saltating += p_.mass[i] * p_.velocity[i].x;
          mass_saltating += p_.mass[i];
        }
      }
      series.profile.push_back(heights);
      series.time.push_back(time);
      series.flux.push_back(momentum / area_);  // Q = Σ m V_x / (L_x L_y): all grains airborne
      series.flux_air.push_back(momentum / area_);
      series.shear.push_back(air_.surface_shear_velocity());
      series.height.push_back(surface_);
      series.cloud_velocity.push_back(mass_saltating > 0.0 ? momentum_saltating / mass_saltating
                                                           : 0.0);
      series.airborne_velocity.push_back(mass > 0.0 ? momentum / mass : 0.0);
      series.airborne_mass.push_back(mass / area_);
      series.shear_velocity.push_back(air_.shear_velocity());
      wall_at_output.push_back(
          std::chrono::duration<double>(std::chrono::steady_clock::now() - loop_start).count());
      if (context_.sink) {
        const MomentumBudget m = air_.momentum();
        ObservableRow row;
        row.step = s;
        row.time = time;
        row.values = {{"kinetic_energy", kinetic},
                      {"airborne_count", static_cast<double>(p_.size())},
                      {"bonds_broken_tension", 0.0},  // no bonds in this bed model
                      {"bonds_broken_shear", 0.0},
                      {"mass_flux", series.flux.back()},
                      {"mass_flux_airborne", series.flux_air.back()},
                      {"surface_shear_velocity", series.shear.back()},
                      {"shear_velocity", series.shear_velocity.back()},
                      {"bed_height", surface_},
                      {"cloud_velocity", series.cloud_velocity.back()},
                      {"airborne_velocity", series.airborne_velocity.back()},
                      {"airborne_mass", series.airborne_mass.back()},
                      {"air_momentum_loss", m.air_loss_per_area},
                      {"grain_momentum_gain", m.grain_gain_per_area},
                      {"impact_count", static_cast<double>(budget_.impacts)},
                      {"ejected_count", static_cast<double>(budget_.ejected)},
                      {"deposited_count", static_cast<double>(budget_.deposited)}};
        air_.sample_wind(wind_z, profile);
        row.wind_profile = profile;
        context_.sink->observables(row);
        // A flush syncs the file; rows come every few ms of wall time here, so flush at most
        // once a wall second (a crash loses at most that).
        const auto now = std::chrono::steady_clock::now();
        if (now - last_flush_ > std::chrono::seconds(1) || s == total) {
          context_.sink->flush();
          last_flush_ = now;
        }
      }
      if (context_.on_progress)
        context_.on_progress({static_cast<double>(s) / static_cast<double>(total), time, s});
      if (context_.stop_requested && context_.stop_requested->load()) throw RunStopped();
    }
    const double loop_seconds =
        std::chrono::duration<double>(std::chrono::steady_clock::now() - loop_start).count();
    return summarize(series, wall_at_output, total, dt, time, loop_seconds, grain_steps,
                     most_grains);
  }

 private:
  static AirModelOptions air_options(const JobConfig& c, const RunContext& context) {
    AirModelOptions options;
    options.initial_bed_height = c.bed.height;
    options.measure_bed_height = false;  // the flat surface stays at h
    // Without relaxation the lagged air-grain coupling diverges once a few hundred grains
    // are airborne (air_model.hpp); T_r = 5 ms is docs/model.md §5's upper value, still
    // much shorter than a hop (~40 ms).
    options.stress_relaxation_time = kStressRelaxationTime;
    options.threads = context.threads;
    return options;
  }

  // One trajectory step from `time` (docs/model.md §1 with the air as the only force).
  void step(double dt, double time) {
    const Vec3 gravity{0.0, 0.0, -c_.gravity};
    const std::size_t n = p_.size();
    const double saltating = surface_ + c_.material.diameter_mean;
    for (std::size_t i = 0; i < n; ++i) {
      if (!airborne_[i]) continue;
      p_.velocity[i] += (0.5 * dt) * (p_.inv_mass[i] * p_.force[i] + gravity);
      p_.position[i] += dt * p_.velocity[i];
      if (!risen_[i] && p_.position[i].z - p_.radius[i] >= saltating) {
        risen_[i] = 1;
        count_risen(i, time + dt);
      }
    }
    if (collider_) collide(dt);
    // Impacts in grain order, one random stream: deterministic. New grains go to the end
    // and are not tested in this step (they start on the surface, moving up).
    // A grain strikes the bed where the DEM calibration's impactors first touched it:
    // contact_height above h, for its descent angle (0 for Kok & Renno).
    const double highest_contact = surface_ + splash_.max_contact_height();
    impact_time_ = time + dt;
    for (std::size_t i = 0; i < n; ++i) {
      if (!airborne_[i] || !(p_.velocity[i].z < 0.0)) continue;
      const double bottom = p_.position[i].z - p_.radius[i];
      if (bottom > highest_contact) continue;
      const double contact = surface_ + contact_height(i);
      if (bottom <= contact) impact(i, dt, contact);
    }
    for (std::size_t i = 0; i < p_.size(); ++i) {
      Vec3& x = p_.position[i];
      x.x -= c_.bed.length * std::floor(x.x / c_.bed.length);
      x.y -= c_.bed.width * std::floor(x.y / c_.bed.width);
    }
    std::fill(p_.force.begin(), p_.force.end(), Vec3{});
    air_.maybe_update_wind(time + dt, p_, airborne_);
    air_.add_forces(p_, airborne_, dt);
    for (std::size_t i = 0; i < p_.size(); ++i) {
      if (!airborne_[i]) continue;
      p_.velocity[i] += (0.5 * dt) * (p_.inv_mass[i] * p_.force[i] + gravity);
    }
  }

  // Grain-grain collisions of the drift. Each grain whose bottom is above h + <d> at the
  // contact counts one collision in the air, as the DEM bed's tracker counts them.
  void collide(double dt) {
    const double threshold = surface_ + c_.material.diameter_mean;
    for (const AirborneCollision& e : collider_->collide(p_, airborne_, dt)) {
      ++budget_.collisions;
      if (e.bottom_i >= threshold) impacts_.collision();
      if (e.bottom_j >= threshold) impacts_.collision();
    }
  }

  // The contact height above h for grain i's present descent angle (m).
  double contact_height(std::size_t i) const {
    const Vec3& v = p_.velocity[i];
    const double angle = std::atan2(-v.z, std::hypot(v.x, v.y)) / kDegree;
    return splash_.contact_height(angle, 2.0 * p_.radius[i]);
  }

  // Grain i strikes the bed at height `contact` (m); its rebound and ejecta leave from there.
  void impact(std::size_t i, double dt, double contact) {
    const Vec3 v = p_.velocity[i];
    const double radius = p_.radius[i];
    const double horizontal = std::hypot(v.x, v.y);
    // Back along the path to where the bottom crossed the contact height.
    const double back = std::clamp((contact + radius - p_.position[i].z) / -v.z, 0.0, dt);
    const Vec3 at{p_.position[i].x - back * v.x, p_.position[i].y - back * v.y, contact};
    const double direction = v.x >= 0.0 ? 1.0 : -1.0;
    // The impactor's horizontal direction, along which a recorded streamwise speed points.
    const Heading heading = horizontal > 0.0 ? Heading{v.x / horizontal, v.y / horizontal}
                                             : Heading{direction, 0.0};
    if (!std::isfinite(norm2(v)) || norm(v) > 1e3)
      throw SimulationError(0, static_cast<std::int64_t>(i),
                            "impact at " + std::to_string(norm(v)) + " m/s (z = " +
                                std::to_string(p_.position[i].z) + " m): unphysical velocity");
    SplashImpact hit;
    hit.speed = norm(v);
    hit.angle_deg = std::atan2(-v.z, horizontal) / kDegree;
    hit.diameter = 2.0 * radius;
    splash_.draw(hit, rng_, outcome_);

    ++budget_.impacts;
    // The statistics count as the DEM bed's tracker does (impact_statistics.hpp): an impact
    // only of a grain whose flight rose to h + <d>; its rebound, or an ejectum, once its own
    // flight lifts it that high (count_risen). A calibration with liftoff_height < 1 also
    // launches lower hops, which count only if the wind carries them up to h + <d>.
    const bool saltating = risen_[i] != 0;
    // A rebound that struck again before it rose to h + <d>: its impact was a deposit.
    if (pending_[i].kind == PendingOutcome::kRebound) count_deposit(pending_[i]);
    remove(i);
    // Elevation above the horizontal of an outgoing angle α in (0°, 180°).
    const auto elevation = [](double alpha) { return alpha <= 90.0 ? alpha : 180.0 - alpha; };
    // Each outgoing grain leaves from where the DEM bed's grain lost its last contact (its
    // row's liftoff height above h), or from the contact height in tables without it.
    const auto bottom_at = [&](const std::optional<double>& liftoff) {
      return liftoff ? surface_ + *liftoff : contact;
    };
    const double rebound_bottom = bottom_at(outcome_.rebound_liftoff_height);
    const bool rebounded =
        outcome_.rebounded &&
        launch(at, rebound_bottom, outcome_.rebound_liftoff_height.has_value(), radius,
               outcome_.rebound_speed, outcome_.rebound_angle_deg,
               outcome_.rebound_streamwise_speed, direction, heading);
    if (rebounded) {
      ++budget_.rebounds;
      // A low hop (not saltating) that rises to h + <d> counts as an ejection, as the DEM
      // tracker counts it.
      pending_.back() = {.kind = saltating ? PendingOutcome::kRebound : PendingOutcome::kEjection,
                         .impact_speed = hit.speed,
                         .impact_angle_deg = hit.angle_deg,
                         .impact_time = impact_time_,
                         .speed = outcome_.rebound_speed,
                         .angle_deg = elevation(outcome_.rebound_angle_deg),
                         .streamwise = p_.velocity.back().x};
    } else {
      ++budget_.deposited;
      budget_.deposited_mass += p_.mass[i];
      if (saltating) impacts_.impact({.speed = hit.speed, .angle_deg = hit.angle_deg});
    }
    for (const SplashEjectum& e : outcome_.ejecta) {
      const double bottom = bottom_at(e.liftoff_height);
      if (launch(at, bottom, e.liftoff_height.has_value(), 0.5 * e.diameter, e.speed, e.angle_deg,
                 e.streamwise_speed, direction, heading)) {
        ++budget_.ejected;
        budget_.ejected_mass += p_.mass.back();
        pending_.back() = {.kind = PendingOutcome::kEjection,
                           .speed = e.speed,
                           .angle_deg = elevation(e.angle_deg),
                           .streamwise = p_.velocity.back().x};
      } else {
        ++budget_.not_lifted;
      }
    }
  }

  // A grain leaving the bed at `at` (x, y) with its bottom at `bottom` (m), with speed V and
  // angle α; false (and nothing added) if it cannot lift its bottom to the height the
  // table's grains rose to: h + liftoff_height <d> from a recorded lift-off height
  // (`recorded`), else liftoff_height <d> above `bottom` (1 for Kok & Renno). Without a
  // recorded `streamwise` speed it moves in the x–z plane, V (cos α, 0, sin α) along the
  // impactor's direction; with one (a DEM table, α its elevation), the velocity along the
  // impactor's horizontal heading is that speed and the rest of V cos α is lateral, to
  // either side.
  bool launch(const Vec3& at, double bottom, bool recorded, double radius, double speed,
              double angle_deg, const std::optional<double>& streamwise, double direction,
              const Heading& heading) {
    const double vz = vertical_speed(speed, angle_deg);
    if (recorded) {
      const double rise = std::max(
          0.0, surface_ + splash_.liftoff_height() * c_.material.diameter_mean - bottom);
      if (!(vz > 0.0) || vz * vz < 2.0 * c_.gravity * rise) return false;
    } else if (!(vz >= min_liftoff_speed_)) {
      return false;
    }
    // With collisions in the air the grains' lateral positions matter, but the draws carry
    // no lateral position (and older tables no lateral speed either), so every grain of a
    // cloud would share its trigger's y. Each outgoing grain instead leaves
    // at a y drawn across the box: a laterally uniform cloud, as the DEM bed's is at
    // saturation, without the lateral clustering of one splash's ejecta.
    const double y = collider_ ? c_.bed.width * uniform01(rng_) : at.y;
    const std::size_t k = p_.add({at.x, y, bottom + radius}, radius, c_.material.density);
    if (streamwise) {
      const double horizontal = speed * std::cos(angle_deg * kDegree);
      const double lateral =
          std::sqrt(std::max(0.0, horizontal * horizontal - *streamwise * *streamwise));
      const double side = uniform01(rng_) < 0.5 ? -lateral : lateral;
      p_.velocity[k] = {heading.x * *streamwise - heading.y * side,
                        heading.y * *streamwise + heading.x * side, vz};
    } else {
      p_.velocity[k] = {direction * speed * std::cos(angle_deg * kDegree), 0.0, vz};
    }
    airborne_.push_back(1);
    risen_.push_back(0);
    pending_.push_back(PendingOutcome{});
    ++live_;
    return true;
  }

  // The slot stays until compact(); the air model sees it as "not airborne" (no force,
  // u_z reset) and its mass leaves the air now.
  void remove(std::size_t i) {
    airborne_[i] = 0;
    p_.set_fixed(i, true);
    p_.velocity[i] = {};
    --live_;
  }

  // Drops removed slots, keeping order; the air model's per-grain state (u_z, airborne
  // history) follows its grains through its own checkpoint form.
  void compact() {
    if (live_ == p_.size()) return;
    SolverState state;
    air_.save(state);
    auto& uz = state.reals.at("air/vertical_velocity");
    auto& was = state.integers.at("air/was_airborne");
    std::size_t next = 0;
    for (std::size_t i = 0; i < p_.size(); ++i) {
      if (!airborne_[i]) continue;
      if (next != i) {
        for_each_grain_array(p_, [&](auto& array) { array[next] = array[i]; });
        risen_[next] = risen_[i];
        pending_[next] = pending_[i];
        if (i < uz.size()) uz[next] = uz[i];
        if (i < was.size()) was[next] = was[i];
      }
      ++next;
    }
    for_each_grain_array(p_, [next](auto& array) { array.resize(next); });
    uz.resize(next, 0.0);
    was.resize(next, 0);
    airborne_.assign(next, 1);
    risen_.resize(next);
    pending_.resize(next);
    air_.load(state);
  }

  // Grain i's flight has just lifted its bottom to h + <d> (at `time`): its outcome counts.
  // A rebound that took longer than the DEM tracker waits (ImpactTracker::kPendingTimeout)
  // counts as that tracker counts it: its impact a deposit, its rise an ejection.
  void count_risen(std::size_t i, double time) {
    PendingOutcome& o = pending_[i];
    if (o.kind == PendingOutcome::kRebound &&
        time - o.impact_time <= ImpactTracker::kPendingTimeout) {
      impacts_.impact({.speed = o.impact_speed,
                       .angle_deg = o.impact_angle_deg,
                       .rebounded = true,
                       .rebound_speed = o.speed,
                       .rebound_angle_deg = o.angle_deg,
                       .rebound_streamwise = o.streamwise});
    } else if (o.kind != PendingOutcome::kNone) {
      if (o.kind == PendingOutcome::kRebound) count_deposit(o);
      impacts_.ejection(o.speed, o.angle_deg, o.streamwise);
    }
    o.kind = PendingOutcome::kNone;
  }

  // The impact of a rebound that did not rise to h + <d> in time: a deposit.
  void count_deposit(PendingOutcome& o) {
    impacts_.impact({.speed = o.impact_speed, .angle_deg = o.impact_angle_deg});
    o.kind = PendingOutcome::kNone;
  }

  double fragmentation_number_at(double cloud_velocity) const {
    // η_f is linear in the impact speed (eq. 5); the table gives η_f / V_i of the DEM bed.
    if (!(c_.material.cohesion > 0.0) || !c_.splash_function.calibration)
      return std::numeric_limits<double>::infinity();
    double sum = 0.0;
    std::size_t count = 0;
    for (const SplashImpactRecord& row : c_.splash_function.calibration->impacts) {
      if (!std::isfinite(row.fragmentation_number)) continue;
      sum += row.fragmentation_number / row.impact_speed;
      ++count;
    }
    return count > 0 ? sum / static_cast<double>(count) * cloud_velocity
                     : std::numeric_limits<double>::infinity();
  }

  nlohmann::json summarize(const SaltationSeries& series, const std::vector<double>& wall,
                           std::int64_t total, double dt, double time, double loop_seconds,
                           double grain_steps, std::size_t most_grains) const {
    const SaltationFitSummary fitted = saltation_fit_summary(series, c_);
    nlohmann::json s = common_summary(total, dt, static_cast<std::int64_t>(p_.size()),
                                      loop_seconds, fragmentation_number_at(fitted.cloud_velocity));
    s["particle_steps_per_second"] = loop_seconds > 0.0 ? grain_steps / loop_seconds : 0.0;
    s.update(fitted.keys);
    s["bed_model"] = "splash_function";
    s["impact_statistics"] = impact_statistics_summary(impacts_, series, fitted, area_);
    const bool calibrated = c_.splash_function.calibration != nullptr;
    std::set<int> beds;
    if (calibrated)
      for (const SplashImpactRecord& row : c_.splash_function.calibration->impacts)
        beds.insert(row.bed);
    const std::size_t table_impacts =
        calibrated ? c_.splash_function.calibration->impacts.size() : 0;
    const std::size_t per_point =
        splash_.points().empty() ? 0 : table_impacts / splash_.points().size();
    std::string note = calibrated ? "impacts resampled from the embedded DEM calibration table"
                                  : "no calibration given: Kok & Renno (2009) loose-bed fallback";
    // docs/model.md, "The splash-function bed": one table of 48 impacts a point over 8 beds
    // moves Q_s by about ±5 % and L_s by about ±13 % from one
    // calibration seed to the next; four pooled, or one default table, by a few per cent.
    if (calibrated && per_point < kPooledTableImpactsPerPoint)
      note += "; a table of " + std::to_string(per_point) + " impacts a point over " +
              std::to_string(beds.size()) +
              " beds: Q_s and L_s move by about 5 and 13 % between tables of 48 a point; "
              "use a default calibration (192 a point over 32 beds) or pool four tables of "
              "other seeds (saltus merge-calibrations, or splash_function.calibration_jobs)";
    s["splash_function"] = {
        {"source", calibrated ? "calibration" : "kok_renno_2009"},
        {"calibration_source", calibrated ? c_.splash_function.calibration->source : ""},
        {"calibration_impacts", table_impacts},
        {"calibration_points", splash_.points().size()},
        {"calibration_beds", beds.size()},
        {"note", note}};
    const MomentumBudget m = air_.momentum();
    s["momentum_budget"] = {{"air_loss_per_area", m.air_loss_per_area},
                            {"grain_gain_per_area", m.grain_gain_per_area}};
    double airborne_mass = 0.0;
    for (std::size_t i = 0; i < p_.size(); ++i)
      if (airborne_[i]) airborne_mass += p_.mass[i];
    s["grain_budget"] = {{"initial", 1},
                         {"impacts", budget_.impacts},
                         {"rebounds", budget_.rebounds},
                         {"deposited", budget_.deposited},
                         {"ejected", budget_.ejected},
                         {"not_lifted", budget_.not_lifted},
                         {"collisions", budget_.collisions},
                         {"airborne_final", live_},
                         {"airborne_most", most_grains}};
    s["mass_budget"] = {{"initial", initial_mass_},
                        {"ejected", budget_.ejected_mass},
                        {"deposited", budget_.deposited_mass},
                        {"airborne_final", airborne_mass},
                        {"bed_change_per_area",
                         (budget_.deposited_mass - budget_.ejected_mass) / area_}};
    s["simulated_time"] = time;
    s["bed"] = {{"height", surface_}, {"model", "flat surface at bed.height, unlimited reservoir"}};
    s["wall_seconds_to_saturation"] =
        fitted.saturated && fitted.saturated_from < wall.size()
            ? nlohmann::json(wall[fitted.saturated_from])
            : nlohmann::json(nullptr);
    s["simulated_time_to_saturation"] = fitted.saturated && fitted.saturated_from < wall.size()
                                            ? nlohmann::json(series.time[fitted.saturated_from])
                                            : nlohmann::json(nullptr);
    return s;
  }

  const JobConfig& c_;
  RunContext& context_;
  SplashFunction splash_;
  double area_;
  double surface_;            // h (m)
  double min_liftoff_speed_;  // sqrt(2 g liftoff_height <d>) (m/s)
  std::mt19937_64 rng_;
  AirModel air_;
  std::optional<AirborneCollider> collider_;  // splash_function.airborne_collisions
  Particles p_;
  std::vector<std::uint8_t> airborne_;  // 1 = in the air, 0 = removed slot until compact()
  std::vector<std::uint8_t> risen_;     // 1 = its bottom reached h + <d> in this flight
  std::vector<PendingOutcome> pending_;  // its launch, until it counts (count_risen)
  double impact_time_ = 0.0;             // the time of the impact being drawn (s)
  std::size_t live_ = 1;
  SplashOutcome outcome_;
  GrainBudget budget_;
  ImpactStatistics impacts_;
  double initial_mass_ = 0.0;
  std::chrono::steady_clock::time_point last_flush_{};
};

}  // namespace

double splash_function_time_step(const JobConfig& c) {
  if (c.numerics.time_step) return *c.numerics.time_step;
  const double window = c.numerics.wind_interval;
  double bound = 0.5 * window;
  const AirProperties air{c.wind.air_density, c.wind.air_viscosity};
  const double d_min = SizeDistribution(c.material.diameter_mean, c.material.diameter_std)
                           .min_diameter();
  // The largest slip a grain meets: at rest in the wind 0.1 m above the bed (§5).
  const double z0 = c.material.diameter_mean / 30.0;
  // The largest u* of the run (wind.schedule) bounds the slip and σ_w.
  const double shear = peak_shear_velocity(c.wind);
  const double slip = shear / kVonKarman * std::log(0.1 / z0) + 1.0;
  const double response =
      drag_response_time(drag_grain(d_min, air), sphere_mass(d_min, c.material.density), slip);
  bound = std::min(bound, response / 20.0);
  const double sigma = kVerticalTurbulenceRatio * shear;
  if (c.wind.turbulence && sigma > 0.0)
    bound = std::min(bound, kLagrangianTimeFactor * c.material.diameter_mean / sigma / 4.0);
  return window / std::ceil(window / bound);
}

namespace {

// The spread of one fitted quantity over the uncertainty runs that produced it.
nlohmann::json spread(const std::vector<double>& values, double job_value) {
  const MeanAndError m = mean_and_standard_error(values);
  const double sd = m.standard_error * std::sqrt(static_cast<double>(m.count));
  nlohmann::json j = {{"runs", values.size()}, {"values", values}};
  j["mean"] = values.empty() ? nlohmann::json(nullptr) : nlohmann::json(m.mean);
  j["standard_deviation"] = values.size() > 1 ? nlohmann::json(sd) : nlohmann::json(nullptr);
  j["relative_standard_deviation"] = values.size() > 1 && job_value != 0.0 && std::isfinite(job_value)
                                         ? nlohmann::json(sd / std::abs(job_value))
                                         : nlohmann::json(nullptr);
  return j;
}

double number_or_nan(const nlohmann::json& j, const char* key) {
  const auto it = j.find(key);
  return it != j.end() && it->is_number() ? it->get<double>() : std::nan("");
}

}  // namespace

nlohmann::json run_splash_function_saltation(const JobConfig& config, RunContext& context) {
  const int tables = config.splash_function.calibration ? config.splash_function.uncertainty_tables : 0;
  if (tables <= 0) return SplashFunctionRun(config, context).run();
  // Progress over the job's run and its replicates, each an equal share.
  const auto share = [&](int run) {
    return [&context, run, tables](const Progress& p) {
      if (context.on_progress)
        context.on_progress({(run + p.fraction) / (tables + 1), p.simulated_time, p.step});
    };
  };
  RunContext own = context;
  own.on_progress = share(0);
  nlohmann::json summary = SplashFunctionRun(config, own).run();

  // The same job on bootstrap replicates of its table, each with its own seed and no
  // output: their spread is what the result owes to the table's sample and to the run's
  // own randomness together (splash_function.uncertainty_tables).
  const auto started = std::chrono::steady_clock::now();
  std::vector<double> flux, length, threshold;
  int unconverged = 0;
  for (int b = 1; b <= tables; ++b) {
    JobConfig replicate = config;
    replicate.splash_function.uncertainty_tables = 0;
    replicate.seed = config.seed + static_cast<std::uint64_t>(b) * kUncertaintySeedStride;
    std::mt19937_64 rng(replicate.seed);
    replicate.splash_function.calibration = std::make_shared<const SplashCalibration>(
        bootstrap_calibration(*config.splash_function.calibration, rng));
    // No output and no checkpoints: a stop request ends the job here, and a resumed job
    // runs its replicates again after its own run.
    RunContext quiet;
    quiet.threads = context.threads;
    quiet.stop_requested = context.stop_requested;
    quiet.on_progress = share(b);
    const nlohmann::json s = SplashFunctionRun(replicate, quiet).run();
    const bool converged = s.contains("fit") && s["fit"].value("converged", false);
    const double q = number_or_nan(s, "saturated_mass_flux"), l = number_or_nan(s, "saturation_length");
    if (converged && std::isfinite(q) && std::isfinite(l)) {
      flux.push_back(q);
      length.push_back(l);
    } else {
      ++unconverged;
    }
    if (s.value("impact_threshold_valid", false)) threshold.push_back(number_or_nan(s, "impact_threshold"));
  }
  summary["calibration_uncertainty"] = {
      {"tables", tables},
      {"seed_stride", kUncertaintySeedStride},
      {"unconverged_fits", unconverged},
      {"saturated_mass_flux", spread(flux, number_or_nan(summary, "saturated_mass_flux"))},
      {"saturation_length", spread(length, number_or_nan(summary, "saturation_length"))},
      {"impact_threshold", spread(threshold, number_or_nan(summary, "impact_threshold"))},
      {"wall_seconds",
       std::chrono::duration<double>(std::chrono::steady_clock::now() - started).count()}};
  return summary;
}

}  // namespace saltus::solver
