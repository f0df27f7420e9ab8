// The wind schedule (wind.schedule, docs/model.md "The wind schedule"): u*(t) piecewise-linear
// through knots. At a step change of u*, the profile, u_tau,0 and the momentum budget follow
// eq. (4) of the paper, which is quasi-steady: the profile of the new u* at the next wind
// update. The summary fits eq. (6) over the constant part only and reports the lowest u*
// that sustains transport on a ramp down.
#include <cmath>
#include <limits>
#include <string>
#include <vector>

#include <gtest/gtest.h>
#include <nlohmann/json.hpp>

#include "solver/air/air_model.hpp"
#include "solver/config/job_config.hpp"
#include "solver/core/errors.hpp"
#include "solver/scenes/saltation_summary.hpp"
#include "solver/scenes/scene_runner.hpp"
#include "solver/scenes/scene_setup.hpp"

namespace saltus::solver {
namespace {

using nlohmann::json;

constexpr double kStepTime = 1.0e-3;  // s, where the schedules below jump

// u* = `before` until kStepTime, `after` 1 ns later: a step at the next wind update.
JobConfig stepped_wind(double before, double after, bool turbulence = true) {
  JobConfig c = default_job_config(Scene::kSaltation);
  c.wind.turbulence = turbulence;
  c.wind.schedule = {{kStepTime, before}, {kStepTime + 1e-9, after}};
  return c;
}

AirModelOptions fixed_bed() {
  AirModelOptions options;
  options.measure_bed_height = false;
  options.initial_bed_height = 0.0;
  return options;
}

// Grains at assorted heights up to 3 cm and speeds (deterministic), as in air_model_test.
Particles cloud(std::size_t n, double box) {
  Particles p;
  for (std::size_t i = 0; i < n; ++i) {
    const double f = static_cast<double>(i) / static_cast<double>(n);
    const std::size_t k = p.add({box * f, box * (1.0 - f), 2e-4 + 0.03 * std::fmod(7.3 * f, 1.0)},
                                60e-6 + 80e-6 * std::fmod(3.1 * f, 1.0), 910.0);
    p.velocity[k] = {4.0 * std::fmod(5.7 * f, 1.0) - 0.5, 0.2 * f,
                     1.5 - 3.0 * std::fmod(2.3 * f, 1.0)};
  }
  return p;
}

const FieldError* problem_at(const JobConfigParse& parse, const std::string& path) {
  for (const FieldError& e : parse.problems)
    if (e.path == path) return &e;
  return nullptr;
}

json saltation_with(const json& schedule) {
  return {{"scene", "saltation"},
          {"bed_model", "splash_function"},
          {"numerics", {{"duration", 1.0}}},
          {"wind", {{"schedule", schedule}}}};
}

TEST(WindSchedule, UStarIsPiecewiseLinearThroughTheKnotsAndConstantOutsideThem) {
  WindConfig wind;
  wind.shear_velocity = 0.3;
  EXPECT_EQ(shear_velocity_at(wind, 5.0), 0.3);  // no schedule: the constant u*
  EXPECT_TRUE(std::isinf(constant_shear_until(wind)));
  wind.schedule = {{1.0, 0.25}, {2.0, 0.25}, {4.0, 0.05}, {5.0, 0.15}};
  EXPECT_EQ(shear_velocity_at(wind, 0.0), 0.25);   // before the first knot
  EXPECT_EQ(shear_velocity_at(wind, 1.5), 0.25);
  EXPECT_DOUBLE_EQ(shear_velocity_at(wind, 3.0), 0.15);  // halfway down the ramp
  EXPECT_DOUBLE_EQ(shear_velocity_at(wind, 4.5), 0.10);
  EXPECT_EQ(shear_velocity_at(wind, 9.0), 0.15);   // after the last knot
  EXPECT_EQ(constant_shear_until(wind), 2.0);      // u* first changes after the knot at 2 s
  EXPECT_EQ(peak_shear_velocity(wind), 0.25);
}

TEST(WindSchedule, BadKnotsAreRefusedAtTheirPointersBeforeAnythingRuns) {
  // Times that do not increase: the later knot's time is at fault.
  const auto backwards = parse_job_config(saltation_with(
      json::array({{{"time", 0.5}, {"shear_velocity", 0.25}}, {{"time", 0.5}, {"shear_velocity", 0.1}}})));
  ASSERT_NE(problem_at(backwards, "/wind/schedule/1/time"), nullptr);
  EXPECT_NE(problem_at(backwards, "/wind/schedule/1/time")->message.find("strictly increase"),
            std::string::npos);
  EXPECT_FALSE(backwards.config);
  // The schema's bounds: negative time, u* beyond the shear_velocity range, a missing value,
  // an empty list (null is the constant wind), an unknown key in a knot.
  EXPECT_NE(problem_at(parse_job_config(saltation_with(json::array({{{"time", -1.0}, {"shear_velocity", 0.2}}}))),
                       "/wind/schedule/0/time"),
            nullptr);
  EXPECT_NE(problem_at(parse_job_config(saltation_with(json::array({{{"time", 0.0}, {"shear_velocity", 11.0}}}))),
                       "/wind/schedule/0/shear_velocity"),
            nullptr);
  EXPECT_FALSE(parse_job_config(saltation_with(json::array({{{"time", 0.0}}}))).problems.empty());
  EXPECT_NE(problem_at(parse_job_config(saltation_with(json::array())), "/wind/schedule"), nullptr);
  EXPECT_FALSE(parse_job_config(saltation_with(json::array({{{"time", 0.0}, {"shear_velocity", 0.2}, {"u", 1}}})))
                   .problems.empty());
  // A schedule that starts after the run ends, and one on a scene without wind-driven grains.
  EXPECT_NE(problem_at(parse_job_config(saltation_with(json::array({{{"time", 2.0}, {"shear_velocity", 0.2}}}))),
                       "/wind/schedule/0/time"),
            nullptr);
  json splash = {{"scene", "splash"},
                 {"wind", {{"schedule", json::array({{{"time", 0.0}, {"shear_velocity", 0.2}}})}}}};
  EXPECT_NE(problem_at(parse_job_config(splash), "/wind/schedule"), nullptr);
  // A good one reads back as written; null is no schedule.
  const json knots = json::array({{{"time", 0.2}, {"shear_velocity", 0.25}}, {{"time", 0.8}, {"shear_velocity", 0.1}}});
  const JobConfigParse good = parse_job_config(saltation_with(knots));
  ASSERT_TRUE(good.problems.empty()) << good.problems[0].path << " " << good.problems[0].message;
  EXPECT_EQ(to_json(*good.config)["wind"]["schedule"], knots);
  const JobConfigParse none = parse_job_config(saltation_with(nullptr));
  ASSERT_TRUE(none.config);
  EXPECT_TRUE(none.config->wind.schedule.empty());
  EXPECT_TRUE(to_json(*none.config)["wind"]["schedule"].is_null());
}

// No grains in the air: the profile is the clear-air log law U = (u*/κ) ln(ζ/z0) of the u* of
// the window, before the step and from the first update after it on; u_tau,0 = u* and
// σ_w = 1.3 u*.
TEST(WindSchedule, AStepOfUStarMovesTheClearAirProfileToTheNewLogLaw) {
  const JobConfig c = stepped_wind(0.25, 0.4);
  const AirSettings settings = air_settings(c);
  AirModel air(settings, 5e-3, 5e-3, 3, fixed_bed());
  Particles p;
  p.add({1e-3, 1e-3, 1e-4}, 1e-4, 910.0);
  const std::vector<std::uint8_t> resting(1, 0);
  const double z0 = settings.diameter_mean / 30.0;
  const auto expect_log_law = [&](double u, double t) {
    SCOPED_TRACE("t = " + std::to_string(t));
    EXPECT_EQ(air.shear_velocity(), u);
    EXPECT_DOUBLE_EQ(air.surface_shear_velocity(), u);
    EXPECT_DOUBLE_EQ(air.turbulence().sigma(), 1.3 * u);
    const WindProfile& profile = air.profile();
    for (int j = 0; j < profile.node_count(); j += 17) {
      const double zeta = profile.heights()[static_cast<std::size_t>(j)];
      EXPECT_NEAR(profile.velocity()[static_cast<std::size_t>(j)], u / kVonKarman * std::log(zeta / z0),
                  1e-12 * u / kVonKarman * std::log(zeta / z0) + 1e-15);
    }
    EXPECT_NEAR(air.wind_at(0.5), u / kVonKarman * std::log(0.5 / z0), 1e-9);  // above the grid
  };
  double t = 0.0;
  air.maybe_update_wind(t, p, resting);
  for (; t < kStepTime - 1e-9; t += settings.wind_interval) air.maybe_update_wind(t, p, resting);
  expect_log_law(0.25, t);
  t = kStepTime + settings.wind_interval;
  ASSERT_TRUE(air.maybe_update_wind(t, p, resting));
  expect_log_law(0.4, t);
}

// With grains in the air, across a step from 0.25 to 0.35 m/s: at every update the profile
// is eq. (4) of the new u* node by node, u_tau,0 is sqrt(u*² − τ_p(h)/ρ_f) of the new u* [§5],
// above the grains the slope is u*/κ (τ_p = 0 there); the air loses exactly the x-momentum
// the grains gain.
TEST(WindSchedule, AtAStepWithGrainsUTau0AndTheMomentumBudgetCloseOnTheNewUStar) {
  const double box = 5e-3;
  const JobConfig c = stepped_wind(0.25, 0.35, false);
  const AirSettings settings = air_settings(c);
  AirModelOptions options = fixed_bed();
  options.stress_relaxation_time = 5e-4;
  AirModel air(settings, box, box, 11, options);
  Particles p = cloud(8, box);  // τ_p(h) a fraction of ρ_f u*²
  const std::vector<std::uint8_t> airborne(p.size(), 1);
  double before = 0.0;
  for (std::size_t i = 0; i < p.size(); ++i) before += p.mass[i] * p.velocity[i].x;
  const double dt = 2e-5, rho = settings.wind.air_density;
  double time = 0.0;
  int checked_after = 0, nodes_checked = 0;
  air.maybe_update_wind(time, p, airborne);
  for (int step = 0; step < 100; ++step) {  // 2 ms: the step at 1 ms, an open window at the end
    for (auto& f : p.force) f = {};
    air.add_forces(p, airborne, dt);
    for (std::size_t i = 0; i < p.size(); ++i) p.velocity[i] += (dt / p.mass[i]) * p.force[i];
    time += dt;
    if (!air.maybe_update_wind(time, p, airborne)) continue;
    const double u = shear_velocity_at(c.wind, time);
    ASSERT_EQ(air.shear_velocity(), u);
    const double tau_h = air.profile().particle_stress().front();
    ASSERT_GT(tau_h, 0.0);
    EXPECT_NEAR(air.surface_shear_velocity(), std::sqrt(std::max(0.0, u * u - tau_h / rho)), 1e-12);
    const WindProfile& profile = air.profile();
    // Eq. (4) of the new u*, node by node: dU/d ln ζ = (u*/κ)(1 − τ_p/(ρ_f u*²)), trapezoidal
    // in ln ζ, wherever the air has not stopped (U > 0 at both ends).
    const auto slope = [&](double tau) { return u / kVonKarman * (1.0 - tau / (rho * u * u)); };
    for (int j = 1; j < profile.node_count(); ++j) {
      const auto k = static_cast<std::size_t>(j);
      if (!(profile.velocity()[k] > 0.0 && profile.velocity()[k - 1] > 0.0)) continue;
      const double expected = 0.5 *
                              (slope(profile.particle_stress()[k - 1]) + slope(profile.particle_stress()[k])) *
                              profile.log_spacing();
      ASSERT_NEAR(profile.velocity()[k] - profile.velocity()[k - 1], expected, 1e-12) << j;
      ++nodes_checked;
    }
    const int top = profile.node_count() - 1;
    EXPECT_EQ(profile.particle_stress()[static_cast<std::size_t>(top)], 0.0);
    EXPECT_NEAR(profile.gradient_at_node(top) * profile.heights().back(), u / kVonKarman, 1e-12);
    if (time > kStepTime + 1e-9) {
      EXPECT_LT(air.surface_shear_velocity(), u);  // the grains take a share of ρ_f u*²
      EXPECT_GT(air.surface_shear_velocity(), 0.25);  // ...and the stronger wind shows at h
      ++checked_after;
    }
  }
  EXPECT_GE(checked_after, 9);
  EXPECT_GT(nodes_checked, 19 * 150);  // nearly every node of every update
  double after = 0.0;
  for (std::size_t i = 0; i < p.size(); ++i) after += p.mass[i] * p.velocity[i].x;
  const double gained = (after - before) / (box * box);
  const MomentumBudget budget = air.momentum();
  ASSERT_GT(gained, 0.0);
  EXPECT_NEAR(budget.grain_gain_per_area, gained, 1e-9 * gained);
  EXPECT_NEAR(budget.air_loss_per_area, gained, 1e-9 * gained);
}

// A checkpoint taken on a ramp resumes bit for bit: the saved u* is that of the saved window,
// and the resumed model goes on along the schedule of its config.
TEST(WindSchedule, ACheckpointOnARampResumesBitForBit) {
  const double box = 5e-3;
  JobConfig c = default_job_config(Scene::kSaltation);
  c.wind.schedule = {{2e-4, 0.25}, {1.2e-3, 0.1}};
  AirModel original(air_settings(c), box, box, 9, fixed_bed());
  Particles p = cloud(50, box);
  const std::vector<std::uint8_t> airborne(p.size(), 1);
  double time = 0.0;
  const auto advance = [&](AirModel& air, Particles& q, double& t, int steps) {
    for (int step = 0; step < steps; ++step) {
      air.maybe_update_wind(t, q, airborne);
      for (auto& f : q.force) f = {};
      air.add_forces(q, airborne, 2e-5);
      t += 2e-5;
    }
  };
  advance(original, p, time, 33);  // into the ramp
  ASSERT_LT(original.shear_velocity(), 0.25);
  SolverState state;
  original.save(state);
  AirModel resumed(air_settings(c), box, box, 9, fixed_bed());
  resumed.load(state);
  EXPECT_EQ(resumed.shear_velocity(), original.shear_velocity());
  Particles q = p;
  double time_q = time;
  advance(original, p, time, 40);
  advance(resumed, q, time_q, 40);
  EXPECT_EQ(resumed.shear_velocity(), 0.1);  // past the last knot
  for (std::size_t i = 0; i < p.size(); ++i) ASSERT_EQ(p.force[i].x, q.force[i].x);
  EXPECT_EQ(original.momentum().air_loss_per_area, resumed.momentum().air_loss_per_area);
  EXPECT_EQ(original.profile().velocity(), resumed.profile().velocity());
}

// A saltation run of `duration` s over the splash-function bed (the fast one), on one thread.
JobConfig quick_saltation(double duration) {
  JobConfig c = default_job_config(Scene::kSaltation);
  c.bed_model = BedModel::kSplashFunction;
  c.numerics.duration = duration;
  c.numerics.threads = 1;
  return c;
}

json run_on_one_thread(const JobConfig& c) {
  validate(c);
  RunContext context;
  context.threads = 1;
  return run_scene(c, context);
}

// A schedule that never changes u* is the constant wind: the same run, row for row.
TEST(WindSchedule, AConstantScheduleRunsExactlyTheUnscheduledRun) {
  const JobConfig c = quick_saltation(0.3);
  JobConfig scheduled = c;
  scheduled.wind.schedule = {{0.1, c.wind.shear_velocity}};
  const json a = run_on_one_thread(c);
  const json b = run_on_one_thread(scheduled);
  EXPECT_EQ(a.at("grain_budget"), b.at("grain_budget"));
  EXPECT_EQ(a.at("momentum_budget"), b.at("momentum_budget"));
  EXPECT_EQ(a.at("fit"), b.at("fit"));
  EXPECT_FALSE(a.contains("wind_schedule"));
  ASSERT_TRUE(b.contains("wind_schedule"));
  EXPECT_TRUE(b["wind_schedule"]["constant_until"].is_null());
}

// Impact statistics describe the same constant u* as the fits: a run whose schedule lowers
// u* after its constant part counts the impacts of that part only, the very ones of the
// unscheduled run that ends there (lowering u* keeps the time step, so the two are the same
// run up to then).
TEST(WindSchedule, ImpactStatisticsCountTheConstantPartOnlyAsTheFitsDo) {
  const JobConfig c = quick_saltation(0.5);
  JobConfig scheduled = quick_saltation(1.0);
  scheduled.wind.schedule = {{0.5, c.wind.shear_velocity}, {1.0, 0.5 * c.wind.shear_velocity}};
  const json constant = run_on_one_thread(c);
  const json ramped = run_on_one_thread(scheduled);
  const double fit_end = ramped.at("wind_schedule").at("fit_window_end").get<double>();
  EXPECT_NEAR(fit_end, 0.5, 1e-9);
  json counted = ramped.at("impact_statistics");
  ASSERT_GT(constant.at("impact_statistics").at("impacts").get<std::int64_t>(), 0);
  EXPECT_EQ(counted.at("window").at("fit_window_end").get<double>(), fit_end);
  EXPECT_LE(counted.at("window").at("to").get<double>(), fit_end);
  counted["window"].erase("fit_window_end");
  EXPECT_EQ(counted, constant.at("impact_statistics"));
  EXPECT_FALSE(constant.at("impact_statistics").at("window").contains("fit_window_end"));
}

// A synthetic run: Q saturates to Q_s = 0.01 kg/m/s with L_s = 0.05 m at V_p = 1 m/s
// (T_s = 50 ms) under a constant u* until 1 s, then u* falls linearly to 0 at 3 s and Q
// stops dead at 2 s (u* = 0.125 m/s). The fit sees only t ≤ 1 s; the lowest sustained u*
// is the u* of the last row whose centred-mean flux is at least 5 % of Q_s.
TEST(WindSchedule, TheFitUsesTheConstantPartAndARampReportsTheLowestSustainedUStar) {
  JobConfig c = default_job_config(Scene::kSaltation);
  c.wind.schedule = {{1.0, 0.25}, {3.0, 0.0}};
  c.numerics.duration = 3.0;
  c.numerics.output_interval = 1e-3;
  const double q_s = 0.01, l_s = 0.05, v_p = 1.0, stop = 2.0;
  SaltationSeries series;
  series.area = 1e-5;
  for (int k = 1; k <= 3000; ++k) {
    const double t = 1e-3 * k;
    // Eq. (6): Q = Q_s (1 − exp(−X/L_s)), X = V_p t; on the ramp Q follows u*² until it stops.
    const double u = shear_velocity_at(c.wind, t);
    double q = q_s * (1.0 - std::exp(-v_p * t / l_s));
    if (t > 1.0) q = t < stop ? q_s * (u * u) / (0.25 * 0.25) : 0.0;
    series.time.push_back(t);
    series.flux.push_back(q);
    series.flux_air.push_back(q);
    series.shear.push_back(0.2);
    series.height.push_back(0.0);
    series.cloud_velocity.push_back(v_p);
    series.airborne_velocity.push_back(v_p);
    series.airborne_mass.push_back(q / v_p);
    series.shear_velocity.push_back(u);
  }
  const SaltationFitSummary out = saltation_fit_summary(series, c);
  const json& s = out.keys;
  ASSERT_TRUE(s.at("fit").at("converged").get<bool>()) << s.at("fit").dump();
  EXPECT_NEAR(s.at("saturated_mass_flux").get<double>(), q_s, 1e-3 * q_s);
  EXPECT_NEAR(s.at("saturation_length").get<double>(), l_s, 1e-2 * l_s);
  const json& w = s.at("wind_schedule");
  EXPECT_EQ(w.at("constant_until").get<double>(), 1.0);
  EXPECT_NEAR(w.at("fit_window_end").get<double>(), 1.0, 1e-9);
  const json& low = w.at("lowest_sustained");
  EXPECT_TRUE(low.at("ceased").get<bool>());
  // The centred mean over T_s = 50 ms keeps 5 % of Q_s (a fifth of the last flux, 0.25 Q_s)
  // until 10 ms of flux are left in its window: 15 ms past the stop.
  const double t_last = low.at("time").get<double>();
  EXPECT_NEAR(t_last, stop + 0.015, 1.5e-3);
  EXPECT_NEAR(low.at("lowest_shear_velocity").get<double>(), shear_velocity_at(c.wind, t_last), 1e-12);
  EXPECT_NEAR(low.at("saturation_time").get<double>(), l_s / v_p, 1e-2 * l_s / v_p);
  EXPECT_NEAR(low.at("ramp_rate").get<double>(), 0.125, 1e-12);
  EXPECT_NEAR(low.at("lag_bound").get<double>(), 0.125 * l_s / v_p, 1e-3);
  ASSERT_EQ(low.at("by_fraction").size(), kSustainedFluxFractions.size());
  // A larger fraction ends sustained transport no later.
  double previous = std::numeric_limits<double>::infinity();
  for (const json& r : low.at("by_fraction")) {
    EXPECT_LE(r.at("time").get<double>(), previous);
    previous = r.at("time").get<double>();
  }
  // Fluid-threshold ratios of that u*.
  const double u_low = low.at("lowest_shear_velocity").get<double>();
  EXPECT_NEAR(low.at("fluid_threshold_ratio").at("shao_lu").get<double>() *
                  s.at("fluid_threshold").at("shao_lu").get<double>(),
              u_low, 1e-12);
}

}  // namespace
}  // namespace saltus::solver
