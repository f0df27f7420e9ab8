// ExternalForces: what a scene adds to the contacts and gravity of DemSystem (the air model,
// solver/air/air_model.hpp), and how such forces follow grains in free flight.
#pragma once

#include <cstddef>
#include <cstdint>
#include <vector>

#include "solver/core/vec3.hpp"
#include "solver/dem/particles.hpp"

namespace saltus::solver {

// Forces other than contacts and gravity, added once per step after the pair forces.
class ExternalForces {
 public:
  virtual ~ExternalForces() = default;
  // Adds forces (N) into `force` (one entry per grain, zeroed by the caller each step).
  // contact_count[i] is the number of contacts grain i had at this step.
  virtual void add(const Particles& particles, const std::vector<std::uint16_t>& contact_count,
                   double time_step, std::vector<Vec3>& force) = 0;

  // Multirate (free_flight.hpp). Forces that can follow grains in free flight say so, bound
  // the flight step of grain i by their own time scales (s), and add the force on grains
  // that flew steps[k] seconds since their last evaluation into force[k]. add() must leave
  // grains flagged kFlying alone. Forces that do not support it turn multirate off.
  virtual bool supports_free_flight() const { return false; }
  virtual double free_flight_limit(const Particles& /*particles*/, std::size_t /*i*/) const {
    return 0.0;
  }
  virtual void add_free_flight(const Particles& /*particles*/,
                               const std::vector<std::uint32_t>& /*grains*/,
                               const std::vector<double>& /*steps*/,
                               std::vector<Vec3>& /*force*/) {}
};

}  // namespace saltus::solver
