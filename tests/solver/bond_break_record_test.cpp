// Broken bonds are recorded one by one (docs/results.md "Broken bonds", P7 of
// docs/validation-splash.md): the two grains, the bond's midpoint, the time and the mode;
// recording reads the state and leaves the trajectory bit for bit.
#include <cmath>
#include <cstdint>
#include <vector>

#include <gtest/gtest.h>
#include <nlohmann/json.hpp>

#include "solver/config/job_config.hpp"
#include "solver/dem/dem_system.hpp"
#include "solver/scenes/scene_runner.hpp"

namespace saltus::solver {
namespace {

constexpr double kRadius = 100e-6, kDensity = 910.0, kStrength = 1e-6;

// Grain 0 is fixed; grain 1 starts touching it along +z (tests/solver/bond_test.cpp).
DemSystem bonded_pair(double initial_overlap) {
  Particles p;
  p.add({1e-3, 1e-3, 1e-3}, kRadius, kDensity, kFixed);
  p.add({1e-3, 1e-3, 1e-3 + 2 * kRadius - initial_overlap}, kRadius, kDensity);
  DemSettings s;
  s.box = {2e-3, 2e-3, false};
  s.stiffness.youngs_modulus = 1e7;
  s.restitution = 0.9;
  s.cohesion = kStrength;
  s.gravity = 0.0;
  s.time_step = 1e-7;
  s.threads = 1;
  DemSystem system(std::move(p), s);
  EXPECT_EQ(system.install_bonds(0.0), 1);
  system.refresh_forces();
  system.record_bond_breaks(true);
  return system;
}

// Drives grain 1 kinematically until the bond breaks; returns grain 1's centre at the
// force pass that broke it (after the step's drift, before the driving resets it).
Vec3 drive_until_break(DemSystem& system, const Vec3& velocity) {
  for (int s = 0; s < 200000; ++s) {
    auto& p = system.particles();
    const Vec3 start = p.position[1];
    system.step();
    const Vec3 at_pass = p.position[1];
    p.position[1] = start + system.time_step() * velocity;
    p.velocity[1] = velocity;
    p.angular_velocity[1] = {};
    if (system.bonds().intact == 0) return at_pass;
  }
  ADD_FAILURE() << "the bond never broke";
  return {};
}

TEST(BondBreakRecord, APairPulledApartRecordsExactlyOneTensileBreak) {
  DemSystem system = bonded_pair(0.0);
  const Vec3 mover = drive_until_break(system, {0, 0, 1e-5});
  const double broke_at = system.time();
  // Some steps after the break: nothing more is recorded.
  for (int s = 0; s < 100; ++s) system.step();
  const std::vector<BondBreakRecord> breaks = system.take_bond_breaks();
  ASSERT_EQ(breaks.size(), 1u);
  EXPECT_EQ(breaks[0].first, 0u);
  EXPECT_EQ(breaks[0].second, 1u);
  EXPECT_EQ(breaks[0].mode, BondBreak::kTension);
  EXPECT_DOUBLE_EQ(breaks[0].time, broke_at);
  const Vec3 midpoint = 0.5 * (system.particles().position[0] + mover);
  EXPECT_NEAR(norm(breaks[0].position - midpoint), 0.0, 1e-12);
  EXPECT_EQ(system.bonds().broken_tension, 1);
  EXPECT_TRUE(system.take_bond_breaks().empty()) << "taken records are cleared";
}

TEST(BondBreakRecord, APairShearedRecordsOneShearBreak) {
  DemSystem system = bonded_pair(1e-8);
  drive_until_break(system, {1e-4, 0, 0});
  const double broke_at = system.time();
  const std::vector<BondBreakRecord> breaks = system.take_bond_breaks();
  ASSERT_EQ(breaks.size(), 1u);
  EXPECT_EQ(breaks[0].mode, BondBreak::kShear);
  EXPECT_DOUBLE_EQ(breaks[0].time, broke_at);
}

TEST(BondBreakRecord, NothingIsRecordedUnlessAsked) {
  DemSystem system = bonded_pair(0.0);
  system.record_bond_breaks(false);
  drive_until_break(system, {0, 0, 1e-5});
  EXPECT_TRUE(system.take_bond_breaks().empty());
  EXPECT_EQ(system.bonds().broken_tension, 1);
}

// A bonded block of 4 x 4 x 3 grains (simple cubic, touching) struck by a fast grain, from
// the same state with the record and without, on two threads: every grain ends where it
// did, bit for bit, and the record holds every break the counters count.
DemSystem struck_block(bool record) {
  Particles p;
  const double d = 2 * kRadius;
  for (int k = 0; k < 3; ++k)
    for (int j = 0; j < 4; ++j)
      for (int i = 0; i < 4; ++i)
        p.add({(i + 0.5) * d, (j + 0.5) * d, (k + 0.5) * d}, kRadius, kDensity, k == 0 ? kFixed : 0);
  p.add({2 * d, 2 * d, 3.5 * d + 1e-6}, kRadius, kDensity);
  p.velocity.back() = {0.3, 0.1, -2.0};
  DemSettings s;
  s.box = {8 * d, 8 * d, false};
  s.stiffness.youngs_modulus = 1e7;
  s.restitution = 0.5;
  s.cohesion = 1e-5;
  s.gravity = 9.81;
  s.time_step = 5e-8;
  s.threads = 2;
  s.parallel_min_pairs = 1;
  s.parallel_min_grains = 1;
  DemSystem system(std::move(p), s);
  EXPECT_GT(system.install_bonds(1e-12), 40);
  system.refresh_forces();
  system.record_bond_breaks(record);
  return system;
}

TEST(BondBreakRecord, RecordingLeavesTheTrajectoryBitForBit) {
  DemSystem on = struck_block(true), off = struck_block(false);
  for (int s = 0; s < 4000; ++s) {
    on.step();
    off.step();
  }
  const auto& a = on.particles();
  const auto& b = off.particles();
  for (std::size_t i = 0; i < a.size(); ++i) {
    EXPECT_EQ(a.position[i].x, b.position[i].x) << i;
    EXPECT_EQ(a.position[i].y, b.position[i].y) << i;
    EXPECT_EQ(a.position[i].z, b.position[i].z) << i;
    EXPECT_EQ(a.velocity[i].z, b.velocity[i].z) << i;
  }
  const BondCounts counts = on.bonds();
  ASSERT_GT(counts.broken_tension + counts.broken_shear, 0) << "nothing broke: nothing checked";
  EXPECT_EQ(counts.broken_tension, off.bonds().broken_tension);
  EXPECT_EQ(counts.broken_shear, off.bonds().broken_shear);
  const auto breaks = on.take_bond_breaks();
  std::int64_t tension = 0, shear = 0;
  for (const auto& r : breaks) {
    EXPECT_LT(r.first, r.second);
    tension += r.mode == BondBreak::kTension;
    shear += r.mode == BondBreak::kShear;
  }
  EXPECT_EQ(tension, counts.broken_tension);
  EXPECT_EQ(shear, counts.broken_shear);
}

// A small cohesive splash: the rows the scene sends hold every break its summary counts,
// and every ejectum is classed by whether it lost a bond.
TEST(BondBreakRecord, ASplashSendsEveryBreakItsSummaryCounts) {
  JobConfig c = default_job_config(Scene::kSplash);
  c.bed.length = 10 * c.material.diameter_mean;
  c.bed.width = 10 * c.material.diameter_mean;
  c.bed.height = 5 * c.material.diameter_mean;
  c.material.cohesion = 1e-4;
  c.realizations = 2;
  c.numerics.threads = 2;
  c.numerics.duration = 0.004;
  validate(c);
  struct Sink final : OutputSink {
    std::vector<BondBreakRow> breaks;
    std::vector<SplashGrainRow> grains;
    void begin(const RunDescription&) override {}
    void frame(std::int64_t, double, const Particles&, const std::vector<std::int32_t>&) override {}
    void observables(const ObservableRow&) override {}
    void splash(const std::vector<SplashGrainRow>& g, const std::vector<ReboundRow>&) override {
      grains.insert(grains.end(), g.begin(), g.end());
    }
    void bond_breaks(const std::vector<BondBreakRow>& b) override {
      breaks.insert(breaks.end(), b.begin(), b.end());
    }
    void flush() override {}
    void finish(const nlohmann::json&) override {}
  };
  Sink with_sink;
  RunContext recorded;
  recorded.sink = &with_sink;
  const nlohmann::json a = run_scene(c, recorded);

  const double n = 2.0;
  std::int64_t tension = 0, shear = 0;
  for (const auto& r : with_sink.breaks) {
    EXPECT_LT(r.first, r.second);
    EXPECT_TRUE(r.realization == 0 || r.realization == 1);
    EXPECT_GT(r.time, 0.0);
    EXPECT_LE(r.time, c.numerics.duration + 1e-12);
    tension += r.mode == 1;
    shear += r.mode == 2;
  }
  ASSERT_GT(tension + shear, 0) << "the impact broke no bond: the check checks nothing";
  EXPECT_DOUBLE_EQ(static_cast<double>(tension) / n, a.at("bonds_broken").at("tension").get<double>());
  EXPECT_DOUBLE_EQ(static_cast<double>(shear) / n, a.at("bonds_broken").at("shear").get<double>());
  const auto& correlation = a.at("bond_break_correlation");
  EXPECT_EQ(correlation.at("ejecta_that_lost_a_bond").at("count").get<std::size_t>() +
                correlation.at("ejecta_that_lost_no_bond").at("count").get<std::size_t>(),
            with_sink.grains.size());
  EXPECT_LE(correlation.at("near_impact").at("mean").get<double>(),
            static_cast<double>(tension + shear) / n);
}

}  // namespace
}  // namespace saltus::solver
