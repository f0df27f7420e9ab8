// Scene `bed` (docs/model.md §10): deposit a bed (bed_builder.hpp), settle it under gravity
// with DEM until the kinetic energy per grain is below 1e-6 <m> g <d>, then install the
// cohesive bonds. Cohesive beds are held by strong temporary bonds while they settle, so
// the loose (porosity ~0.6) packing survives; a cohesionless bed settles freely. A cohesive
// bed then runs on its own bonds, spins free, until it is at rest: a bed too weak to carry
// its weight collapses there, not under the first impact. The settled system is what the
// splash and saltation scenes start from.
#pragma once

#include <cstdint>
#include <functional>
#include <memory>

#include <nlohmann/json.hpp>

#include "solver/scenes/bed_cache.hpp"
#include "solver/dem/dem_system.hpp"
#include "solver/config/job_config.hpp"
#include "solver/scenes/scene_runner.hpp"

namespace saltus::solver {

// A bed is settled when its grains keep less kinetic energy than this, per grain, in units
// of <m> g <d> (docs/model.md §10).
inline constexpr double kSettledEnergyPerGrain = 1e-6;

struct SettledBed {
  std::unique_ptr<DemSystem> system;
  double porosity = 0.0;              // 1 - interior solid fraction
  double height = 0.0;                // bed surface h (m)
  double coordination_number = 0.0;   // contacts per free grain (grain-grain counted twice)
  std::int64_t bonds = 0;              // intact when the bed is ready
  std::int64_t bonds_broken_by_weight = 0;  // installed, then broken by the bed's own weight
  std::int64_t settle_steps = 0;
  double kinetic_energy_per_grain = 0.0;  // J, at the end of settling
  double sticking_fraction = 0.0;     // of the deposition (bed_builder.hpp)
  double mean_grain_mass = 0.0;       // kg, <m> of the free grains
  double mean_bond_stiffness = 0.0;   // <k_n> over bonded contacts (N/m), 0 without bonds
  bool from_cache = false;            // restored from a BedCache (bed_cache.hpp)
  std::string cache_key;              // bed_cache_key(config).hash
};

// Builds and settles the bed of `config` (its bed, material, seed and numerics).
// `progress` receives the fraction of the settling budget used (may be empty).
// With a `cache`, a bed stored under the config's key is restored instead (no deposition,
// no settling; dem_state.hpp: callers rebuild the neighbour list before stepping, as the
// splash and saltation scenes do), and a bed built anew is stored. An unusable entry or a
// failed store is logged and the bed is built as without a cache.
SettledBed build_settled_bed(const JobConfig& config, int threads,
                             const std::function<void(double)>& progress = {},
                             BedCache* cache = nullptr);
// The summary keys that say where the bed came from: bed_from_cache, bed_cache_key.
void add_bed_cache_summary(nlohmann::json& summary, const SettledBed& bed);

// Contacts per free grain and mean bonded k_n of a system.
double coordination_number(const DemSystem& system);
double mean_bond_stiffness(const DemSystem& system);
// <m> of the free grains (kg), 0 without any.
double mean_free_grain_mass(const DemSystem& system);
// The settling's quasi-static relaxation (bed_scene.cpp): windows of steps, every velocity
// zeroed after each, until a window leaves less than `threshold` J of kinetic energy per
// free grain (after at least 3 windows; at most 30, or until the system's step count
// reaches `budget`). A grain touching nothing is falling: it keeps its velocity, and the
// relaxation waits for it to land (at most 0.05 s more). Returns that last window's energy
// per free grain (J). `progress` (may be empty) receives the fraction of the 30 windows done.
double relax_quasi_statically(DemSystem& system, double threshold, std::int64_t budget,
                              const std::function<void(double)>& progress = {});

nlohmann::json run_bed_scene(const JobConfig& config, RunContext& context);

}  // namespace saltus::solver
