#include "solver/scenes/bed_scene.hpp"

#include <chrono>
#include <cmath>
#include <limits>

#include <spdlog/spdlog.h>

#include "solver/bed/bed_builder.hpp"
#include "solver/bed/bed_surface.hpp"
#include "solver/scenes/scene_setup.hpp"

namespace saltus::solver {

namespace {
constexpr double kHoldingBondStrength = 1.0;  // N: far above any load in a settling bed
constexpr std::int64_t kCheckEvery = 2000;
constexpr int kMinWindows = 3;
constexpr int kMaxWindows = 30;
constexpr double kMaxFlightTime = 0.05;  // s: a grain falls ~12 mm from rest in it
// A freshly bonded bed runs on its own bonds for at least kMinOwnWeightTime and at most
// kMaxOwnWeightTime (s), until its bonds have stopped breaking for kQuietBondsTime and no
// grain is in the air: a bed that cannot carry its weight starts to break within ~1 ms and
// collapses within ~0.1 s. Grains that swing on a single bond (no moment, no rolling
// resistance) keep it from reaching a kinetic-energy threshold; the quench after it stops
// them.
constexpr double kMinOwnWeightTime = 0.01;
constexpr double kQuietBondsTime = 0.005;
constexpr double kMaxOwnWeightTime = 0.2;

// Runs a bonded bed under its own laws, spins free, as above. Returns the bonds broken.
std::int64_t settle_on_own_bonds(DemSystem& system) {
  const BondCounts before = system.bonds();
  const double dt = system.time_step();
  const auto steps_of = [&](double t) { return static_cast<std::int64_t>(std::ceil(t / dt)); };
  std::int64_t steps = 0, last_break = 0, broken = 0;
  bool quiet = false;
  while (steps < steps_of(kMaxOwnWeightTime) && !quiet) {
    system.run(kCheckEvery);
    steps += kCheckEvery;
    const BondCounts now = system.bonds();
    const std::int64_t b = now.broken_tension + now.broken_shear - before.broken_tension -
                           before.broken_shear;
    if (b != broken) last_break = steps;
    broken = b;
    const auto& q = system.particles();
    const auto& contacts = system.contact_count();
    quiet = steps >= steps_of(kMinOwnWeightTime) && steps - last_break >= steps_of(kQuietBondsTime);
    for (std::size_t i = 0; quiet && i < q.size(); ++i)
      quiet = (q.flags[i] & (kFixed | kAsleep)) || contacts[i] > 0;
  }
  spdlog::log(broken > 0 ? spdlog::level::warn : spdlog::level::info,
              "bed on its own bonds: {} of {} bonds broke under its weight; {} after {:.3g} s",
              broken, before.intact, quiet ? "quiet" : "still breaking or falling",
              static_cast<double>(steps) * dt);
  return broken;
}

// The wall at z = 0 is always there: with a fixed bottom layer it catches the grains
// that reached the floor through gaps in that layer.
DemSettings bed_dem_settings(const JobConfig& c, int threads) {
  return dem_settings(c, {c.bed.length, c.bed.width, true}, threads);
}
}  // namespace

double coordination_number(const DemSystem& system) {
  const auto& p = system.particles();
  const auto& counts = system.contact_count();
  std::int64_t contacts = 0, grains = 0;
  for (std::size_t i = 0; i < p.size(); ++i) {
    if (p.is_fixed(i)) continue;
    contacts += counts[i];
    ++grains;
  }
  return grains ? static_cast<double>(contacts) / static_cast<double>(grains) : 0.0;
}

double mean_bond_stiffness(const DemSystem& system) {
  const auto& L = system.neighbors();
  double sum = 0.0;
  std::int64_t n = 0;
  for (std::size_t k = 0; k < L.size(); ++k) {
    if (L.state[k].flags & kBonded) {
      sum += L.stiffness[k];
      ++n;
    }
  }
  return n ? sum / static_cast<double>(n) : 0.0;
}

namespace {
SettledBed deposit_and_settle(const JobConfig& c, int threads,
                              const std::function<void(double)>& progress) {
  const bool cohesive = c.material.cohesion > 0.0;
  BedRecipe recipe;
  recipe.box = {c.bed.length, c.bed.width, c.bed.bottom == BedBottom::kWall};
  recipe.height = c.bed.height;
  recipe.target_solid_fraction = 1.0 - c.bed.porosity;
  recipe.mean_diameter = c.material.diameter_mean;
  recipe.std_diameter = c.material.diameter_std;
  recipe.density = c.material.density;
  recipe.fixed_bottom_layer = c.bed.bottom == BedBottom::kFixedLayer;
  recipe.allow_sticking = cohesive;
  recipe.level_surface = c.bed.surface == BedTop::kLevelled;
  recipe.seed = c.seed;
  DepositedBed deposit = deposit_bed(recipe);

  SettledBed bed;
  bed.sticking_fraction = deposit.sticking_fraction;
  DemSettings settings = bed_dem_settings(c, threads);
  bed.system = std::make_unique<DemSystem>(std::move(deposit.particles), settings);
  DemSystem& system = *bed.system;
  if (cohesive) {
    system.set_freeze_rotation(true);
    system.set_bond_strength(kHoldingBondStrength);
    system.install_bonds(1e-3 * c.material.diameter_mean);
  }
  system.refresh_forces();

  bed.mean_grain_mass = mean_free_grain_mass(system);
  const double threshold =
      kSettledEnergyPerGrain * bed.mean_grain_mass * c.gravity * c.material.diameter_mean;
  // Settling budget: a few free-fall times over a grain diameter, at least 20k steps.
  const double fall_time = std::sqrt(2.0 * c.material.diameter_mean / std::max(c.gravity, 1e-3));
  const auto budget = std::max<std::int64_t>(
      20000, static_cast<std::int64_t>(20.0 * fall_time / system.time_step()));
  const double energy = relax_quasi_statically(system, threshold, budget, progress);
  bed.settle_steps = system.step_count();
  bed.kinetic_energy_per_grain = energy;

  system.clear_bonds();
  system.set_freeze_rotation(false);
  system.set_bond_strength(c.material.cohesion);
  if (cohesive) {
    system.install_bonds(1e-3 * c.material.diameter_mean);
    // <k_n> of η_f (the paper's eq. 5) is the grains' normal stiffness: a bed that loses
    // bonds to its weight keeps the mean its bonded pairs had (as a worn bed does).
    bed.mean_bond_stiffness = mean_bond_stiffness(system);
    // The bed must stand on its own bonds before anything strikes it: with spins free a
    // contact bond carries no moment, grains roll on the bonds that hold them, and a bed
    // whose bonds cannot carry the load folds and collapses. Left to the first impact, the
    // active set would confine that collapse to the grains the impact wakes
    // (docs/validation-splash.md, "Weak beds and their own weight").
    bed.bonds_broken_by_weight = settle_on_own_bonds(system);
    for (auto& v : system.particles().velocity) v = {};
    for (auto& w : system.particles().angular_velocity) w = {};
    relax_quasi_statically(system, threshold, std::numeric_limits<std::int64_t>::max());
    bed.bonds = system.bonds().intact;
  }
  // Start the job from rest: the settled state with its contact forces.
  for (auto& v : system.particles().velocity) v = {};
  for (auto& w : system.particles().angular_velocity) w = {};
  system.refresh_forces();
  system.set_step_count(0);

  BedSurface surface(c.material.diameter_mean, c.bed.length * c.bed.width);
  const auto m = surface.measure(system.particles(), {});
  bed.porosity = 1.0 - m.bulk_solid_fraction;
  bed.height = m.height;
  bed.coordination_number = coordination_number(system);
  return bed;
}
}  // namespace

double mean_free_grain_mass(const DemSystem& system) {
  const auto& p = system.particles();
  double mass = 0.0;
  std::int64_t free_grains = 0;
  for (std::size_t i = 0; i < p.size(); ++i) {
    if (p.is_fixed(i)) continue;
    mass += p.mass[i];
    ++free_grains;
  }
  return free_grains ? mass / static_cast<double>(free_grains) : 0.0;
}

// Quasi-static relaxation: release the bed from rest, let it move for a window, measure
// the kinetic energy it gained, and quench it (zero velocities). A bed whose grains gain
// less than the threshold over a window of ~0.14 ms is in equilibrium to about its
// weight. Quenching removes the undamped rolling of grains held by a single bond, which
// the contact bond (no moment resistance) lets swing for a long time.
// At least kMinWindows windows, at most kMaxWindows: a few grains of a rolling deposit
// rest marginally (its stability test ignores the contacts' softness) and creep on for
// far longer than the bed takes to settle; they do not hold the bed back.
// A grain that touches nothing is falling, not resting: on its way down it is not quenched
// (stopped every window, it would hang in the air, gaining ½ m (g T)² a window, and be
// counted as an ejectum of the next impact); on its way up, a bounce, it is, and falls
// again from there. The relaxation goes on while one is in the air, for at most
// kMaxFlightTime beyond the window cap.
double relax_quasi_statically(DemSystem& system, double threshold, std::int64_t budget,
                              const std::function<void(double)>& progress) {
  std::int64_t free_grains = 0;
  for (std::size_t i = 0; i < system.particles().size(); ++i)
    free_grains += !system.particles().is_fixed(i);
  const auto flight_windows = static_cast<int>(
      std::ceil(kMaxFlightTime / (static_cast<double>(kCheckEvery) * system.time_step())));
  double energy = 0.0;
  for (int window = 1;; ++window) {
    system.run(kCheckEvery);
    auto& q = system.particles();
    const auto& contacts = system.contact_count();
    energy = q.kinetic_energy() / static_cast<double>(std::max<std::int64_t>(1, free_grains));
    std::int64_t falling = 0;
    for (std::size_t i = 0; i < q.size(); ++i) {
      // A sleeping grain fell asleep touching something (active_set.hpp); its count is not kept.
      if (!(q.flags[i] & (kFixed | kAsleep)) && contacts[i] == 0) {
        ++falling;
        if (q.velocity[i].z < 0.0) continue;  // on its way down; on its way up it is stopped
      }
      q.velocity[i] = {};
      q.angular_velocity[i] = {};
    }
    if (progress) progress(std::min(1.0, static_cast<double>(window) / kMaxWindows));
    if (window >= kMinWindows && energy < threshold && falling == 0) break;
    if (window >= kMaxWindows || system.step_count() >= budget) {
      if (falling == 0) break;
      if (window >= kMaxWindows + flight_windows) {
        spdlog::warn("bed relaxation: {} grains still falling after {:.3g} s", falling,
                     static_cast<double>(window) * kCheckEvery * system.time_step());
        break;
      }
    }
  }
  return energy;
}

SettledBed build_settled_bed(const JobConfig& c, int threads,
                             const std::function<void(double)>& progress, BedCache* cache) {
  const BedCacheKey key = bed_cache_key(c);
  if (cache) {
    try {
      if (auto state = cache->load(key.hash)) {
        SettledBed bed = settled_bed_from_state(*state, bed_dem_settings(c, threads), key);
        if (progress) progress(1.0);
        spdlog::info("settled bed {} restored from the cache", key.hash);
        return bed;
      }
    } catch (const std::exception& e) {
      spdlog::warn("bed cache entry {} is unusable ({}); building the bed", key.hash, e.what());
    }
  }
  SettledBed bed = deposit_and_settle(c, threads, progress);
  bed.cache_key = key.hash;
  if (cache) {
    try {
      cache->store(key.hash, settled_bed_to_state(bed, key));
    } catch (const std::exception& e) {
      spdlog::warn("cannot store settled bed {} in the cache: {}", key.hash, e.what());
    }
  }
  return bed;
}

void add_bed_cache_summary(nlohmann::json& summary, const SettledBed& bed) {
  summary["bed_from_cache"] = bed.from_cache;
  summary["bed_cache_key"] = bed.cache_key;
}

nlohmann::json run_bed_scene(const JobConfig& c, RunContext& context) {
  const auto start = std::chrono::steady_clock::now();
  SettledBed bed = build_settled_bed(
      c, context.threads,
      [&](double f) {
        if (context.on_progress) context.on_progress({f, 0.0, 0});
      },
      context.bed_cache);
  const double wall =
      std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
  const auto n = static_cast<std::int64_t>(bed.system->particles().size());
  if (context.sink) {  // the result holds the settled bed as its one frame
    const auto& p = bed.system->particles();
    context.sink->begin(describe_run(
        c, p, {c.bed.length, c.bed.width, bed.height + c.material.diameter_mean},
        bed.system->time_step()));
    context.sink->frame(bed.settle_steps, 0.0, p, {});
  }
  nlohmann::json s = common_summary(bed.settle_steps, bed.system->time_step(), n, wall,
                                    std::numeric_limits<double>::infinity());
  s["porosity"] = bed.porosity;
  s["height"] = bed.height;
  s["coordination_number"] = bed.coordination_number;
  s["bonds"] = bed.bonds;
  s["bonds_broken_by_weight"] = bed.bonds_broken_by_weight;
  s["kinetic_energy_per_grain"] = bed.kinetic_energy_per_grain;
  s["sticking_fraction"] = bed.sticking_fraction;
  s["simulated_time"] = static_cast<double>(bed.settle_steps) * bed.system->time_step();
  add_bed_cache_summary(s, bed);
  return s;
}

}  // namespace saltus::solver
