#include "solver/scenes/bed_cache.hpp"

#include <bit>
#include <cstdint>
#include <memory>
#include <stdexcept>

#include "solver/scenes/bed_scene.hpp"
#include "solver/dem/dem_state.hpp"
#include "solver/core/sha256.hpp"
#include "solver/config/time_step.hpp"

namespace saltus::solver {

namespace {

constexpr const char* kFormat = "saltus-settled-bed";
constexpr const char* kDem = "dem/";

}  // namespace

BedCacheKey bed_cache_key(const JobConfig& config) {
  nlohmann::json fields = to_json(config);
  for (const char* scene_only : {"scene", "name", "impactor", "collision", "realizations", "wind",
                                 "bed_model", "calibration", "splash_function", "output"})
    fields.erase(scene_only);
  nlohmann::json& numerics = fields["numerics"];
  // The bed is settled without the active set or multirate: scenes switch them on after.
  for (const char* scene_only : {"time_step", "contact_steps", "duration", "output_interval",
                                 "wind_interval", "checkpoint_interval", "threads", "active_set",
                                 "multirate", "multirate_max_ratio"})
    numerics.erase(scene_only);
  // Bond moments act only once the settled bed may rotate (it settles with rotation frozen).
  fields["material"].erase("bond_radius_ratio");
  // A deposited surface is the recipe of every entry stored before bed.surface existed:
  // their keys stay valid.
  if (config.bed.surface == BedTop::kDeposited) fields["bed"].erase("surface");
  numerics["time_step"] = job_time_step(config);  // as the bed is settled with it
  fields["recipe"] = kBedRecipeVersion;
  fields["format"] = kFormat;
  // nlohmann::json objects keep their keys sorted, and numbers print in the shortest form
  // that reads back to the same double: dump() is canonical.
  return {sha256_hex(fields.dump()), fields};
}

SolverState settled_bed_to_state(const SettledBed& bed, const BedCacheKey& key) {
  SolverState s;
  s.header = {{"format", kFormat},
              {"recipe", kBedRecipeVersion},
              {"key", key.hash},
              {"key_fields", key.fields},
              {"grains", bed.system->particles().size()}};
  save_dem_state(*bed.system, s, kDem);
  s.reals["bed/porosity"] = {bed.porosity};
  s.reals["bed/height"] = {bed.height};
  s.reals["bed/coordination_number"] = {bed.coordination_number};
  s.reals["bed/kinetic_energy_per_grain"] = {bed.kinetic_energy_per_grain};
  s.reals["bed/sticking_fraction"] = {bed.sticking_fraction};
  s.reals["bed/mean_grain_mass"] = {bed.mean_grain_mass};
  s.reals["bed/mean_bond_stiffness"] = {bed.mean_bond_stiffness};
  s.reals["bed/time_step"] = {bed.system->time_step()};
  s.integers["bed/bonds"] = {bed.bonds};
  s.integers["bed/settle_steps"] = {bed.settle_steps};
  s.integers["bed/bonds_broken_by_weight"] = {bed.bonds_broken_by_weight};
  return s;
}

SettledBed settled_bed_from_state(const SolverState& s, const DemSettings& settings,
                                  const BedCacheKey& key) {
  if (!s.header.is_object() || s.header.value("format", "") != kFormat)
    throw std::invalid_argument("bed cache entry: not a " + std::string(kFormat) + " state");
  if (s.header.value("recipe", -1) != kBedRecipeVersion)
    throw std::invalid_argument("bed cache entry: recipe version " +
                                s.header.value("recipe", nlohmann::json()).dump() + ", not " +
                                std::to_string(kBedRecipeVersion));
  if (s.header.value("key", "") != key.hash)
    throw std::invalid_argument("bed cache entry: holds the bed of key " +
                                s.header.value("key", "") + ", not " + key.hash);
  auto real = [&](const std::string& name) {
    const auto it = s.reals.find(name);
    if (it == s.reals.end() || it->second.size() != 1)
      throw std::invalid_argument("bed cache entry: missing " + name);
    return it->second[0];
  };
  auto integer = [&](const std::string& name) {
    const auto it = s.integers.find(name);
    if (it == s.integers.end() || it->second.size() != 1)
      throw std::invalid_argument("bed cache entry: missing " + name);
    return it->second[0];
  };
  if (std::bit_cast<std::uint64_t>(real("bed/time_step")) !=
      std::bit_cast<std::uint64_t>(settings.time_step))
    throw std::invalid_argument("bed cache entry: settled with another time step");

  SettledBed bed;
  bed.system = std::make_unique<DemSystem>(restore_dem_state(s, settings, kDem));
  bed.porosity = real("bed/porosity");
  bed.height = real("bed/height");
  bed.coordination_number = real("bed/coordination_number");
  bed.kinetic_energy_per_grain = real("bed/kinetic_energy_per_grain");
  bed.sticking_fraction = real("bed/sticking_fraction");
  bed.mean_grain_mass = real("bed/mean_grain_mass");
  bed.mean_bond_stiffness = real("bed/mean_bond_stiffness");
  bed.bonds = integer("bed/bonds");
  bed.settle_steps = integer("bed/settle_steps");
  bed.bonds_broken_by_weight = integer("bed/bonds_broken_by_weight");
  bed.from_cache = true;
  bed.cache_key = key.hash;
  return bed;
}

}  // namespace saltus::solver
