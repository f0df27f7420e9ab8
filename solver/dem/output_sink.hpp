// OutputSink: where a running scene sends what it records, pulled out of the step loop at
// output times (never called inside a step). The solver knows nothing about files: the
// HDF5 writer in storage/ implements this interface, tests implement it in memory.
//
// Call order: begin(), then any interleaving of frame() / observables() / splash_rows(),
// then finish() once with the summary. A sink may throw; the run then fails.
#pragma once

#include <cstdint>
#include <map>
#include <string>
#include <vector>

#include <nlohmann/json.hpp>

#include "solver/dem/particles.hpp"
#include "solver/core/vec3.hpp"

namespace saltus::solver {

struct RunDescription {
  nlohmann::json config;            // the job config with every default filled in
  Vec3 box;                         // periodic edges (x, y) and the domain height (z)
  std::vector<double> diameter;     // per grain (m), fixed for the run
  std::vector<double> mass;         // per grain (kg)
  std::vector<std::uint8_t> flags;  // ParticleFlag per grain
  std::vector<double> wind_z;       // heights of the wind grid (m above the bed), may be empty
  double time_step = 0.0;
};

// One row of scalar observables, by name (contract: kinetic_energy, airborne_count,
// bonds_broken_tension, bonds_broken_shear, and for saltation mass_flux, ...).
struct ObservableRow {
  std::int64_t step = 0;
  double time = 0.0;
  std::map<std::string, double> values;
  std::vector<double> wind_profile;  // U_x on RunDescription::wind_z, may be empty
};

struct SplashGrainRow {  // one splashed grain
  int realization = 0;
  double diameter = 0.0;
  double speed = 0.0;      // lift-off speed (m/s)
  double angle_deg = 0.0;  // lift-off angle above horizontal
  double time = 0.0;       // lift-off time after the impact started (s)
  // Where it lost that contact: its bottom's height above h then (m).
  double liftoff_height = 0.0;
  // Its lift-off velocity along the impactor's horizontal motion (+x; m/s, upwind < 0).
  double streamwise_velocity = 0.0;
};

struct ReboundRow {  // one per realization
  int realization = 0;
  bool rebounded = false;
  double speed = 0.0;
  double angle_deg = 0.0;
  double vertical_restitution = 0.0;
  // Where the impactor first touched the bed: its bottom's height above h then (m).
  double contact_height = 0.0;
  // Where a rebounding impactor lost its last contact: its bottom's height above h (m).
  double liftoff_height = 0.0;
  // Its lift-off velocity along its own horizontal motion before the impact (+x; m/s).
  double streamwise_velocity = 0.0;
};

// One broken bond (docs/results.md, "Broken bonds"): the two grains (ids, first < second),
// the midpoint of their centres (m), the time (s; the splash scene's clock of
// SplashGrainRow::time) and mode 1 tension, 2 shear (BondBreak), in the realization it broke.
struct BondBreakRow {
  int realization = 0;
  std::uint32_t first = 0, second = 0;
  Vec3 position;
  double time = 0.0;
  std::uint8_t mode = 0;
};

class OutputSink {
 public:
  virtual ~OutputSink() = default;
  virtual void begin(const RunDescription& run) = 0;
  // A snapshot of every grain; bonds_intact is the per-grain count of intact bonds (may be empty).
  virtual void frame(std::int64_t step, double time, const Particles& particles,
                     const std::vector<std::int32_t>& bonds_intact) = 0;
  virtual void observables(const ObservableRow& row) = 0;
  virtual void splash(const std::vector<SplashGrainRow>& grains, const std::vector<ReboundRow>& rebounds) = 0;
  // The bonds broken in one realization, before its splash() call; sinks that keep no
  // bond record ignore them.
  virtual void bond_breaks(const std::vector<BondBreakRow>& /*breaks*/) {}
  // Flush what was written so far so that a crash keeps it.
  virtual void flush() = 0;
  virtual void finish(const nlohmann::json& summary) = 0;
};

// Progress reported by a scene at most every few hundred steps.
struct Progress {
  double fraction = 0.0;        // 0..1, never decreasing
  double simulated_time = 0.0;  // s
  std::int64_t step = 0;
  // The scene is still building or settling its bed, whose pace says nothing about the
  // run's (solver/dem/progress_eta.hpp).
  bool bed_phase = false;
};

}  // namespace saltus::solver
