// Settled-bed cache (solver/scenes/bed_cache.hpp, dem_state.hpp): the key changes with what makes
// the bed and with nothing else, a restored bed steps bit for bit like the one it was saved
// from, and a splash on a cached bed reports what it reports on a fresh one.
#include "solver/scenes/bed_cache.hpp"

#include <bit>
#include <cstdint>
#include <functional>
#include <map>
#include <memory>
#include <string>
#include <vector>

#include <gtest/gtest.h>

#include "solver/scenes/bed_scene.hpp"
#include "solver/dem/dem_state.hpp"
#include "solver/scenes/scene_runner.hpp"
#include "solver/scenes/scene_setup.hpp"
#include "solver/core/sha256.hpp"

namespace saltus::solver {
namespace {

// A small cohesive bed: ~200 grains.
JobConfig small_bed(Scene scene = Scene::kSplash) {
  JobConfig c = default_job_config(scene);
  const double d = c.material.diameter_mean;
  c.material.cohesion = 1e-4;  // a bed that stands on its bonds (bed_scene.hpp)
  c.bed.length = 7 * d;
  c.bed.width = 6 * d;
  c.bed.height = 4 * d;
  return c;
}

// Settled once for the tests that only read it (settling is the slow part).
const SettledBed& shared_bed() {
  static const SettledBed bed = build_settled_bed(small_bed(), 2);
  return bed;
}

SettledBed copy_of(const SettledBed& bed) {
  SettledBed copy;
  copy.system = std::make_unique<DemSystem>(*bed.system);
  copy.porosity = bed.porosity;
  copy.height = bed.height;
  copy.coordination_number = bed.coordination_number;
  copy.bonds = bed.bonds;
  copy.settle_steps = bed.settle_steps;
  copy.kinetic_energy_per_grain = bed.kinetic_energy_per_grain;
  copy.sticking_fraction = bed.sticking_fraction;
  copy.mean_grain_mass = bed.mean_grain_mass;
  copy.mean_bond_stiffness = bed.mean_bond_stiffness;
  return copy;
}

class MemoryBedCache final : public BedCache {
 public:
  std::optional<SolverState> load(const std::string& key) override {
    ++loads;
    const auto it = entries.find(key);
    if (it == entries.end()) return std::nullopt;
    return it->second;
  }
  void store(const std::string& key, const SolverState& state) override {
    ++stores;
    entries[key] = state;
  }
  std::map<std::string, SolverState> entries;
  int loads = 0, stores = 0;
};

// Arrays equal bit for bit (NaN payloads and signed zeros included).
void expect_same_state(const SolverState& a, const SolverState& b) {
  EXPECT_EQ(a.header, b.header);
  ASSERT_EQ(a.integers, b.integers);
  ASSERT_EQ(a.reals.size(), b.reals.size());
  for (const auto& [name, values] : a.reals) {
    const auto it = b.reals.find(name);
    ASSERT_NE(it, b.reals.end()) << name;
    ASSERT_EQ(values.size(), it->second.size()) << name;
    for (std::size_t i = 0; i < values.size(); ++i)
      ASSERT_EQ(std::bit_cast<std::uint64_t>(values[i]),
                std::bit_cast<std::uint64_t>(it->second[i]))
          << name << "[" << i << "]";
  }
}

SolverState dem_state(const DemSystem& system) {
  SolverState s;
  save_dem_state(system, s);
  return s;
}

DemSettings bed_settings(const JobConfig& c, int threads) {
  return dem_settings(c, {c.bed.length, c.bed.width, true}, threads);
}

// What the splash scene does to a settled bed: add a grain that strikes it, rebuild, step.
// Steps for 0.3 ms: the grain strikes after about 0.1 ms.
void strike_and_step(DemSystem& system, const JobConfig& c, double surface) {
  const std::size_t i = system.add_particle(
      {0.3 * c.bed.length, 0.5 * c.bed.width, surface + 1.5 * c.impactor.diameter},
      0.5 * c.impactor.diameter, c.material.density, kImpactor);
  system.particles().velocity[i] = {1.5, 0.0, -1.5};
  system.rebuild_neighbors();
  system.refresh_forces();
  system.run(static_cast<std::int64_t>(3e-4 / system.time_step()));
}

TEST(Sha256, MatchesTheFips180Examples) {
  EXPECT_EQ(sha256_hex(""), "e3b0c44298fc1c149afbf4c8996fb92427ae41e4649b934ca495991b7852b855");
  EXPECT_EQ(sha256_hex("abc"), "ba7816bf8f01cfea414140de5dae2223b00361a396177a9cb410ff61f20015ad");
  // 56 bytes: the padding spills into a second block.
  EXPECT_EQ(sha256_hex("abcdbcdecdefdefgefghfghighijhijkijkljklmklmnlmnomnopnopq"),
            "248d6a61d20638b8e5c026930c3e6039a33ce45964ff2167f6ecedd419db06c1");
  EXPECT_EQ(sha256_hex(std::string(1000000, 'a')),
            "cdc76e5c9914fb9281a1c7e284d73e67f1809a48a497200e046d39ccc7112cd0");
}

constexpr double kSmallImpactor = 0.1;  // x <d>

TEST(BedCacheKey, ChangesWithEveryFieldThatMakesTheBed) {
  const JobConfig base = small_bed();
  JobConfig small_impactor = base;
  small_impactor.impactor.diameter = kSmallImpactor * base.material.diameter_mean;
  ASSERT_NE(bed_settings(small_impactor, 1).time_step, bed_settings(base, 1).time_step);
  const std::string key = bed_cache_key(base).hash;
  ASSERT_EQ(key.size(), 64u);
  const std::vector<std::pair<const char*, std::function<void(JobConfig&)>>> changes = {
      {"material.density", [](JobConfig& c) { c.material.density *= 1.01; }},
      {"material.diameter_mean", [](JobConfig& c) { c.material.diameter_mean *= 1.01; }},
      {"material.diameter_std", [](JobConfig& c) { c.material.diameter_std *= 1.01; }},
      {"material.youngs_modulus", [](JobConfig& c) { c.material.youngs_modulus *= 1.01; }},
      {"material.stiffness_ratio", [](JobConfig& c) { c.material.stiffness_ratio = 3.0; }},
      {"material.friction", [](JobConfig& c) { c.material.friction = 0.4; }},
      {"material.restitution", [](JobConfig& c) { c.material.restitution = 0.8; }},
      {"material.cohesion", [](JobConfig& c) { c.material.cohesion = 2e-6; }},
      {"bed.length", [](JobConfig& c) { c.bed.length *= 1.5; }},
      {"bed.width", [](JobConfig& c) { c.bed.width *= 1.5; }},
      {"bed.height", [](JobConfig& c) { c.bed.height *= 1.5; }},
      {"bed.porosity", [](JobConfig& c) { c.bed.porosity = 0.55; }},
      {"bed.bottom", [](JobConfig& c) { c.bed.bottom = BedBottom::kWall; }},
      {"bed.surface", [](JobConfig& c) { c.bed.surface = BedTop::kLevelled; }},
      {"gravity", [](JobConfig& c) { c.gravity = 9.80; }},
      {"seed", [](JobConfig& c) { c.seed = 2; }},
      {"numerics.contact_steps", [](JobConfig& c) { c.numerics.contact_steps = 30; }},
      {"numerics.time_step", [](JobConfig& c) { c.numerics.time_step = 1e-7; }},
      // Only through the time step: a small enough impactor has the shortest contact.
      {"impactor.diameter (automatic time step)",
       [](JobConfig& c) { c.impactor.diameter = kSmallImpactor * c.material.diameter_mean; }},
  };
  for (const auto& [field, change] : changes) {
    JobConfig c = base;
    change(c);
    EXPECT_NE(bed_cache_key(c).hash, key) << field;
  }
}

TEST(BedCacheKey, IgnoresWhatOnlyTheSceneAfterTheBedReads) {
  const JobConfig base = small_bed();
  const std::string key = bed_cache_key(base).hash;
  const std::vector<std::pair<const char*, std::function<void(JobConfig&)>>> changes = {
      {"name", [](JobConfig& c) { c.name = "another"; }},
      {"scene bed", [](JobConfig& c) { c.scene = Scene::kBed; }},
      {"scene saltation", [](JobConfig& c) { c.scene = Scene::kSaltation; }},
      {"realizations", [](JobConfig& c) { c.realizations = 8; }},
      {"impactor.speed", [](JobConfig& c) { c.impactor.speed = 1.0; }},
      {"impactor.angle_deg", [](JobConfig& c) { c.impactor.angle_deg = 12.0; }},
      {"collision.speed", [](JobConfig& c) { c.collision.speed = 2.0; }},
      {"wind.shear_velocity", [](JobConfig& c) { c.wind.shear_velocity = 0.4; }},
      {"bed_model", [](JobConfig& c) { c.bed_model = BedModel::kSplashFunction; }},
      {"calibration.speeds",
       [](JobConfig& c) {
         c.calibration.speeds = {1.0, 2.0};
       }},
      {"scene splash_calibration", [](JobConfig& c) { c.scene = Scene::kSplashCalibration; }},
      {"numerics.duration", [](JobConfig& c) { c.numerics.duration = 1.0; }},
      {"numerics.output_interval", [](JobConfig& c) { c.numerics.output_interval = 5e-4; }},
      {"numerics.wind_interval", [](JobConfig& c) { c.numerics.wind_interval = 5e-4; }},
      {"numerics.checkpoint_interval", [](JobConfig& c) { c.numerics.checkpoint_interval = 0.01; }},
      {"numerics.threads", [](JobConfig& c) { c.numerics.threads = 1; }},
      {"numerics.active_set", [](JobConfig& c) { c.numerics.active_set = false; }},
      {"numerics.multirate", [](JobConfig& c) { c.numerics.multirate = true; }},
      {"numerics.multirate_max_ratio", [](JobConfig& c) { c.numerics.multirate_max_ratio = 7; }},
      {"output.snapshots", [](JobConfig& c) { c.output.snapshots = false; }},
      {"output.snapshot_interval", [](JobConfig& c) { c.output.snapshot_interval = 0.01; }},
      // An explicit step equal to the automatic one settles the same bed.
      {"numerics.time_step = automatic",
       [](JobConfig& c) { c.numerics.time_step = bed_settings(c, 1).time_step; }},
  };
  for (const auto& [field, change] : changes) {
    JobConfig c = base;
    change(c);
    EXPECT_EQ(bed_cache_key(c).hash, key) << field;
  }
  // With an explicit time step the impactor no longer enters at all.
  JobConfig fixed = base;
  fixed.numerics.time_step = 2e-7;
  JobConfig small_impactor = fixed;
  small_impactor.impactor.diameter = 0.5 * fixed.material.diameter_mean;
  EXPECT_EQ(bed_cache_key(small_impactor).hash, bed_cache_key(fixed).hash);
}

TEST(BedCache, SettledBedIsBitIdenticalForAnyThreadCount) {
  // Why numerics.threads is not part of the key.
  const JobConfig c = small_bed();
  const SettledBed one = build_settled_bed(c, 1);
  expect_same_state(settled_bed_to_state(one, bed_cache_key(c)),
                    settled_bed_to_state(shared_bed(), bed_cache_key(c)));
}

TEST(BedCache, RestoredBedStepsBitForBitLikeTheFreshOne) {
  const JobConfig c = small_bed();
  const BedCacheKey key = bed_cache_key(c);
  SettledBed fresh = copy_of(shared_bed());
  ASSERT_GT(fresh.bonds, 0);
  const SolverState saved = settled_bed_to_state(fresh, key);
  SettledBed restored = settled_bed_from_state(saved, bed_settings(c, 2), key);
  EXPECT_TRUE(restored.from_cache);
  EXPECT_EQ(restored.cache_key, key.hash);
  expect_same_state(settled_bed_to_state(restored, key), saved);
  EXPECT_EQ(restored.bonds, fresh.bonds);
  EXPECT_EQ(restored.system->bonds().intact, fresh.system->bonds().intact);

  const std::int64_t intact_before = fresh.system->bonds().intact;
  strike_and_step(*fresh.system, c, fresh.height);
  strike_and_step(*restored.system, c, restored.height);
  // The strike moved grains and broke bonds: the equality below is not that of a bed at rest.
  EXPECT_GT(fresh.system->particles().kinetic_energy(), 0.0);
  EXPECT_LT(fresh.system->bonds().intact, intact_before);
  expect_same_state(dem_state(*restored.system), dem_state(*fresh.system));
}

TEST(BedCache, RefusesAnEntryOfAnotherBed) {
  const JobConfig c = small_bed();
  const SolverState saved = settled_bed_to_state(shared_bed(), bed_cache_key(c));
  JobConfig other = c;
  other.seed = 7;
  EXPECT_THROW(settled_bed_from_state(saved, bed_settings(c, 2), bed_cache_key(other)),
               std::invalid_argument);
  SolverState truncated = saved;
  truncated.reals["dem/position"].pop_back();
  EXPECT_THROW(settled_bed_from_state(truncated, bed_settings(c, 2), bed_cache_key(c)),
               std::invalid_argument);
  SolverState bad_pair = saved;
  bad_pair.integers["dem/pair_second"][0] = 1 << 30;
  EXPECT_THROW(settled_bed_from_state(bad_pair, bed_settings(c, 2), bed_cache_key(c)),
               std::invalid_argument);
  SolverState old_recipe = saved;
  old_recipe.header["recipe"] = kBedRecipeVersion - 1;
  EXPECT_THROW(settled_bed_from_state(old_recipe, bed_settings(c, 2), bed_cache_key(c)),
               std::invalid_argument);
}

TEST(BedCache, BuildStoresOnAMissAndRestoresOnAHit) {
  const JobConfig c = small_bed();
  MemoryBedCache cache;
  const SettledBed first = build_settled_bed(c, 2, {}, &cache);
  EXPECT_FALSE(first.from_cache);
  EXPECT_EQ(cache.stores, 1);
  ASSERT_EQ(cache.entries.count(bed_cache_key(c).hash), 1u);
  double last_progress = 0.0;
  const SettledBed second = build_settled_bed(
      c, 2, [&](double f) { last_progress = f; }, &cache);
  EXPECT_TRUE(second.from_cache);
  EXPECT_EQ(cache.stores, 1);
  EXPECT_EQ(last_progress, 1.0);
  EXPECT_EQ(second.porosity, first.porosity);
  EXPECT_EQ(second.height, first.height);
  EXPECT_EQ(second.settle_steps, first.settle_steps);

  // An unusable entry is a miss: the bed is built again and replaces it.
  cache.entries.begin()->second.reals.erase("dem/velocity");
  const SettledBed third = build_settled_bed(c, 2, {}, &cache);
  EXPECT_FALSE(third.from_cache);
  EXPECT_EQ(cache.stores, 2);
  EXPECT_TRUE(build_settled_bed(c, 2, {}, &cache).from_cache);
}

// The summary without what depends on wall time and on where the bed came from.
nlohmann::json comparable(nlohmann::json s) {
  for (const char* wall : {"wall_seconds", "particle_steps_per_second", "bed_from_cache"})
    s.erase(wall);
  s["bed"].erase("seconds");
  return s;
}

TEST(BedCache, SplashOnACachedBedGivesTheSameSummary) {
  JobConfig c = small_bed();
  c.realizations = 2;
  c.numerics.duration = 0.002;
  c.output.snapshots = false;
  MemoryBedCache cache;
  RunContext fresh_run;
  fresh_run.bed_cache = &cache;
  fresh_run.threads = 2;
  const nlohmann::json fresh = run_scene(c, fresh_run);
  RunContext cached_run;
  cached_run.bed_cache = &cache;
  cached_run.threads = 1;  // another thread count, the same bed and result
  const nlohmann::json cached = run_scene(c, cached_run);
  EXPECT_FALSE(fresh["bed_from_cache"].get<bool>());
  EXPECT_TRUE(cached["bed_from_cache"].get<bool>());
  EXPECT_EQ(cached["bed_cache_key"], bed_cache_key(c).hash);
  EXPECT_GT(fresh["splashed_count"]["mean"].get<double>() +
                fresh["bonds_broken"]["tension"].get<double>(),
            0.0);  // the impacts did something
  EXPECT_EQ(comparable(cached), comparable(fresh));
}

}  // namespace
}  // namespace saltus::solver
