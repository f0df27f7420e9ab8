// DemSystem: the soft-sphere DEM of the paper (docs/model.md §1-3): grains in a box periodic
// in x and y under gravity, on a fixed bottom layer or a flat wall, with linear
// spring-dashpot contacts, Coulomb friction and breakable bonds, advanced by velocity
// Verlet (translation and rotation, J = m d^2 / 10).
//
// With the active set on (active_set.hpp) the loops run over compact lists of the grains
// that move, the pairs that involve one, and the grains whose forces are gathered. With it
// off, each thread's chunk of the pair list sums its forces straight into the grains whose
// pairs all lie in that chunk, in the gather's order (compute_forces_all).
//
// One step: half kick and drift (skipping fixed and sleeping grains) -> neighbour rebuild
// when any grain has moved more than half the skin -> pair forces (OpenMP over pairs) ->
// external forces (air, when a scene has wind) -> per-grain gather of pair and wall
// forces in a fixed order, gravity, second half kick (OpenMP over grains). Results are
// bit-identical for a given build and input whatever the thread count. No allocation in
// a step except on neighbour rebuilds, no logging, no exceptions inside parallel loops:
// a non-finite state or an overlap above max_overlap_ratio of the smaller diameter stops
// the run with SimulationError naming the step, the grain and the cause.
//
// DemSystem owns the grains, the neighbour list and the step; what it delegates lives in
// classes of its own: which grains move and sleep, with the lists the active force pass
// reads (ActiveSet, active_set.hpp), the grains in free flight (FreeFlights,
// free_flight.hpp), velocity Verlet for one grain (integrator.hpp), the cut of the pair list into the threads' chunks and
// their balance (pair_partition.hpp), the timing of the force passes (force_pass_log.hpp), the contact
// law on one or several contacts at once (contact_law_lanes_impl.hpp) and the vector paths
// (pair_kernel.hpp). Not thread-safe: one thread calls it; its loops share the work between
// OpenMP threads inside each call.
#pragma once

#include <cmath>
#include <cstdint>
#include <vector>

#include "solver/dem/active_set.hpp"
#include "solver/dem/box.hpp"
#include "solver/dem/contact_law.hpp"
#include "solver/dem/contact_parameters.hpp"
#include "solver/dem/external_forces.hpp"
#include "solver/dem/force_pass_log.hpp"
#include "solver/dem/free_flight.hpp"
#include "solver/dem/integrator.hpp"
#include "solver/dem/neighbor_list.hpp"
#include "solver/dem/pair_partition.hpp"
#include "solver/dem/particles.hpp"

