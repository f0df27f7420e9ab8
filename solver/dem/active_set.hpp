// Active set (a shortcut, docs/model.md "Shortcuts"): grains at rest sleep. A sleeping grain is not
// integrated, and a pair of two grains that are each asleep or fixed is not evaluated: its last
// force and history stay as they were, which is exact while neither grain moves.
//
// A free grain falls asleep when, for `sleep_steps` consecutive steps (checked every
// `check_interval` steps), its speed and its rim speed R|w| stay below `sleep_speed`, it
// touches something at the check that ends the window, and its net force (contacts +
// gravity + external) averaged over those checks is below `rest_force` x m g. The
// horizontal part of that mean must always pass: a grain pushed sideways (by the wind, or
// down a slope) stays awake. The vertical part may fail if the grain is supported from
// below at the closing check (contact force up). That is a slow bouncer: after an impact,
// grains hop on the bed at ~1e-2 m/s, out of contact for most of a window, so their mean
// force falls short of their weight. At e_n = 0.9 such a hop decays over
// 2 v / (g (1 - e)) ~ 20 ms. At the sleep speed 0.3 sqrt(g<d>) it lifts the grain less than
// 0.045 <d>. Sleeping bouncers made the reference splash 1.4x faster; on 6 paired impacts
// N_s moved by at most one grain and the rebounds not at all (docs/model.md, "Shortcuts and their measured errors").
//
// Contact is not asked of every check: after an impact a stiff bed rattles, each grain
// bouncing at ~1e-3 m/s through gaps of ~1e-9 m, and spends most checks between two bounces
// (a contact rule on every check kept 3/4 of the awake grains of a splash awake for 15 ms).
// The average matters: in a settled bed a grain vibrating at 1e-4 m/s against
// k_n ~ 1e3 N/m feels contact forces that swing by several m g, while its mean force
// balances its weight. A grain at the apex of a hop is slow for
// a moment but touches nothing and is not in equilibrium, so it stays awake. Falling
// asleep zeroes its velocity and records its net force.
//
// A sleeping grain wakes when
//   * an awake neighbour touches it with a contact-point speed above `wake_speed`,
//   * its net force (recomputed every step while any neighbour is awake) differs from the
//     one it fell asleep with by more than `wake_force` x m g. Contacts are stiff: a
//     neighbour vibrating at 2e-3 m/s swings the force by ~100 m g without moving
//     anything, while the force chain of a 3 m/s impact carries ~1e5 m g,
//   * one of its bonds breaks.
// Waking is decided in the fixed-order gather and applied serially, so results stay
// bit-identical whatever the thread count.
//
// The error this makes is the response of sleeping grains to forces below the wake
// threshold; bench/speed_error_report measures it against the same run with the active
// set off.
//
// ActiveSet holds the sets (after Box2D v3's solver sets): the grains that move, the pairs
// the force pass evaluates, the grains whose forces it gathers with the frozen sums of their
// resting pairs, and the per-grain sleep bookkeeping. DemSystem's force pass reads the
// lists and flags wakes; ActiveSet decides sleep and wake and remakes the lists.
#pragma once

#include <cstddef>
#include <cstdint>
#include <vector>

#include "solver/core/vec3.hpp"
#include "solver/dem/neighbor_list.hpp"
#include "solver/dem/particles.hpp"

namespace saltus::solver {

struct ActiveSetSettings {
  bool enabled = false;
  double sleep_speed = 0.0;  // m/s; <= 0: 0.3 sqrt(g <d>) (such a grain rises < 0.045 <d>)
  double wake_speed = 0.0;   // m/s; <= 0: sqrt(g <d>)
  double rest_force = 0.5;   // x m g: largest mean net force of a grain that may fall asleep
  double wake_force = 1e3;   // x m g: net-force change that wakes a sleeping grain
  int sleep_steps = 0;       // <= 0: 10 contact durations of the mean pair
  int check_interval = 10;   // steps between sleep checks
};

class ActiveSet {
 public:
  // The sum of a gathered grain's frozen pairs (pairs of two grains each asleep or fixed),
  // which do not change while the lists stand.
  struct FrozenSum {
    Vec3 force, torque;
    std::uint16_t contacts = 0;
  };

  // The settings with their defaults resolved (DemSystem::set_active_set).
  void configure(const ActiveSetSettings& resolved) { settings_ = resolved; }
  const ActiveSetSettings& settings() const { return settings_; }
  bool enabled() const { return settings_.enabled; }

