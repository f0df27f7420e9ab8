#include "solver/scenes/bed_wear.hpp"

#include <algorithm>
#include <cmath>
#include <limits>
#include <numbers>
#include <random>

#include <spdlog/spdlog.h>

#include "solver/bed/bed_surface.hpp"
#include "solver/core/errors.hpp"
#include "solver/scenes/scene_setup.hpp"
#include "solver/core/sha256.hpp"
#include "solver/scenes/splash_scene.hpp"

namespace saltus::solver {

namespace {

constexpr double kDegree = std::numbers::pi / 180.0;
// Bump when the wear recipe changes what a config produces.
// 2: a bed whose wear broke every bond keeps its bonded pairs' mean stiffness.
// 3: the relaxation after the wear lets falling debris land (bed_scene.cpp); <k_n> is the
//    installed bonds' mean.
constexpr int kWearRecipeVersion = 3;

BedCacheKey worn_bed_key(const JobConfig& c, const BedWear& wear) {
  BedCacheKey key = bed_cache_key(c);
  key.fields["wear"] = {{"impacts", wear.impacts},
                        {"speed", wear.speed},
                        {"angle_deg", wear.angle_deg},
                        {"impactor_diameter", c.impactor.diameter},
                        {"recipe", kWearRecipeVersion}};
  key.hash = sha256_hex(key.fields.dump());
  return key;
}

// Every free grain that is awake touches something and is slower than `slow`.
bool at_rest(const DemSystem& system, double slow) {
  const auto& p = system.particles();
  const auto& contacts = system.contact_count();
  for (std::size_t i = 0; i < p.size(); ++i) {
    if (p.flags[i] & (kFixed | kAsleep)) continue;
    if (contacts[i] == 0 || norm2(p.velocity[i]) > slow * slow) return false;
  }
  return true;
}

void wear_bed(SettledBed& bed, const JobConfig& c, const BedWear& wear,
              const std::function<void(double)>& progress) {
  DemSystem& system = *bed.system;
  if (c.numerics.active_set) {  // the resting bed sleeps between the impacts' reach
    ActiveSetSettings active;
    active.enabled = true;
    system.set_active_set(active);
    system.sleep_resting_grains();
  }
  const double d = c.material.diameter_mean, r = 0.5 * c.impactor.diameter;
  const double theta = wear.angle_deg * kDegree;
  const double slow = 0.05 * std::sqrt(c.gravity * d);
  const double dt = system.time_step();
  const auto check_every = std::max<std::int64_t>(1, std::llround(1e-4 / dt));
  const auto max_steps = static_cast<std::int64_t>(std::ceil(kMaxWearImpactTime / dt));
  BedSurface surface(d, c.bed.length * c.bed.width);
  std::mt19937_64 rng(c.seed ^ 0x3ea4b5u);
  std::uniform_real_distribution<double> uniform(0.0, 1.0);
  int unsettled = 0;
  std::int64_t wear_steps = 0;
  for (int k = 0; k < wear.impacts; ++k) {
    auto& p = system.particles();
    const double h = surface.measure(p, {}).height;
    double top = h;
    for (std::size_t i = 0; i < p.size(); ++i) top = std::max(top, p.position[i].z + p.radius[i]);
    const double x = c.bed.length * uniform(rng), y = c.bed.width * uniform(rng);
    const std::size_t grain = system.add_particle(
        impactor_start({x, y, h}, theta, c.impactor.diameter, top), r, c.material.density, 0);
    system.particles().velocity[grain] = {wear.speed * std::cos(theta), 0.0,
                                          -wear.speed * std::sin(theta)};
    system.invalidate_neighbors();
    system.refresh_forces();
    std::int64_t s = 0;
    for (; s < max_steps; ++s) {
      system.step();
      if ((s + 1) % check_every == 0 && at_rest(system, slow)) break;
    }
    if (s == max_steps) ++unsettled;
    wear_steps += std::min(s + 1, max_steps);
    if (progress) progress(0.9 * (k + 1) / wear.impacts);
  }
  spdlog::info("bed wear: {} impacts of {} m/s at {} deg, {:.4g} s simulated ({} steps)",
               wear.impacts, wear.speed, wear.angle_deg, static_cast<double>(wear_steps) * dt,
               wear_steps);
  if (unsettled > 0)
    spdlog::warn("bed wear: {} of {} impacts still moving after {} s", unsettled, wear.impacts,
                 kMaxWearImpactTime);

  system.land_all_flyers();
  system.wake_all();
  // The relaxation integrates every grain: a sleeping grain keeps no contact count, and one
  // whose support the wear took away must fall and land before the bed is ready.
  system.set_active_set(ActiveSetSettings{});
  bed.mean_grain_mass = mean_free_grain_mass(system);
  const double energy =
      relax_quasi_statically(system, kSettledEnergyPerGrain * bed.mean_grain_mass * c.gravity * d,
                             std::numeric_limits<std::int64_t>::max());
  system.wake_all();
  system.refresh_forces();
  system.set_step_count(0);
  bed.kinetic_energy_per_grain = energy;
  const auto m = surface.measure(system.particles(), {});
  bed.porosity = 1.0 - m.bulk_solid_fraction;
  bed.height = m.height;
  bed.coordination_number = coordination_number(system);
  // <k_n> of η_f (the paper's eq. 5) is the grains' normal stiffness, which depends on their
  // radii only: the worn bed keeps the mean its bonded pairs had when they were installed,
  // however many the wear broke, and stays a cohesive bed of finite η_f.
  bed.bonds = system.bonds().intact;
  if (progress) progress(1.0);
}

}  // namespace

BedWear bed_wear(const JobConfig& c) {
  return {c.calibration.wear_impacts, c.calibration.wear_speed, c.calibration.wear_angle_deg};
}

SettledBed build_worn_bed(const JobConfig& c, const BedWear& wear, int threads,
                          const std::function<void(double)>& progress, BedCache* cache) {
  std::vector<FieldError> errors;
  if (wear.impacts < 0) errors.push_back({"/calibration/wear_impacts", "must be >= 0"});
  if (!(wear.speed > 0.0) || !std::isfinite(wear.speed))
    errors.push_back({"/calibration/wear_speed", "must be a finite number > 0"});
  if (!(wear.angle_deg > 0.0 && wear.angle_deg <= 90.0))
    errors.push_back({"/calibration/wear_angle_deg", "must be in (0, 90]"});
  if (!errors.empty()) throw ConfigError(errors);
  const auto settled_progress = [&](double f) {
    if (progress) progress(wear.impacts > 0 ? 0.5 * f : f);
  };
  if (wear.impacts == 0) return build_settled_bed(c, threads, settled_progress, cache);

  const BedCacheKey key = worn_bed_key(c, wear);
  const DemSettings settings = dem_settings(c, {c.bed.length, c.bed.width, true}, threads);
  if (cache) {
    try {
      if (auto state = cache->load(key.hash)) {
        SettledBed bed = settled_bed_from_state(*state, settings, key);
        if (progress) progress(1.0);
        return bed;
      }
    } catch (const std::exception& e) {
      spdlog::warn("bed cache entry {} is unusable ({}); wearing the bed", key.hash, e.what());
    }
  }
  SettledBed bed = build_settled_bed(c, threads, settled_progress, cache);
  wear_bed(bed, c, wear, [&](double f) {
    if (progress) progress(0.5 + 0.5 * f);
  });
  const SolverState state = settled_bed_to_state(bed, key);
  if (cache) {
    try {
      cache->store(key.hash, state);
    } catch (const std::exception& e) {
      spdlog::warn("cannot store worn bed {} in the cache: {}", key.hash, e.what());
    }
  }
  SettledBed worn = settled_bed_from_state(state, settings, key);
  worn.from_cache = false;
  return worn;
}

}  // namespace saltus::solver