namespace saltus::solver {

struct DemSettings {
  PeriodicBox box;
  StiffnessModel stiffness;
  double restitution = 0.9;  // normal restitution of a binary contact
  // Normal damping ratio zeta_n; < 0: chosen so that a binary contact of the clamped law
  // rebounds with exactly `restitution` (contact_parameters.hpp clamped_damping_ratio).
  double damping_ratio = -1.0;
  double friction = 0.5;
  double tangential_damping_ratio = -1.0;  // c_s / c_n; < 0: zeta_s = zeta_n, i.e. sqrt(k_s/k_n)
  double cohesion = 0.0;                   // bond strength F_phi (N)
  // Parallel bonds of radius ratio lambda that carry moments (bond_law.hpp); 0 = the
  // paper's contact bond.
  double bond_radius_ratio = 0.0;
  double gravity = 9.81;                   // m/s^2, along -z
  double time_step = 0.0;                  // s
  double skin = 0.0;                       // m; 0 = 0.1 x the mean diameter
  double max_overlap_ratio = 0.1;
  int threads = 0;  // 0 = OpenMP default
  // The fewest pairs and grains the loops share between threads; smaller ones run on one
  // thread, where starting the team costs more than it saves. The results are the same
  // either way (tests lower these to run the parallel paths on small systems).
  std::ptrdiff_t parallel_min_pairs = 4096;
  std::ptrdiff_t parallel_min_grains = 1024;
  // Grains do not rotate (bed settling: a bonded deposit whose grains could roll about
  // single contact bonds, which carry no moment, stays rigid while it settles).
  bool freeze_rotation = false;
  ActiveSetSettings active_set;  // resting grains sleep (active_set.hpp); off by default
  // Multirate (free_flight.hpp): the most contact steps one free-flight step of a grain
  // clear of every neighbour may span; 1 = off.
  int multirate = 1;
  // Unbonded pairs this many at a time (pair_kernel.hpp): 0 = the widest the CPU has,
  // 1 = the scalar loop, 4 = AVX2, 8 = AVX-512 (narrowed to what the CPU has). The results
  // are the scalar loop's bit for bit, so this only exists to test and time that claim.
  int pair_lanes = 0;
  // The vector path tests each group of pairs for reach first and runs the contact law
  // only on those in reach, packed W at a time (in a settled bed about half the list is
  // out of reach); false: every listed pair through the law, the others blended out. The
  // results are the same bit for bit; this exists to test and time that.
  bool pair_screen = true;
};

// One broken bond (docs/results.md, "Broken bonds"): the two grains (first < second), the
// midpoint of their centres (minimum image; x, y may stand up to one radius outside the
// periodic box), the time at the end of the step that broke it (DemSystem::time()) and how.
// A bonded pair dropped by a neighbour rebuild (farther apart than the list reaches) is a
// tensile break, as it is counted.
struct BondBreakRecord {
  std::uint32_t first = 0, second = 0;
  Vec3 position;
  double time = 0.0;
  BondBreak mode = BondBreak::kNone;
};

struct BondCounts {
  std::int64_t intact = 0;
  std::int64_t broken_tension = 0;  // cumulative
  std::int64_t broken_shear = 0;    // cumulative
};

class DemSystem {
 public:
  DemSystem(Particles particles, const DemSettings& settings);

  void step();
  // `steps` steps. Between two of them, where nothing outside the system looks at the
  // grains (active set and multirate off, no external force), the force pass of one step
  // also does the first half kick and drift of the next, grain by grain on the thread that
  // has just finished that grain: one pass over the grain arrays per step instead of two,
  // the same operations in the same order, so the results are step()'s bit for bit. After
  // run() returns the state is the one step() leaves.
  void run(std::int64_t steps);

  Particles& particles() { return particles_; }
  const Particles& particles() const { return particles_; }
  const DemSettings& settings() const { return settings_; }
  const ContactLaw& contact_law() const { return law_; }
  const NeighborList& neighbors() const { return list_; }
  // Whoever may change the list has the pair chunks cut anew before the next force pass.
  NeighborList& neighbors() {
    partition_.invalidate();
    return list_;
  }
  std::int64_t step_count() const { return step_; }
  double time() const { return static_cast<double>(step_) * settings_.time_step; }
  double time_step() const { return settings_.time_step; }
  // Sets the step counter (resume from a checkpoint).
  void set_step_count(std::int64_t step) { step_ = step; }

  void set_external_forces(ExternalForces* external) { external_ = external; }
  // Times the force passes into `log` from now on (nullptr: off). Its rows are reserved
  // here, so that timing allocates nothing in the step loop; throws std::invalid_argument
  // for a thread count outside 1-64.
  void record_force_passes(ForcePassLog* log);
  // Bond strength from now on (bed generation holds the deposit with strong bonds while it
  // settles, then gives them the job's cohesion).
  void set_bond_strength(double strength) { law_.bond_strength = strength; }
  void set_freeze_rotation(bool freeze) { settings_.freeze_rotation = freeze; }
  // Multirate (free_flight.hpp): the longest free-flight step in contact steps, 1 = off.
  void set_multirate(int max_ratio) {
    if (max_ratio <= 1) land_all_flyers();
    settings_.multirate = max_ratio < 1 ? 1 : max_ratio;
  }
  // Removes every bond (a cohesionless bed after settling).
  void clear_bonds();
  // Appends a grain (e.g. the impactor); neighbours are rebuilt at the next step and the
  // history of existing pairs is kept. Returns its index.
  std::size_t add_particle(const Vec3& position, double radius, double density, std::uint8_t flags);

