// NeighborList: every grain pair closer than R_i + R_j + skin, found with a cell list over
// the periodic box (cells at least one largest diameter plus the skin wide, periodic
// images by the minimum-image rule), with the per-pair contact history.
//
// Pairs are grouped by their first grain i < j (CSR, sorted by j within i); a rebuild
// carries every pair's ContactState over from the previous list by merging the two sorted
// lists, so tangential springs, bonds and the last pair force survive rebuilds. The
// incidence lists give each grain the pairs it belongs to, which lets the force gather
// run in a fixed order per grain: results are bit-identical for any thread count.
//
// Not thread-safe: rebuild() from one thread between steps.
#pragma once

#include <cstdint>
#include <utility>
#include <vector>

#include "solver/dem/box.hpp"
#include "solver/dem/contact_state.hpp"
#include "solver/dem/particles.hpp"

namespace saltus::solver {

struct PairForce {
  Vec3 force_on_second;  // N
  Vec3 torque_first;     // N m
  Vec3 torque_second;    // N m
};

struct NeighborList {
  std::vector<std::uint32_t> offset;  // size N + 1: pairs of grain i are [offset[i], offset[i+1])
  std::vector<std::uint32_t> first;   // i of each pair
  std::vector<std::uint32_t> second;  // j of each pair (> i)
  std::vector<Vec3> shift;            // periodic image offset: x_j + shift is j's image near i
  std::vector<ContactState> state;
  std::vector<double> stiffness;               // k_n of the pair (N/m)
  std::vector<double> damping;                 // c_n of the pair (N s/m)
  // The last force of each touching pair, for the sums that gather it: the active-set
  // pair loop stores every pair it evaluates (a sleeping grain's sums are frozen from
  // them), the loop over all pairs only those of grains shared between threads' chunks
  // (DemSystem::compute_forces_all). The grains' own forces are Particles::force.
  std::vector<PairForce> pair_force;
  // Elastic moment of each intact parallel bond on the second grain (N m; bond_law.hpp
  // BondMomentLaw), kept beside `state` so that the paper's contact bonds, which carry
  // none, do not pay for it: empty unless NeighborListSettings::bond_moments.
  std::vector<Vec3> bond_moment;
  std::vector<std::uint32_t> incident_offset;  // size N + 1
  std::vector<std::uint32_t> incident;         // pair index * 2 + (0 if first, 1 if second)

  std::size_t size() const { return first.size(); }
};

// Adds a pair's force and torque on the grain that `code` names (NeighborList::incident:
// pair index * 2, + 1 when the grain is the pair's second).
[[gnu::always_inline]] inline void add_pair_share(std::uint32_t code, const PairForce& pf, Vec3& f,
                                                  Vec3& t) {
  if (code & 1u) {
    f += pf.force_on_second;
    t += pf.torque_second;
  } else {
    f -= pf.force_on_second;
    t += pf.torque_first;
  }
}

// Decides which grain pairs the list holds and their contact parameters.
struct NeighborListSettings {
  double skin = 0.0;  // m
  // k_n and c_n of a pair from the two grains' radii and masses.
  double (*pair_stiffness)(const void* context, double radius_i, double radius_j) = nullptr;
  double (*pair_damping)(const void* context, double stiffness, double mass_i,
                         double mass_j) = nullptr;
  const void* context = nullptr;
  bool bond_moments = false;  // keep NeighborList::bond_moment (parallel bonds)
  // Incremental rebuild: moved[i] == 0 promises that grain i has the position, radius and
  // fixed flag it had at the previous rebuild of this list. Such a grain is not searched
  // for: its pairs with other unmoved grains are the previous list's (the same distances
  // give the same test), and those with moved grains are found from the moved side. The
  // list is the one a full rebuild gives, entry for entry. nullptr: full rebuild.
  const std::uint8_t* moved = nullptr;
};

class CellListBuilder {
 public:
  // Rebuilds `list` for the current positions (which must already be wrapped into the box),
  // carrying over the history of pairs present before. Pairs of two fixed grains are
  // omitted. Returns the number of bonded pairs that were lost (farther apart than the
  // list reaches); the caller counts them as tensile breaks.
  std::size_t rebuild(const Particles& particles, const PeriodicBox& box,
                      const NeighborListSettings& settings, NeighborList& list);
  // The bonded pairs (first, second) the last rebuild lost.
  const std::vector<std::pair<std::uint32_t, std::uint32_t>>& lost_bonds() const {
    return lost_bonds_;
  }

  // Whether grain i, at its current position, is farther than `clearance` (gap, m) from
  // every other grain: those in the cell grid of the last rebuild, which have moved at most
  // `slack` (m) since, and those in `others` (grains that may have moved any distance since,
  // checked at their current positions). For re-anchoring an isolated grain without a
  // rebuild (DemSystem::try_reanchor).
  bool clear_of_all(const Particles& particles, const PeriodicBox& box, std::size_t i,
                    double clearance, double slack, const std::vector<std::uint32_t>& others) const;

 private:
  std::vector<std::pair<std::uint32_t, std::uint32_t>> lost_bonds_;
  std::vector<std::uint32_t> cell_start_;
  std::vector<std::uint32_t> cell_grains_;
  std::vector<std::uint32_t> grain_cell_;
  std::vector<std::uint32_t> scratch_;
  // Incremental rebuild: the rows searched for the moved grains (CSR, in grain order), and
  // the pairs (j, m) of an unmoved j < m with a moved m, sorted.
  std::vector<std::uint32_t> moved_offset_;
  std::vector<std::uint32_t> moved_second_;
  std::vector<std::pair<std::uint32_t, std::uint32_t>> extras_;
  NeighborList previous_;
  // The grid of the last rebuild.
  int nx_ = 0, ny_ = 0, nz_ = 0;
  double cell_x_ = 0.0, cell_y_ = 0.0, cell_z_ = 0.0, z_min_ = 0.0, max_radius_ = 0.0;
};

}  // namespace saltus::solver
