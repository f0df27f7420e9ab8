#include "solver/dem/active_set.hpp"

#include <algorithm>
#include <cmath>
#include <iterator>

namespace saltus::solver {

void ActiveSet::resize(std::size_t n) {
  still_steps_.assign(n, 0);
  still_force_.assign(n, Vec3{});
  sleep_force_.assign(n, Vec3{});
  wake_.assign(n, 0);
  invalidate();
}

void ActiveSet::add_grain() {
  still_steps_.push_back(0);
  still_force_.push_back({});
  sleep_force_.push_back({});
  wake_.push_back(0);
  invalidate();
}

bool ActiveSet::slow_moving(const Particles& p, std::size_t i) const {
  const double vs2 = settings_.sleep_speed * settings_.sleep_speed;
  return norm2(p.velocity[i]) <= vs2 &&
         p.radius[i] * p.radius[i] * norm2(p.angular_velocity[i]) <= vs2;
}

bool ActiveSet::balanced(const Particles& p, std::size_t i, const Vec3& mean_force,
                         double gravity) const {
  const double weight = p.mass[i] * gravity;
  const double limit2 = std::pow(settings_.rest_force * weight, 2);
  const double sideways2 = mean_force.x * mean_force.x + mean_force.y * mean_force.y;
  if (sideways2 > limit2) return false;  // pushed or pulled sideways
  const double vertical = mean_force.z - weight;
  if (sideways2 + vertical * vertical <= limit2) return true;  // at rest on average
  // A slow bouncer (file comment of active_set.hpp): out of contact most of the window, so
  // its mean force falls short of its weight, but supported from below at the check.
  return p.force[i].z > 0.0;
}

void ActiveSet::put_to_sleep(Particles& p, std::size_t i) {
  p.flags[i] |= kAsleep;
  p.velocity[i] = {};
  p.angular_velocity[i] = {};
  sleep_force_[i] = p.force[i];
  still_steps_[i] = 0;
  still_force_[i] = {};
  ++sleep_events_;
  changed_.push_back(static_cast<std::uint32_t>(i));
  dirty_ = true;
}

void ActiveSet::wake_flagged(Particles& p) {
  for (const std::uint32_t i : gather_) {
    if (!wake_[i]) continue;
    wake_[i] = 0;
    if (p.flags[i] & kAsleep) {
      p.flags[i] = static_cast<std::uint8_t>(p.flags[i] & ~kAsleep);
      still_steps_[i] = 0;
      still_force_[i] = {};
      ++wake_events_;
      changed_.push_back(i);
      dirty_ = true;
    }
  }
}

void ActiveSet::check_sleep(Particles& p, const std::vector<std::uint16_t>& contacts,
                            double gravity) {
  const int interval = settings_.check_interval;
  const int needed = settings_.sleep_steps;
  for (const std::uint32_t i : awake_) {
    if (!slow_moving(p, i)) {
      still_steps_[i] = 0;
      still_force_[i] = {};
      continue;
    }
    still_steps_[i] += interval;
    still_force_[i] += p.force[i];
    // A slow grain out of contact keeps its window (a rattling grain, active_set.hpp); it
    // falls asleep only at a check where it touches something.
    if (still_steps_[i] < needed || contacts[i] == 0) continue;
    const double checks = static_cast<double>(still_steps_[i] / interval);
    if (balanced(p, i, (1.0 / checks) * still_force_[i], gravity)) {
      put_to_sleep(p, i);
    } else {  // slow but not at rest (rolling off, or pushed): start a new window
      still_steps_[i] = 0;
      still_force_[i] = {};
    }
  }
}

void ActiveSet::wake_all(Particles& p) {
  for (auto& f : p.flags) f = static_cast<std::uint8_t>(f & ~kAsleep);
  std::fill(still_steps_.begin(), still_steps_.end(), 0);
  std::fill(still_force_.begin(), still_force_.end(), Vec3{});
  invalidate();
}

// The lists follow from the moving grains. After a rebuild (or any change the active set
// did not make itself) they are found by a pass over every grain; after wakes and sleeps
// only, the moving list is patched with the grains that changed, and the rest is found
// through the incidence lists of the moving grains: O(moving x neighbours), not O(N).
void ActiveSet::update_lists(const Particles& p, const NeighborList& L,
                             std::vector<Vec3>& external) {
  const std::size_t n = p.size();
  auto moving = [&](std::uint32_t i) { return !(p.flags[i] & (kFixed | kAsleep)); };
  // What external forces wrote outside the gathered grains is never read (the force pass
  // reads the gathered ones); clear it here so that it cannot pile up.
  if (full_) {
    std::fill(external.begin(), external.end(), Vec3{});
  } else {
    for (const std::uint32_t i : gather_) external[i] = {};
  }
  if (full_ || awake_.size() > n) {
    awake_.clear();
    for (std::uint32_t i = 0; i < n; ++i)
      if (moving(i)) awake_.push_back(i);
  } else {
    std::sort(changed_.begin(), changed_.end());
    changed_.erase(std::unique(changed_.begin(), changed_.end()), changed_.end());
    scratch_.clear();
    std::set_union(awake_.begin(), awake_.end(), changed_.begin(), changed_.end(),
                   std::back_inserter(scratch_));
    awake_.clear();
    for (const std::uint32_t i : scratch_)
      if (moving(i)) awake_.push_back(i);
  }
  changed_.clear();
  gather_offset_.assign(1, 0);
  gather_codes_.clear();
  frozen_.clear();
  if (L.incident_offset.size() != n + 1) {  // no list yet: the first step rebuilds it
    pairs_.clear();
    gather_ = awake_;
    gather_offset_.assign(gather_.size() + 1, 0);
    frozen_.assign(gather_.size(), FrozenSum{});
    dirty_ = true;
    full_ = true;
    return;
  }
  // Pairs with a moving grain, each once (from its lower moving grain), in the order of
  // the moving grains' incidence lists: nearly ascending, and the results of the pair loop
  // do not depend on its order. The free grains they reach, ascending.
  pairs_.clear();
  gather_.clear();
  if (gather_mark_.size() != n) gather_mark_.assign(n, 0);
  auto reach = [&](std::uint32_t i) {
    if (gather_mark_[i]) return;
    gather_mark_[i] = 1;
    gather_.push_back(i);
  };
  for (const std::uint32_t i : awake_) {
    reach(i);
    for (std::uint32_t e = L.incident_offset[i]; e < L.incident_offset[i + 1]; ++e) {
      const std::uint32_t code = L.incident[e];
      const std::uint32_t k = code >> 1;
      const std::uint32_t other = (code & 1u) ? L.first[k] : L.second[k];
      if (!moving(other) || other > i) pairs_.push_back(k);
      if (!(p.flags[other] & kFixed)) reach(other);
    }
  }
  for (const std::uint32_t i : gather_) gather_mark_[i] = 0;
  std::sort(gather_.begin(), gather_.end());
  for (const std::uint32_t i : gather_) {
    FrozenSum frozen;
    for (std::uint32_t e = L.incident_offset[i]; e < L.incident_offset[i + 1]; ++e) {
      const std::uint32_t code = L.incident[e];
      const std::uint32_t k = code >> 1;
      if (moving(L.first[k]) || moving(L.second[k])) {
        gather_codes_.push_back(code);
        continue;
      }
      if (!(L.state[k].flags & kTouching)) continue;
      const PairForce& pf = L.pair_force[k];
      ++frozen.contacts;
      add_pair_share(code, pf, frozen.force, frozen.torque);
    }
    frozen_.push_back(frozen);
    gather_offset_.push_back(static_cast<std::uint32_t>(gather_codes_.size()));
  }
  dirty_ = false;
  full_ = false;
}

bool ActiveSet::lists_match_a_full_pass(const Particles& p, const NeighborList& list,
                                        std::vector<Vec3>& external) {
  if (dirty_) update_lists(p, list, external);
  const auto awake = awake_, gather = gather_, codes = gather_codes_, offsets = gather_offset_;
  auto pairs = pairs_;
  const auto frozen = frozen_;
  full_ = true;
  update_lists(p, list, external);
  auto full_pairs = pairs_;
  std::sort(pairs.begin(), pairs.end());
  std::sort(full_pairs.begin(), full_pairs.end());
  const auto same_sum = [](const FrozenSum& a, const FrozenSum& b) {
    return a.contacts == b.contacts && a.force.x == b.force.x && a.force.y == b.force.y &&
           a.force.z == b.force.z && a.torque.x == b.torque.x && a.torque.y == b.torque.y &&
           a.torque.z == b.torque.z;
  };
  return awake == awake_ && gather == gather_ && codes == gather_codes_ &&
         offsets == gather_offset_ && pairs == full_pairs &&
         std::equal(frozen.begin(), frozen.end(), frozen_.begin(), frozen_.end(), same_sum);
}

}  // namespace saltus::solver
