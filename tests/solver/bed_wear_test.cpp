// Bed wear (bed_wear.hpp, calibration.wear_impacts): a settled bed struck by a series of
// unrecorded impacts before a calibration records its own.
#include <cmath>
#include <cstdint>
#include <numbers>
#include <string>

#include <gtest/gtest.h>
#include <nlohmann/json.hpp>

#include "solver/scenes/bed_cache.hpp"
#include "solver/scenes/bed_scene.hpp"
#include "solver/scenes/bed_wear.hpp"
#include "solver/core/errors.hpp"
#include "solver/config/job_config.hpp"
#include "solver/scenes/scene_runner.hpp"
#include "solver/splash/splash_function.hpp"

namespace saltus::solver {
namespace {

// A small bed (12 x 10 x 8 <d>): a few seconds a bed.
JobConfig small_calibration() {
  JobConfig c = default_job_config(Scene::kSplashCalibration);
  c.bed.length = 12 * c.material.diameter_mean;
  c.bed.width = 10 * c.material.diameter_mean;
  c.bed.height = 8 * c.material.diameter_mean;
  c.numerics.threads = 1;
  return c;
}

// The wear impactors stay in the bed, which comes to rest again, higher by about the
// volume they brought; nothing is lost, nothing is left flying.
TEST(BedWear, TheImpactorsJoinABedAtRest) {
  JobConfig c = small_calibration();
  validate(c);
  const SettledBed settled = build_settled_bed(c, 1);
  const BedWear wear{12, 0.4, 21.0};
  const SettledBed worn = build_worn_bed(c, wear, 1);
  const auto& p = worn.system->particles();
  ASSERT_EQ(p.size(), settled.system->particles().size() + 12);
  EXPECT_FALSE(worn.from_cache);
  const double d = c.material.diameter_mean, g = c.gravity;
  // The relaxation's last window, as a settled bed's: a few marginal grains of a rolling
  // deposit creep on, so the bound is 1e-5 <m> g <d> (the settled bed's target is 1e-6).
  EXPECT_LT(worn.kinetic_energy_per_grain, 1e-5 * worn.mean_grain_mass * g * d)
      << "settled bed: " << settled.kinetic_energy_per_grain;
  for (std::size_t i = 0; i < p.size(); ++i) {
    ASSERT_TRUE(std::isfinite(p.position[i].z)) << i;
    EXPECT_EQ(norm2(p.velocity[i]), 0.0) << i;  // relaxed and quenched, as a settled bed
    EXPECT_GT(p.position[i].z, 0.0) << i;
    EXPECT_LT(p.position[i].z, worn.height + 3 * d) << "grain " << i << " left in the air";
  }
  // 12 grains of <d> over the bed's area at its solid fraction raise h by ~0.09 <d>.
  const double solid = 1.0 - worn.porosity;
  const double rise = 12 * (std::numbers::pi / 6) * d * d * d / (c.bed.length * c.bed.width * solid);
  EXPECT_GT(worn.height - settled.height, 0.3 * rise);
  EXPECT_LT(worn.height - settled.height, 3.0 * rise);
  EXPECT_NEAR(worn.porosity, settled.porosity, 0.03);
}

// A weak bonded bed collapses under its own weight (bed_scene.hpp) and its wear breaks more:
// when the worn bed is ready every free grain rests on something. Before, the relaxation
// after the wear stopped falling grains in mid-air, and every calibration impact counted
// those above the lift-off line as ejecta at one time step of gravity's speed
// (docs/validation-splash.md, "Weak beds and their own weight").
TEST(BedWear, AWornWeakBedHasNoGrainLeftInTheAir) {
  JobConfig c = small_calibration();
  c.material.cohesion = 1e-6;
  validate(c);
  const SettledBed worn = build_worn_bed(c, BedWear{4, 0.5, 30.0}, 1);
  DemSystem& system = *worn.system;
  system.refresh_forces();
  const auto& p = system.particles();
  int in_the_air = 0;
  for (std::size_t i = 0; i < p.size(); ++i) in_the_air += !p.is_fixed(i) && system.contact_count()[i] == 0;
  EXPECT_EQ(in_the_air, 0);
  // Nothing falls or breaks on: 1 ms later no bond has broken and no grain has moved by more
  // than a few hundredths of <d> (marginal grains creep and rattle, as on a settled bed; a
  // grain hanging in the air falls 0.1 <d> in 2 ms).
  const std::vector<Vec3> before = p.position;
  const std::int64_t bonds = system.bonds().intact;
  system.run(static_cast<std::int64_t>(2e-3 / system.time_step()));
  EXPECT_EQ(system.bonds().intact, bonds);
  double fell = 0.0;
  for (std::size_t i = 0; i < p.size(); ++i) fell = std::max(fell, before[i].z - p.position[i].z);
  EXPECT_LT(fell, 0.05 * c.material.diameter_mean);
}

// A cohesive bed whose bonds are all gone when its wear ends is still a cohesive bed: its
// eta_f (the paper's eq. 5) uses the grains' normal stiffness, not that of the bonds that
// remain, so it stays finite and > 0, as a splash function's table requires. The settled bed
// comes from the cache with its bonds cleared, so that even one gentle wear impact leaves
// none (a real weak bed loses them all under stronger wear, e.g. 10 impacts at 3.1 m/s on
// F_phi = 1e-7 N).
TEST(BedWear, ABedThatLostEveryBondKeepsItsStiffnessForEtaF) {
  JobConfig c = small_calibration();
  c.material.cohesion = 1e-4;
  validate(c);
  SettledBed settled = build_settled_bed(c, 1);
  ASSERT_GT(settled.bonds, 0);
  const double stiffness = settled.mean_bond_stiffness;
  ASSERT_GT(stiffness, 0.0);
  settled.system->clear_bonds();
  settled.bonds = 0;
  MemoryBedCache cache;
  const BedCacheKey key = bed_cache_key(c);
  cache.store(key.hash, settled_bed_to_state(settled, key));
  const SettledBed worn = build_worn_bed(c, BedWear{1, 0.4, 21.0}, 1, {}, &cache);
  ASSERT_EQ(worn.bonds, 0);
  EXPECT_EQ(worn.mean_bond_stiffness, stiffness);
}

// No wear is the settled bed itself; the worn bed has its own cache entry, and a worn bed
// from the cache is the one built (the same grains, bit for bit), so a calibration's table
// does not depend on whether its beds were built or restored.
TEST(BedWear, AWornBedFromTheCacheIsTheOneBuilt) {
  JobConfig c = small_calibration();
  validate(c);
  MemoryBedCache cache;
  const SettledBed settled = build_worn_bed(c, BedWear{0, 0.4, 21.0}, 1, {}, &cache);
  EXPECT_EQ(settled.cache_key, bed_cache_key(c).hash);
  const BedWear wear{6, 0.5, 30.0};
  const SettledBed built = build_worn_bed(c, wear, 1, {}, &cache);
  const SettledBed restored = build_worn_bed(c, wear, 1, {}, &cache);
  EXPECT_FALSE(built.from_cache);
  EXPECT_TRUE(restored.from_cache);
  EXPECT_NE(built.cache_key, settled.cache_key);
  EXPECT_EQ(built.cache_key, restored.cache_key);
  const auto &a = built.system->particles(), &b = restored.system->particles();
  ASSERT_EQ(a.size(), b.size());
  for (std::size_t i = 0; i < a.size(); ++i) {
    EXPECT_EQ(a.position[i].x, b.position[i].x) << i;
    EXPECT_EQ(a.position[i].z, b.position[i].z) << i;
  }
  EXPECT_EQ(built.height, restored.height);
  // Another wear is another bed.
  const SettledBed other = build_worn_bed(c, BedWear{6, 0.5, 40.0}, 1, {}, &cache);
  EXPECT_FALSE(other.from_cache);
  EXPECT_NE(other.cache_key, built.cache_key);
}

// The reason for the option: impacts knock the loosest surface grains off or settle them,
// so a worn bed ejects fewer grains per impact (on the default bed, 50 impacts of 0.4 m/s
// halve the ejecta at 0.25-0.5 m/s; docs/model.md). Same beds, same impact points.
TEST(BedWear, AWornBedEjectsFewerGrains) {
  auto ejecta = [](int wear_impacts) {
    JobConfig c = small_calibration();
    c.calibration.speeds = {0.5};
    c.calibration.angles_deg = {30.0};
    c.calibration.beds = 2;
    c.calibration.wear_impacts = wear_impacts;
    c.realizations = 12;
    c.numerics.threads = 2;
    validate(c);
    RunContext context;
    const nlohmann::json s = run_scene(c, context);
    const SplashCalibration table = splash_calibration_from_json(s.at("calibration"));
    std::size_t n = 0;
    for (const SplashImpactRecord& row : table.impacts) n += row.ejecta.size();
    EXPECT_EQ(table.impacts.size(), 12u);
    if (wear_impacts > 0) {
      EXPECT_NE(table.source.find("worn by " + std::to_string(wear_impacts) + " impacts"),
                std::string::npos)
          << table.source;
    }
    return n;
  };
  const std::size_t fresh = ejecta(0), worn = ejecta(24);
  EXPECT_GT(fresh, 0u);
  EXPECT_LT(worn, fresh);
}

TEST(BedWear, BadWearIsRefusedWithItsField) {
  auto error_of = [](const nlohmann::json& calibration) {
    try {
      job_config_from_json({{"scene", "splash_calibration"}, {"calibration", calibration}});
    } catch (const ConfigError& e) {
      return std::string(e.what());
    }
    return std::string();
  };
  EXPECT_NE(error_of({{"wear_impacts", -1}}).find("/calibration/wear_impacts"), std::string::npos);
  EXPECT_NE(error_of({{"wear_impacts", 2.5}}).find("/calibration/wear_impacts"), std::string::npos);
  EXPECT_NE(error_of({{"wear_speed", 0}}).find("/calibration/wear_speed"), std::string::npos);
  EXPECT_NE(error_of({{"wear_angle_deg", 95}}).find("/calibration/wear_angle_deg"),
            std::string::npos);
  EXPECT_EQ(error_of({{"wear_impacts", 50}, {"wear_speed", 0.4}, {"wear_angle_deg", 21}}), "");
  JobConfig c = small_calibration();
  EXPECT_THROW(build_worn_bed(c, BedWear{1, -0.4, 21.0}, 1), ConfigError);
}

}  // namespace
}  // namespace saltus::solver
