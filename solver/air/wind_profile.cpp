#include "solver/air/wind_profile.hpp"

#include <algorithm>
#include <cassert>
#include <cmath>
#include <limits>

namespace saltus::solver {

WindProfile::WindProfile(const WindProfileParams& params)
    : params_(params),
      z0_(params.roughness_length),
      log_z0_(std::log(params.roughness_length)),
      log_slope_(params.shear_velocity / kVonKarman) {
  assert(params.nodes >= 2 && params.roughness_length > 0.0 &&
         params.top_height > params.roughness_length);
  build_grid(params.top_height);
  reset_to_log_law();
}

void WindProfile::build_grid(double top_height) {
  const int n = params_.nodes;
  height_.resize(static_cast<std::size_t>(n));
  log_step_ = (std::log(top_height) - log_z0_) / (n - 1);
  inv_log_step_ = 1.0 / log_step_;
  for (int j = 0; j < n; ++j)
    height_[static_cast<std::size_t>(j)] = std::exp(log_z0_ + j * log_step_);
  height_.front() = z0_;
  height_.back() = top_height;
  log_top_ = std::log(top_height);
}

double shear_velocity_at(const WindConfig& wind, double time) {
  const std::vector<WindKnot>& k = wind.schedule;
  if (k.empty()) return wind.shear_velocity;
  if (!(time > k.front().time)) return k.front().shear_velocity;
  if (time >= k.back().time) return k.back().shear_velocity;
  const auto next = std::upper_bound(k.begin(), k.end(), time,
                                     [](double t, const WindKnot& knot) { return t < knot.time; });
  const WindKnot& b = *next;
  const WindKnot& a = *(next - 1);
  const double f = (time - a.time) / (b.time - a.time);
  return a.shear_velocity + f * (b.shear_velocity - a.shear_velocity);
}

double peak_shear_velocity(const WindConfig& wind) {
  if (wind.schedule.empty()) return wind.shear_velocity;
  double peak = 0.0;
  for (const WindKnot& k : wind.schedule) peak = std::max(peak, k.shear_velocity);
  return peak;
}

double constant_shear_until(const WindConfig& wind) {
  const std::vector<WindKnot>& k = wind.schedule;
  for (std::size_t j = 0; j + 1 < k.size(); ++j)
    if (k[j + 1].shear_velocity != k[j].shear_velocity) return k[j].time;
  return std::numeric_limits<double>::infinity();
}

void WindProfile::set_shear_velocity(double shear_velocity) {
  params_.shear_velocity = shear_velocity;
  log_slope_ = shear_velocity / kVonKarman;
}

void WindProfile::reset_to_log_law() {
  solve(std::vector<double>(height_.size(), 0.0));
}

double WindProfile::integrand(double stress) const {
  const double tau = params_.air_density * params_.shear_velocity * params_.shear_velocity;
  if (tau <= 0.0) return 0.0;  // u* = 0: still air
  const double fluid = 1.0 - stress / tau;
  if (params_.closure == WindClosure::kLinear) return log_slope_ * fluid;  // eq. (4)
  // Mixing length, COMSALT wind_profile.m: sign(τ_f) sqrt(|τ_f|/ρ_f) / (κ ζ).
  return log_slope_ * std::copysign(std::sqrt(std::abs(fluid)), fluid);
}

void WindProfile::solve(const std::vector<double>& particle_stress_at_nodes) {
  const std::size_t n = height_.size();
  assert(particle_stress_at_nodes.size() == n);
  stress_ = particle_stress_at_nodes;
  velocity_.resize(n);
  velocity_[0] = 0.0;  // U_x(h + z0) = 0 [eq. 4]
  double previous = integrand(stress_[0]);
  for (std::size_t j = 1; j < n; ++j) {
    const double current = integrand(stress_[j]);
    const double increment = 0.5 * (previous + current) * log_step_;  // trapezoid in ln ζ
    // Clipped as it is integrated: where τ_p > ρ_f u*² stops the air, the profile above
    // restarts from rest (see the header).
    velocity_[j] = std::max(0.0, velocity_[j - 1] + increment);
    previous = current;
  }
}

void WindProfile::extend_top(double top_height) {
  if (top_height <= height_.back()) return;
  const std::vector<double> old_height = height_;
  const double old_log_step = log_step_;
  scratch_ = stress_;
  build_grid(top_height);
  const int old_n = static_cast<int>(old_height.size());
  std::vector<double> stress(height_.size());
  for (std::size_t j = 0; j < height_.size(); ++j) {
    const double x = (std::log(height_[j]) - log_z0_) / old_log_step;
    if (x >= old_n - 1) {
      stress[j] = scratch_.back();
      continue;
    }
    const int i = std::max(0, static_cast<int>(x));
    const double f = x - i;
    stress[j] = (1.0 - f) * scratch_[static_cast<std::size_t>(i)] +
                f * scratch_[static_cast<std::size_t>(i + 1)];
  }
  solve(stress);
}

WindProfile::Lookup WindProfile::lookup(double height_above_bed) const {
  Lookup out;
  if (!(height_above_bed > z0_)) return out;
  const double log_height = std::log(height_above_bed);
  const double x = (log_height - log_z0_) * inv_log_step_;
  const int last = static_cast<int>(height_.size()) - 1;
  if (x >= last) {
    out.cell = last;
    out.velocity = velocity_.back() + log_slope_ * (log_height - log_top_);
    return out;
  }
  const int j = std::min(static_cast<int>(x), last - 1);
  const double f = x - j;
  out.cell = j;
  out.velocity = (1.0 - f) * velocity_[static_cast<std::size_t>(j)] +
                 f * velocity_[static_cast<std::size_t>(j + 1)];
  return out;
}

double WindProfile::gradient_at_node(int j) const {
  return integrand(stress_[static_cast<std::size_t>(j)]) / height_[static_cast<std::size_t>(j)];
}

}  // namespace saltus::solver