  // Installs a bond at every touching grain pair whose gap is at most gap_tolerance (m);
  // the impactor and pairs of two fixed grains are never bonded. Returns the bond count.
  std::int64_t install_bonds(double gap_tolerance = 0.0);
  BondCounts bonds() const;
  // Broken bonds are kept, one record each, from the call with `on` until
  // take_bond_breaks(); off (the default) keeps none. Recording reads the state and never
  // changes it: the trajectory is the same bit for bit. Records of one step are ordered by
  // (first, second), whatever the thread count.
  void record_bond_breaks(bool on) { record_breaks_ = on; }
  // The records kept since the last call, in the order they broke; clears them.
  std::vector<BondBreakRecord> take_bond_breaks();
  // Contacts of grain i at the last step (grain-grain and grain-wall).
  const std::vector<std::uint16_t>& contact_count() const { return contact_count_; }
  std::int64_t touching_pairs() const;
  double max_overlap_ratio_last_step() const { return max_overlap_ratio_; }
  std::int64_t neighbor_rebuilds() const { return rebuilds_; }
  // Times the loop over all pairs re-cut its chunks to the threads' measured speeds.
  std::int64_t chunk_rebalances() const { return partition_.rebalances(); }
  // Isolated grains that moved half a skin and were re-anchored instead of a rebuild.
  std::int64_t neighbor_reanchors() const { return reanchors_; }

  // Normal stiffness and dashpot of a grain pair or of a grain on the wall.
  double pair_stiffness(double radius_i, double radius_j) const;
  double pair_damping(double stiffness, double mass_i, double mass_j) const;
  double damping_ratio() const { return zeta_; }
  double wall_stiffness(double radius) const;

  // Forces a neighbour rebuild at the next step (after grains were moved by hand).
  void invalidate_neighbors() { rebuild_pending_ = true; }
  // Rebuilds now (wraps positions into the box). Only the grains that moved since the last
  // rebuild are searched for, unless `full` (grains were changed by hand).
  void rebuild_neighbors(bool full = true);
  // Recomputes forces for the current state without moving grains (after a resume or
  // after grains were placed), so that the next step's first half kick is consistent.
  void refresh_forces();

  // Wall contact history (one entry per grain; flags 0 when not touching).
  std::vector<ContactState>& wall_contacts() { return wall_state_; }

  // Active set (active_set.hpp). Defaults of `settings` left at 0 are resolved from the
  // grains and the time step; enabling it does not put anyone to sleep by itself.
  void set_active_set(const ActiveSetSettings& settings);
  const ActiveSetSettings& active_set() const { return active_.settings(); }
  // Puts every free grain that touches something and is slower than sleep_speed to sleep
  // at once, without the sleep window: for a bed that has just been settled to rest (its
  // instantaneous forces swing with its residual vibration). Returns the count.
  std::size_t sleep_resting_grains();
  void wake_all();
  std::size_t awake_count() const;  // free grains that are not asleep
  // The same, from the active lists (O(1)); all free grains when the active set is off.
  // The grains that move (ascending), when the active set keeps such a list; else null.
  const std::vector<std::uint32_t>* moving_grains() const {
    return active_.enabled() && !active_.dirty() ? &active_.awake() : nullptr;
  }
  std::size_t awake_count_cached() const {
    return active_.enabled() ? active_.awake().size() : free_count_;
  }
  // Whether the active lists, as patched after wakes and sleeps, are the ones a pass over
  // every grain makes (for tests); they are remade that way by the call.
  bool active_lists_match_a_full_pass();
  std::int64_t wake_events() const { return active_.wake_events(); }
  std::int64_t sleep_events() const { return active_.sleep_events(); }
  // Per-grain sleep bookkeeping, for checkpoints (the asleep flag itself is in flags).
  std::vector<Vec3>& sleep_forces() { return active_.sleep_forces(); }
  std::vector<std::int32_t>& still_steps() { return active_.still_steps(); }
  std::vector<Vec3>& still_forces() { return active_.still_forces(); }

  // Multirate (free_flight.hpp). Brings every grain in free flight to the current time (a
  // scene calls it before it reads positions and velocities for output); grains take off
  // again at the next step. Grains in flight stand where their flight began until then.
  void land_all_flyers();
  std::size_t flyer_count() const { return flights_.flyers().size(); }
  std::int64_t flights() const { return flights_.flights(); }
  std::int64_t flight_steps_saved() const { return flights_.flight_steps_saved(); }

