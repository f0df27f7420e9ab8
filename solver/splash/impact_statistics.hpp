// Impact statistics of a saltation run, the same for both bed models (the
// splash-function bed is judged against the DEM bed, so what each bed does with the grains
// that strike it is reported side by side):
//  * impacts: a grain whose flight lifted its bottom to h + <d> or higher (a saltating
//    grain, docs/model.md §7's splash criterion) comes back to the bed: it touches something
//    with its bottom below h + <d>; its impact speed V_i and angle θ_i (below the horizontal)
//    are those of its last step in the air. A touch higher up is a collision in the air
//    (counted as airborne_collisions), not an impact, and the flight goes on;
//  * rebounds: the impactor leaves the bed again and lifts its bottom to h + <d>, out of
//    contact; V_r and its angle are those at the end of its last contact (as the splash
//    scene measures them). Otherwise it is deposited: it slowed below 0.05 sqrt(g<d>) in
//    contact (the splash scene's rule), fell asleep, or did not rise within kPendingTimeout;
//  * ejections: any other grain that leaves contact and lifts its bottom to h + <d>; speed
//    and angle at the end of its last contact.
// With the splash-function bed these are the drawn outcomes, counted by the same rules: an
// impact is a strike of the surface plane by a grain whose flight rose to h + <d>; its
// rebound, and each ejectum, counts once its own flight (drag, lift and turbulence included)
// lifts its bottom to h + <d>, a rebound only within kPendingTimeout of its impact (later, as
// here, its impact is a deposit and its rise an ejection). A rebound that strikes the bed
// again before it rises was a deposit; an ejectum (or a calibration's low hop, liftoff_height
// < 1) that never rises is not counted.
//
// Tallies are kept per output row (ImpactStatistics::close_row) so that the summary can
// count the saturated window only (under a wind.schedule, up to the end of the fits' constant
// u*: saltation_summary.hpp), binned by impact speed.
#pragma once

#include <array>
#include <cstdint>
#include <limits>
#include <string>
#include <vector>

#include <nlohmann/json.hpp>

#include "solver/core/checkpoint.hpp"
#include "solver/dem/particles.hpp"
#include "solver/splash/splash_table_recorder.hpp"

namespace saltus::solver {

class ImpactStatistics {
 public:
  // Impact-speed bins (m/s): [0, 0.25), [0.25, 0.5), [0.5, 1), [1, 2), [2, ∞).
  static constexpr std::array<double, 6> kSpeedEdges = {
      0.0, 0.25, 0.5, 1.0, 2.0, std::numeric_limits<double>::infinity()};
  static constexpr std::size_t kBins = kSpeedEdges.size() - 1;

  struct Bin {
    std::int64_t impacts = 0, rebounds = 0, spins = 0;
    double speed_sum = 0.0, angle_sum = 0.0;                 // of impacts
    double rebound_ratio_sum = 0.0, rebound_angle_sum = 0.0;  // of rebounds (V_r/V_i, deg)
    double spin_ratio_sum = 0.0;                              // of impacts with a spin
    double rebound_streamwise_sum = 0.0;  // of rebounds: V_r,x / V_i (signed, +x downwind)
  };
  struct Impact {
    double speed = 0.0;      // V_i (m/s)
    double angle_deg = 0.0;  // θ_i below the horizontal
    // Spin in the rolling direction at impact, R (ω × ẑ)·v_h / |v_h|²: 1 rolls on a floor
    // without slip, 0 no spin; NaN where the bed model has no spin (the splash function).
    double spin_ratio = std::numeric_limits<double>::quiet_NaN();
    bool rebounded = false;
    double rebound_speed = 0.0, rebound_angle_deg = 0.0;  // V_r (m/s), elevation (deg)
    double rebound_streamwise = 0.0;  // V_r,x (m/s), signed: how much of V_r goes downwind
  };
  struct Row {
    double time = 0.0;  // the row closes at this time (s)
    std::array<Bin, kBins> bins{};
    std::int64_t ejections = 0;
    std::int64_t collisions = 0;  // contacts of saltating grains above h + <d>
    double ejection_speed_sum = 0.0, ejection_angle_sum = 0.0;
    double ejection_streamwise_sum = 0.0;  // Σ V_x (m/s) at lift-off
  };

