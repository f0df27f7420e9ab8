// Multirate stepping; the rules are in free_flight.hpp.
#include "solver/dem/free_flight.hpp"

#include <algorithm>
#include <cmath>
#include <limits>

#include "solver/core/errors.hpp"

namespace saltus::solver {

void FreeFlights::resize(std::size_t n) {
  flyers_.clear();
  flight_start_.assign(n, 0);
  flight_length_.assign(n, 0);
  flight_force_.assign(n, Vec3{});
}

void FreeFlights::add_grain() {
  flight_start_.push_back(0);
  flight_length_.push_back(0);
  flight_force_.push_back({});
}

void FreeFlights::land_due(Particles& p, const FlightStep& s) {
  if (flyers_.empty()) return;
  landing_.clear();
  for (const std::uint32_t i : flyers_)
    if (s.step - flight_start_[i] >= flight_length_[i]) landing_.push_back(i);
  if (!landing_.empty()) land(p, landing_, s);
}

void FreeFlights::launch(Particles& p, const NeighborList& L,
                         const std::vector<std::uint16_t>& contacts,
                         const std::vector<Vec3>& reference,
                         const std::vector<std::uint32_t>* candidates, const FlightStep& s) {
  const std::size_t n = p.size();
  if (L.incident_offset.size() != n + 1) return;
  const double dt = s.time_step, g = s.gravity, skin = s.skin;
  const std::size_t count = candidates ? candidates->size() : n;
  // Candidates come in ascending index order (the awake list is sorted), so the launched
  // ones merge into flyers_ without a pass over every grain.
  launched_.clear();
  for (std::size_t m = 0; m < count; ++m) {
    const std::uint32_t i = candidates ? (*candidates)[m] : static_cast<std::uint32_t>(m);
    if ((p.flags[i] & (kFixed | kAsleep | kFlying)) || contacts[i] > 0) continue;
    if (L.incident_offset[i + 1] != L.incident_offset[i]) continue;
    double budget = std::min(0.25 * skin, 0.5 * skin - norm(p.position[i] - reference[i]));
    if (s.wall) budget = std::min(budget, 0.5 * (p.position[i].z - p.radius[i]));
    if (budget <= 0.0) continue;
    // The longest flight whose displacement bound Δ|V| + Δ² |a| / 2 stays within the budget.
    const double speed = norm(p.velocity[i]);
    const double accel = norm(p.inv_mass[i] * p.force[i] - Vec3{0.0, 0.0, g});
    double flight = accel > 0.0 ? 2.0 * budget / (speed + std::sqrt(speed * speed + 2.0 * accel * budget))
                    : speed > 0.0 ? budget / speed
                                  : std::numeric_limits<double>::infinity();
    if (s.external) flight = std::min(flight, s.external->free_flight_limit(p, i));
    const double steps = std::floor(flight / dt);
    const int length = steps >= s.max_ratio ? s.max_ratio : static_cast<int>(steps);
    if (length < 2) continue;
    p.flags[i] |= kFlying;
    flight_start_[i] = s.step;
    flight_length_[i] = length;
    flight_force_[i] = p.force[i];
    ++flights_;
    launched_.push_back(i);
  }
  if (launched_.empty()) return;
  landing_.resize(flyers_.size() + launched_.size());  // scratch: flyers_ in ascending order
  std::merge(flyers_.begin(), flyers_.end(), launched_.begin(), launched_.end(), landing_.begin());
  flyers_.swap(landing_);
}

const std::vector<std::uint32_t>& FreeFlights::land_all(Particles& p, const FlightStep& s) {
  landing_ = flyers_;
  if (!landing_.empty()) land(p, landing_, s);
  return landing_;
}

void FreeFlights::land(Particles& p, const std::vector<std::uint32_t>& grains,
                       const FlightStep& s) {
  const Vec3 gravity{0.0, 0.0, -s.gravity};
  landing_time_.clear();
  moved_.clear();
  for (const std::uint32_t i : grains) {
    p.flags[i] = static_cast<std::uint8_t>(p.flags[i] & ~kFlying);
    p.force[i] = flight_force_[i];
    const std::int64_t steps = s.step - flight_start_[i];
    if (steps <= 0 || (p.flags[i] & kFixed)) continue;  // parked by hand: it stays there
    flight_steps_saved_ += steps - 1;
    const double tau = static_cast<double>(steps) * s.time_step;
    p.velocity[i] += (0.5 * tau) * (p.inv_mass[i] * p.force[i] + gravity);
    p.position[i] += tau * p.velocity[i];
    moved_.push_back(i);
    landing_time_.push_back(tau);
  }
  landing_force_.assign(moved_.size(), Vec3{});
  if (s.external && !moved_.empty())
    s.external->add_free_flight(p, moved_, landing_time_, landing_force_);
  for (std::size_t k = 0; k < moved_.size(); ++k) {
    const std::uint32_t i = moved_[k];
    p.force[i] = landing_force_[k];
    p.velocity[i] += (0.5 * landing_time_[k]) * (p.inv_mass[i] * p.force[i] + gravity);
    const Vec3& v = p.velocity[i];
    if (!std::isfinite(v.x + v.y + v.z + p.position[i].x + p.position[i].y + p.position[i].z))
      throw SimulationError(s.step, i, "non-finite state after a free-flight step");
  }
  std::size_t kept = 0;
  for (const std::uint32_t i : flyers_)
    if (p.flags[i] & kFlying) flyers_[kept++] = i;
  flyers_.resize(kept);
}

}  // namespace saltus::solver
