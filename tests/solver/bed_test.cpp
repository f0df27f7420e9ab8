// Bed generation (docs/model.md §10): porosity, reproducibility, a settled bed stays.
#include <algorithm>
#include <limits>

#include <gtest/gtest.h>

#include "solver/bed/bed_builder.hpp"
#include "solver/scenes/bed_scene.hpp"

namespace saltus::solver {
namespace {

JobConfig bed_config(double cohesion, double length_d = 20, double width_d = 10,
                     double height_d = 12) {
  JobConfig c = default_job_config(Scene::kBed);
  const double d = c.material.diameter_mean;
  c.material.cohesion = cohesion;
  c.bed.length = length_d * d;
  c.bed.width = width_d * d;
  c.bed.height = height_d * d;
  return c;
}

// F_phi = 1e-4 N is the weakest decade of the paper's range whose bed stands under its own
// weight (the test below and docs/validation-splash.md, "Weak beds and their own weight").
TEST(Bed, CohesiveBedReachesThePapersPorosity) {
  const SettledBed bed = build_settled_bed(bed_config(1e-4), 2);
  EXPECT_GE(bed.porosity, 0.55);
  EXPECT_LE(bed.porosity, 0.65);
  // Deposited to 12 <d>; freed to spin, the surface's single-bonded grains fold down on
  // their bonds and the measured surface sinks to ~10.4 <d>.
  EXPECT_NEAR(bed.height, 11 * 2e-4, 1.5 * 2e-4);
  EXPECT_GT(bed.bonds, static_cast<std::int64_t>(bed.system->particles().size()));
  EXPECT_GT(bed.coordination_number, 2.0);
  // About 1,500 grains in the paper's splash box (docs/model.md §10).
  EXPECT_NEAR(static_cast<double>(bed.system->particles().size()), 1500.0, 250.0);
  const double mgd = bed.mean_grain_mass * 9.81 * 2e-4;
  EXPECT_LT(bed.kinetic_energy_per_grain, 1e-6 * mgd);
  EXPECT_LE(static_cast<double>(bed.bonds_broken_by_weight), 1e-3 * static_cast<double>(bed.bonds));
}

// A grain in the air is falling, not resting: the relaxation lets it land. Quenched every
// window with the rest of the bed, it would hang where it was (it gains ½ m (g T)² a
// window, ~500 times the settled threshold, for ever).
TEST(Bed, RelaxationLetsAGrainInTheAirLandBeforeItStops) {
  const double d = 2e-4;
  Particles p;
  p.add({1e-3, 1e-3, 0.5 * d}, 0.5 * d, 910.0, 0);  // on the wall
  p.add({1.5e-3, 1e-3, 3.0 * d}, 0.5 * d, 910.0, 0);  // 2.5 <d> above it
  DemSettings s;
  s.box = {2e-3, 2e-3, true};
  s.stiffness.youngs_modulus = 1e7;
  s.time_step = 5e-8;
  s.friction = 0.5;
  s.gravity = 9.81;
  DemSystem system(std::move(p), s);
  system.refresh_forces();
  const double mgd = system.particles().mass[1] * 9.81 * d;
  const double energy =
      relax_quasi_statically(system, 1e-6 * mgd, std::numeric_limits<std::int64_t>::max());
  EXPECT_LT(energy, 1e-6 * mgd);
  EXPECT_GT(system.contact_count()[1], 0);
  EXPECT_NEAR(system.particles().position[1].z, 0.5 * d, 1e-3 * d);
}

// With spins free a contact bond carries no moment: the porosity-0.6 bed, bonded at
// F_phi = 1e-6 N (about 25 grain weights), folds and collapses under its own weight. It
// does so while the bed is made, not under the first impact, and it says so: most of its
// bonds broke by weight, it packs like the loose bed, and it then stands (no grain in the
// air, no bond breaking on).
TEST(Bed, AWeakBondedBedCollapsesUnderItsOwnWeightWhileItIsMade) {
  const SettledBed bed = build_settled_bed(bed_config(1e-6, 10, 10, 8), 2);
  const std::int64_t installed = bed.bonds + bed.bonds_broken_by_weight;
  EXPECT_GT(bed.bonds_broken_by_weight, 0.8 * static_cast<double>(installed));
  EXPECT_LT(bed.porosity, 0.5);
  DemSystem& system = *bed.system;
  system.refresh_forces();
  const auto& p = system.particles();
  for (std::size_t i = 0; i < p.size(); ++i) {
    if (!p.is_fixed(i)) {
      EXPECT_GT(system.contact_count()[i], 0) << "grain " << i << " in the air";
    }
  }
  const BondCounts before = system.bonds();
  system.run(static_cast<std::int64_t>(2e-3 / system.time_step()));
  EXPECT_EQ(system.bonds().intact, before.intact);
}

TEST(Bed, CohesionlessBedIsARandomLoosePacking) {
  // Without bonds a porosity of 0.6 cannot stand; rolling deposition gives ~0.42.
  const SettledBed bed = build_settled_bed(bed_config(0.0), 2);
  EXPECT_GE(bed.porosity, 0.36);
  EXPECT_LE(bed.porosity, 0.47);
  EXPECT_EQ(bed.bonds, 0);
  EXPECT_GT(bed.coordination_number, 4.0);
}

// The column tops of a deposit on a <d> grid: their mean and standard deviation (m).
std::pair<double, double> column_tops(const Particles& p, const PeriodicBox& box, double d) {
  const int nx = static_cast<int>(box.length / d), ny = static_cast<int>(box.width / d);
  std::vector<double> top(static_cast<std::size_t>(nx * ny), 0.0);
  for (std::size_t i = 0; i < p.size(); ++i) {
    const int cx = std::min(nx - 1, static_cast<int>(p.position[i].x / d));
    const int cy = std::min(ny - 1, static_cast<int>(p.position[i].y / d));
    double& t = top[static_cast<std::size_t>(cx * ny + cy)];
    t = std::max(t, p.position[i].z + p.radius[i]);
  }
  double mean = 0.0, var = 0.0;
  for (double t : top) mean += t;
  mean /= static_cast<double>(top.size());
  for (double t : top) var += (t - mean) * (t - mean);
  return {mean, std::sqrt(var / static_cast<double>(top.size()))};
}

// docs/model.md §10: a ruler at bed.height leaves no grain top above it and a flatter
// surface than the rolling deposit's free top.
TEST(Bed, LevelledSurfaceHasNoGrainAboveTheRulerAndIsFlatter) {
  const double d = 2e-4;
  BedRecipe r;
  r.box = {20 * d, 10 * d, false};
  r.height = 12 * d;
  r.std_diameter = 0.0;
  const Particles free_top = deposit_grains(r, 0.0);
  r.level_surface = true;
  const Particles levelled = deposit_grains(r, 0.0);
  double highest = 0.0;
  for (std::size_t i = 0; i < levelled.size(); ++i)
    highest = std::max(highest, levelled.position[i].z + levelled.radius[i]);
  EXPECT_LE(highest, r.height * (1 + 1e-12));
  const auto [free_mean, free_rough] = column_tops(free_top, r.box, d);
  const auto [level_mean, level_rough] = column_tops(levelled, r.box, d);
  EXPECT_LT(level_rough, 0.75 * free_rough) << free_rough / d << " " << level_rough / d;
  // Column tops sit between the ruler and one grain below it.
  EXPECT_LT(level_mean, r.height);
  EXPECT_GT(level_mean, r.height - d);
}

TEST(Bed, IsReproducibleFromTheSeed) {
  JobConfig c = bed_config(1e-6, 12, 10, 6);
  BedRecipe r;
  r.box = {c.bed.length, c.bed.width, false};
  r.height = c.bed.height;
  r.seed = 5;
  const Particles a = deposit_grains(r, 0.5), b = deposit_grains(r, 0.5);
  ASSERT_EQ(a.size(), b.size());
  for (std::size_t i = 0; i < a.size(); ++i) {
    ASSERT_EQ(a.position[i].x, b.position[i].x);
    ASSERT_EQ(a.position[i].z, b.position[i].z);
  }
  r.seed = 6;
  const Particles other = deposit_grains(r, 0.5);
  EXPECT_TRUE(other.size() != a.size() || other.position[10].x != a.position[10].x);
}

TEST(Bed, DepositedGrainsNeverOverlap) {
  BedRecipe r;
  const double d = 2e-4;
  r.box = {20 * d, 10 * d, false};
  r.height = 12 * d;
  for (double stick : {0.0, 0.5}) {
    const Particles p = deposit_grains(r, stick);
    double worst = 0.0;
    for (std::size_t i = 0; i < p.size(); ++i)
      for (std::size_t j = i + 1; j < p.size(); ++j)
        worst = std::max(worst, p.radius[i] + p.radius[j] -
                                    norm(r.box.separation(p.position[i], p.position[j])));
    EXPECT_LT(worst, 1e-9 * d);
  }
}

// Grains are stored in Morton order of <d> cells: grains next to each other in memory are
// next to each other in space (unsorted, in deposition order, two consecutive grains are
// 12 <d> apart on average in this 40x20 <d> box).
TEST(Bed, GrainsAreStoredInSpatialOrder) {
  BedRecipe r;
  const double d = r.mean_diameter;
  r.box = {40 * d, 20 * d, false};
  r.height = 8 * d;
  const Particles p = deposit_grains(r, 0.0);
  ASSERT_GT(p.size(), 1000u);
  double sum = 0.0;
  for (std::size_t i = 0; i + 1 < p.size(); ++i)
    sum += norm(r.box.separation(p.position[i], p.position[i + 1]));
  EXPECT_LT(sum / static_cast<double>(p.size() - 1), 2.0 * d);
  // Each 64-grain block spans a small patch of the bed.
  double span = 0.0;
  std::size_t blocks = 0;
  for (std::size_t b = 0; b + 64 <= p.size(); b += 64, ++blocks) {
    double worst = 0.0;
    for (std::size_t i = b; i < b + 64; ++i)
      worst = std::max(worst, norm(r.box.separation(p.position[b], p.position[i])));
    span += worst;
  }
  EXPECT_LT(span / static_cast<double>(blocks), 10.0 * d);  // 7.6 <d>; 21 <d> unsorted
}

}  // namespace
}  // namespace saltus::solver