  // An impact resolved as a rebound (rebounded) or a deposit. Non-finite or non-positive
  // impact speeds are ignored.
  void impact(const Impact& event);
  // An ejection of speed V, elevation angle α and streamwise velocity V_x (signed, m/s).
  void ejection(double speed, double angle_deg, double streamwise);
  // A saltating grain touched something while its bottom was above h + <d>: a collision in
  // the air (another grain), which is neither an impact nor ends the flight.
  void collision();
  // Ends the current row at `time`; the next events go to a new one.
  void close_row(double time);

  const std::vector<Row>& rows() const { return rows_; }

  // The `impact_statistics` summary key over the closed rows with from < time <= to (s):
  // counts, rates per area (m²) and second, rebound fraction, means, and the speed bins.
  // Means of empty sets are null.
  nlohmann::json summary(double from, double area,
                         double to = std::numeric_limits<double>::infinity()) const;

  // Checkpoint form, under `prefix` (every row and the open one, exactly).
  void save(SolverState& state, const std::string& prefix) const;
  void load(const SolverState& state, const std::string& prefix);

 private:
  Row current_;
  std::vector<Row> rows_;
};

// The DEM bed's side: follows every grain that moves (the awake list) from step to step.
// No allocation once the per-grain arrays are sized (at the first observe, or when grains
// are added).
class ImpactTracker {
 public:
  static constexpr double kPendingTimeout = 0.02;  // s: a longer stay in the bed is a deposit

  // After each step: contact counts of that step, the surface h (m), <d> (m) and g.
  // `moving` (ascending indices, as DemSystem::moving_grains()) limits the pass to the
  // grains that can change; nullptr means every grain. A grain already out of contact
  // above h + <d> when first seen (the trigger) counts as in flight, not as an ejection.
  void observe(const Particles& particles, const std::vector<std::uint16_t>& contacts,
               const std::vector<std::uint32_t>* moving, double surface, double mean_diameter,
               double gravity, double time, ImpactStatistics& stats);

  // Checkpoint form, under `prefix`; load() throws std::invalid_argument on a malformed one.
  void save(SolverState& state, const std::string& prefix) const;
  void load(const SolverState& state, const std::string& prefix);

  // Whether grain i is saltating: its flight has lifted its bottom to h + <d> and it has not
  // struck the bed since (a collision in the air above h + <d> does not end the flight).
  // False for a grain not yet observed.
  bool saltating(std::size_t i) const { return i < grains_.size() && grains_[i].high != 0; }

  // Also hands every impact, rebound, deposit and ejection to `recorder` (nullptr: none), for
  // an in-situ splash table (splash_table_recorder.hpp).
  void set_recorder(SplashTableRecorder* recorder) { recorder_ = recorder; }

 private:
  struct Grain {
    std::uint8_t in_contact = 1, high = 0, pending = 0;
    Vec3 last_air_velocity;  // at its last step out of contact
    Vec3 last_air_spin;      // angular velocity there
    Vec3 liftoff_velocity;   // at the end of its last contact
    double impact_speed = 0.0, impact_angle_deg = 0.0, impact_spin_ratio = 0.0, impact_time = 0.0;
  };
  void visit(std::size_t i, const Particles& p, bool touching, double surface, double threshold,
             double time, ImpactStatistics& stats);
  void resolve_deposit(std::size_t i, ImpactStatistics& stats);

  std::vector<Grain> grains_;
  std::vector<std::uint32_t> pending_;  // grains with an unresolved impact
  bool started_ = false;
  SplashTableRecorder* recorder_ = nullptr;
};

}  // namespace saltus::solver