 private:
  void kick_and_drift();
  template <bool Active>
  void kick_and_drift_over();
  KickArgs kick_args();  // the grain arrays the kick reads and writes
  void compute_forces();
  void compute_forces_all();
  void compute_forces_active();
  void predict_velocities();
  void resize_step_buffers();
  void partition_pairs(int chunks);  // the step buffers sized, the pair list cut anew
  [[noreturn]] void throw_overlap_error() const;
  void wrap_positions();
  int vector_lanes() const;  // the width of the vector paths this run uses (pair_lanes)
  bool slow(std::size_t i) const;  // touching something, and slow_moving (active_set.hpp)
  void update_active_lists();
  // Multirate (free_flight.hpp): on when configured and the external forces support it.
  bool multirate_on() const;
  FlightStep flight_step() const;  // what FreeFlights reads of this step
  void advance_flights();
  void land_flyers_for_rebuild();
  bool try_reanchor();

  Particles particles_;
  DemSettings settings_;
  ContactLaw law_;
  double zeta_ = 0.0;
  NeighborList list_;
  CellListBuilder builder_;
  std::vector<Vec3> reference_position_;  // positions at the last rebuild
  std::vector<std::uint8_t> reference_fixed_;  // fixed flags at the last rebuild
  std::vector<std::uint8_t> moved_;            // scratch of the incremental rebuild
  std::vector<std::uint16_t> contact_count_;
  std::vector<ContactState> wall_state_;
  std::vector<Vec3> external_force_;
  ExternalForces* external_ = nullptr;
  ForcePassLog* pass_log_ = nullptr;
  std::int64_t step_ = 0;
  std::int64_t rebuilds_ = 0;
  std::int64_t broken_tension_ = 0;
  std::int64_t broken_shear_ = 0;
  bool record_breaks_ = false;
  std::vector<BondBreakRecord> breaks_;
  std::size_t breaks_stamped_ = 0;  // records before this one carry their time
  void note_break(std::uint32_t i, std::uint32_t j, const Vec3& midpoint, BondBreak mode);
  void stamp_breaks();
  double max_displacement2_ = 0.0;
  double max_overlap_ratio_ = 0.0;
  bool rebuild_pending_ = true;
  // run(): the force pass may kick and drift the grains for the next step (prekick_next_);
  // it did (prekicked_), so step() skips its own kick_and_drift.
  bool prekick_next_ = false;
  bool prekicked_ = false;
  // The loop over all pairs stores no pair forces, except in refresh_forces(), which
  // stores them all (store_all_pair_forces_). Whether
  // NeighborList::pair_force holds the last force of every touching pair, as a sleeping
  // grain's frozen sums need (sleep_resting_grains).
  bool store_all_pair_forces_ = false;
  bool pair_forces_complete_ = false;
  // The active set's lists and sleep bookkeeping (active_set.hpp); free_count_: the free
  // grains, counted at each rebuild.
  ActiveSet active_;
  std::size_t free_count_ = 0;
  // Multirate: the grains in free flight (free_flight.hpp).
  FreeFlights flights_;
  // Isolated grains re-anchored since the last rebuild (try_reanchor), and scratch.
  std::vector<std::uint32_t> reanchored_;
  std::vector<std::uint32_t> reanchor_candidates_;
  std::int64_t reanchors_ = 0;
  // Active set off (compute_forces_all): the full-step velocities the dashpots see, once
  // per grain and step; the pair list cut into chunks of consecutive first grains, one per
  // thread (partition_); the pair-force sums of each chunk's grains, accumulated in pair
  // order by that chunk's thread (the fixed order of the gather).
  std::vector<Vec3> predicted_velocity_;
  std::vector<Vec3> predicted_angular_velocity_;
  std::vector<Vec3> pair_force_sum_;
  std::vector<Vec3> pair_torque_sum_;
  std::vector<std::uint16_t> pair_contacts_;
  // The pair list cut into chunks of consecutive first grains, one per thread, with each
  // chunk's ghosts and crossing pairs (pair_partition.hpp).
  PairPartition partition_;
  // The last force pass left every grain's pair sums at zero (compute_forces_all, prekick).
  bool sums_zeroed_ = false;
};

}  // namespace saltus::solver
