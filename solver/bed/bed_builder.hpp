// Bed generation (docs/model.md §10): grains of the truncated lognormal size distribution
// deposited one by one into the periodic box, on a fixed bottom layer or a wall, up to the
// target depth (bed_builder.cpp says how each kind of deposit is cut at the top).
//
// Deposition is geometric (no dynamics), which is what makes a bed cheap: each grain falls
// vertically at a random (x, y) until it touches the deposit, then either sticks there
// (sticky ballistic deposition, solid fraction ~0.15) or rolls down over the grains it
// touches until it rests stably on three (Visscher & Bolsterli 1972, ~0.58). The fraction
// of sticking grains is tuned by bisection so that the interior solid fraction meets
// 1 - bed.porosity: the looser-than-random packing of the paper (porosity ~0.6) exists
// only because bonds hold it, so a cohesionless bed (cohesion 0) is deposited by rolling
// alone and reports the porosity it reaches (~0.42). The caller then settles the bed
// under gravity with DEM (with temporary bonds for cohesive beds) and installs the bonds.
#pragma once

#include <cstdint>

#include "solver/dem/box.hpp"
#include "solver/dem/particles.hpp"
#include "solver/dem/size_distribution.hpp"

namespace saltus::solver {

struct BedRecipe {
  PeriodicBox box;
  double height = 0.0;              // target bed depth (m)
  double target_solid_fraction = 0.4;
  double mean_diameter = 2e-4;
  double std_diameter = 5e-5;
  double density = 910.0;
  bool fixed_bottom_layer = true;   // else a flat wall at z = 0
  bool allow_sticking = true;       // false: every grain rolls to a stable rest
  bool level_surface = false;       // a ruler at `height` takes every grain whose top is above
  std::uint64_t seed = 1;
};

struct DepositedBed {
  Particles particles;              // bottom-layer grains flagged kFixed
  double sticking_fraction = 0.0;   // fraction of grains that stuck at first contact
  double solid_fraction = 0.0;      // interior solid fraction reached
  double height = 0.0;              // bed surface height h (m)
};

DepositedBed deposit_bed(const BedRecipe& recipe);

// One deposition with a given sticking fraction (exposed for tests and tuning).
Particles deposit_grains(const BedRecipe& recipe, double sticking_fraction);

}  // namespace saltus::solver