  // Per-grain state for n grains, all of it cleared.
  void resize(std::size_t n);
  // One more grain (DemSystem::add_particle).
  void add_grain();

  // The lists, indices ascending (pairs nearly so): grains that move, pairs with at least
  // one of them, grains whose forces are gathered (movers and their sleeping neighbours).
  // For gather()[m]: its evaluated incident pairs (codes as in NeighborList::incident),
  // [gather_offset()[m], gather_offset()[m + 1]) of gather_codes(), and frozen()[m].
  const std::vector<std::uint32_t>& awake() const { return awake_; }
  const std::vector<std::uint32_t>& pairs() const { return pairs_; }
  const std::vector<std::uint32_t>& gather() const { return gather_; }
  const std::vector<std::uint32_t>& gather_offset() const { return gather_offset_; }
  const std::vector<std::uint32_t>& gather_codes() const { return gather_codes_; }
  const std::vector<FrozenSum>& frozen() const { return frozen_; }
  // Whether the lists must be remade before they are read.
  bool dirty() const { return dirty_; }
  // Something the set did not do itself changed the grains or the pairs (a rebuild, flags
  // set by hand): the lists are remade from every grain.
  void invalidate() {
    dirty_ = true;
    full_ = true;
  }
  // Remakes the lists from the moving grains and the neighbour list; after wakes and sleeps
  // only, in O(moving x neighbours). Zeroes what external forces wrote where no force pass
  // reads it (every grain on a full remake, else the previous gathered grains), so that it
  // cannot pile up.
  void update_lists(const Particles& p, const NeighborList& list, std::vector<Vec3>& external);
  // Whether the lists, as patched after wakes and sleeps, are the ones a pass over every
  // grain makes (for tests); they are remade that way by the call.
  bool lists_match_a_full_pass(const Particles& p, const NeighborList& list,
                               std::vector<Vec3>& external);

  // Per grain: set by the force pass where a sleeper must wake (any thread), read and
  // cleared by wake_flagged().
  std::vector<std::uint8_t>& wake_flags() { return wake_; }
  // The net force each sleeping grain fell asleep with, and the still window of each
  // awake one (steps, summed net force): for checkpoints.
  std::vector<Vec3>& sleep_forces() { return sleep_force_; }
  std::vector<std::int32_t>& still_steps() { return still_steps_; }
  std::vector<Vec3>& still_forces() { return still_force_; }

  // Speed and rim speed below sleep_speed.
  bool slow_moving(const Particles& p, std::size_t i) const;
  // Puts grain i to sleep: its velocities zeroed, its net force recorded.
  void put_to_sleep(Particles& p, std::size_t i);
  // Wakes the flagged grains among the gathered ones, in index order (deterministic).
  void wake_flagged(Particles& p);
  // The sleep check of active_set.hpp over the awake grains.
  void check_sleep(Particles& p, const std::vector<std::uint16_t>& contacts, double gravity);
  // Every grain awake, every window restarted.
  void wake_all(Particles& p);
  std::int64_t wake_events() const { return wake_events_; }
  std::int64_t sleep_events() const { return sleep_events_; }

 private:
  // Mean net force over the still window at rest (or a slow bouncer supported from below).
  bool balanced(const Particles& p, std::size_t i, const Vec3& mean_force, double gravity) const;

  ActiveSetSettings settings_;
  std::vector<std::uint32_t> awake_, pairs_, gather_;
  std::vector<std::uint32_t> gather_offset_, gather_codes_;
  std::vector<FrozenSum> frozen_;
  // Grains woken or put to sleep since the lists were made; full_: the lists are made from
  // every grain.
  std::vector<std::uint32_t> changed_;
  std::vector<std::uint32_t> scratch_;     // no allocation once grown
  std::vector<std::uint8_t> gather_mark_;  // all 0 between updates
  bool dirty_ = true;
  bool full_ = true;
  std::vector<std::int32_t> still_steps_;
  std::vector<Vec3> still_force_;  // sum of the net force over the current still window
  std::vector<Vec3> sleep_force_;
  std::vector<std::uint8_t> wake_;
  std::int64_t wake_events_ = 0;
  std::int64_t sleep_events_ = 0;
};

}  // namespace saltus::solver
