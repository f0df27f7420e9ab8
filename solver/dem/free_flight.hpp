// Multirate stepping (a shortcut, docs/model.md "Shortcuts"): a grain clear of every neighbour
// takes one long "free-flight" step while the grains in contact take the contact step Δt.
//
// Take-off, checked at the start of every step for each awake grain that is not in flight:
//   * it has no contact and not a single pair in the neighbour list (every other grain was
//     more than a skin away at the last rebuild) and, with a bottom wall, clears it;
//   * its flight of M Δt moves it by at most D = M Δt (|V| + M Δt |a| / 2) with
//     D <= skin / 4 and D + (its displacement since the last rebuild) <= skin / 2, so the
//     neighbour list stays valid for its true path: no contact can begin during the flight;
//   * M Δt is within the time scales of the external forces (the air model: a tenth of the
//     drag response time and of the Lagrangian time scale), and M <= numerics.multirate,
//     M >= 2.
// In flight the grain stands still where it took off (it is skipped by the kicks, the drift
// and the external forces) and lands when its M steps are over, when the neighbour list is
// rebuilt (all flyers land first, then take this step's kick and drift), or when a scene
// asks (DemSystem::land_all_flyers, before output). Landing after τ = k Δt is one velocity
// Verlet step of length τ: V += τ/2 a0, X += τ V, the external force at the new position
// over τ (the air model's exact drag relaxation and Ornstein–Uhlenbeck step for u_z), then
// V += τ/2 a1. Under gravity alone this is exact.
//
// What it costs in accuracy: the external forces of a flying grain are sampled once per
// flight instead of once per Δt (with drag relaxation and turbulence exact over the step).
// bench/speed_error_report measures it; the contact-detection guarantee is tested in
// tests/solver/free_flight_test.cpp (the same contacts as single-rate in a dense cloud).
#pragma once

#include <cstddef>
#include <cstdint>
#include <vector>

#include "solver/core/vec3.hpp"
#include "solver/dem/external_forces.hpp"
#include "solver/dem/neighbor_list.hpp"
#include "solver/dem/particles.hpp"

namespace saltus::solver {

// What the multirate bookkeeping reads of the system at one step.
struct FlightStep {
  std::int64_t step = 0;  // the step count now
  double time_step = 0.0, gravity = 0.0, skin = 0.0;
  bool wall = false;  // a bottom wall, which a flyer must clear
  int max_ratio = 1;  // DemSettings::multirate: the longest flight in contact steps
  ExternalForces* external = nullptr;
};

// The grains in free flight: who flies (ascending index), since when, for how many steps
// and with which force, and the counters of what that saved.
class FreeFlights {
 public:
  void resize(std::size_t n);  // per-grain state for n grains, nobody in flight
  void add_grain();
  const std::vector<std::uint32_t>& flyers() const { return flyers_; }
  std::int64_t flights() const { return flights_; }
  std::int64_t flight_steps_saved() const { return flight_steps_saved_; }

  // Lands the flyers whose flight is over at s.step.
  void land_due(Particles& p, const FlightStep& s);
  // Launches the candidates that may fly (the rules of this file's comment): the awake
  // list (ascending) when given, else every grain. `reference` holds the positions at the
  // last rebuild; `list` must be current.
  void launch(Particles& p, const NeighborList& list, const std::vector<std::uint16_t>& contacts,
              const std::vector<Vec3>& reference, const std::vector<std::uint32_t>* candidates,
              const FlightStep& s);
  // Lands every flyer now; returns the grains that were in flight (ascending), valid until
  // the next call.
  const std::vector<std::uint32_t>& land_all(Particles& p, const FlightStep& s);

 private:
  // One velocity Verlet step of length τ = (now - take-off) for each grain in `grains`.
  void land(Particles& p, const std::vector<std::uint32_t>& grains, const FlightStep& s);

  std::vector<std::uint32_t> flyers_;
  std::vector<std::int64_t> flight_start_;
  std::vector<std::int32_t> flight_length_;
  std::vector<Vec3> flight_force_;
  // Scratch, no allocation once grown.
  std::vector<std::uint32_t> landing_, launched_, moved_;
  std::vector<double> landing_time_;
  std::vector<Vec3> landing_force_;
  std::int64_t flights_ = 0;
  std::int64_t flight_steps_saved_ = 0;
};

}  // namespace saltus::solver
