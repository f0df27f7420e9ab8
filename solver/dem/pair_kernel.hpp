// The step's vector paths. The pair loop: unbonded grain pairs eight (AVX-512) or four
// (AVX2) at a time, the widest the CPU has, chosen at run time, so that the default build
// stays portable. It is the scalar ContactLaw (contact_law.hpp) bit for bit: the same IEEE
// operations in the same order, no fused multiply-add, each branch of the law a blend of
// both outcomes. Bonded pairs and parallel bonds stay on the scalar path. And the kick and
// drift and the grain finish, eight or four grains at a time.
#pragma once

#include <cstdint>

#include "solver/dem/contact_law.hpp"
#include "solver/dem/contact_parameters.hpp"
#include "solver/dem/contact_state.hpp"
#include "solver/dem/integrator.hpp"
#include "solver/dem/neighbor_list.hpp"
#include "solver/core/vec3.hpp"

namespace saltus::solver {

// What DemSystem::compute_forces_all's pair loop reads and writes.
struct PairKernelArgs {
  const Vec3* position = nullptr;
  const double* radius = nullptr;
  const Vec3* velocity = nullptr;          // predicted full-step velocity
  const Vec3* angular_velocity = nullptr;  // predicted full-step angular velocity
  const std::uint32_t* first = nullptr;
  const std::uint32_t* second = nullptr;
  const Vec3* shift = nullptr;
  const double* stiffness = nullptr;
  const double* damping = nullptr;
  // Every pair has stiffness[0] and damping[0] (monodisperse grains, none fixed): the
  // vector paths splat them instead of streaming the two arrays.
  bool uniform_parameters = false;
  ContactState* state = nullptr;
  // Where a pair into a later chunk (second grain at or past own_end) writes its new history.
  ContactState* next_state = nullptr;
  PairForce* pair_force = nullptr;  // stored only where store_all_pair_forces
  bool store_all_pair_forces = false;
  // The sums of the caller's chunk's grains [.., own_end): pair forces are added into them
  // in pair order, as the scalar loop does. A second grain at or past own_end belongs to a
  // later chunk, which adds the pair itself (as a ghost, PairPartition).
  std::uint32_t own_end = 0;
  Vec3* force_sum = nullptr;
  Vec3* torque_sum = nullptr;
  std::uint16_t* contact_sum = nullptr;
  // Screen each group for reach first and run the law only on the pairs in reach, packed
  // (DemSettings::pair_screen); the same results either way.
  bool screen = true;
};

// The widest vector path this CPU runs: 8 (AVX-512), 4 (AVX2) or 1 (none: scalar only).
int pair_kernel_lanes();

// Evaluates pairs from `begin` in groups of `lanes` (8 or 4, at most pair_kernel_lanes())
// while a whole group fits before `end` and none of its pairs is bonded, exactly as the
// scalar loop would; returns the first pair it did not evaluate (== begin for lanes 1).
// Raises worst_ratio to the largest overlap / smaller diameter among the pairs in reach.
std::uint32_t evaluate_unbonded_pairs(int lanes, const ContactLaw& law, const PairKernelArgs& a,
                                      std::uint32_t begin, std::uint32_t end,
                                      double& worst_ratio);

// Evaluates the ghost pairs ghosts[begin..end) (pair indices of earlier chunks, ascending)
// in groups of `lanes` while a whole group fits and none of its pairs is bonded, adding
// each into its second grain's sums only and writing no history, exactly as the scalar
// ghost loop would; returns the first ghost it did not evaluate (== begin for lanes 1).
std::uint32_t evaluate_ghost_pairs(int lanes, const ContactLaw& law, const PairKernelArgs& a,
                                   const std::uint32_t* ghosts, std::uint32_t begin,
                                   std::uint32_t end);


// The first half kick and the drift of grains [begin, end) in groups of `lanes` (8 or 4;
// 1: none), then their predicted full-step velocities, exactly as the scalar loop; returns the first grain it did not advance. Raises moved2 to the largest squared
// displacement since the last rebuild among the grains that moved.
std::ptrdiff_t kick_grains(int lanes, const KickArgs& a, std::ptrdiff_t begin,
                           std::ptrdiff_t end, double& moved2);

// What DemSystem::compute_forces_all's grain finish reads and writes.
struct FinishArgs {
  const Vec3* force_sum = nullptr;
  const Vec3* torque_sum = nullptr;
  std::uint16_t* contact_sum = nullptr;
  const std::uint8_t* flags = nullptr;
  const double* radius = nullptr;
  const Vec3* position = nullptr;
  // The flat wall at z = 0 (nullptr: none): each grain's contact with it, by `law` with
  // k_n from `stiffness` and c_n from `zeta` and the grain's mass, the dashpots seeing the
  // predicted full-step velocities (DemSystem's add_wall_contact).
  ContactState* wall_state = nullptr;
  const ContactLaw* law = nullptr;
  const StiffnessModel* stiffness = nullptr;
  double zeta = 0.0;
  const double* mass = nullptr;
  const Vec3* predicted_velocity = nullptr;
  const Vec3* predicted_angular_velocity = nullptr;
  const double* inv_mass = nullptr;
  const double* inv_inertia = nullptr;
  Vec3* force = nullptr;
  Vec3* torque = nullptr;
  std::uint16_t* contact_count = nullptr;
  Vec3* velocity = nullptr;
  Vec3* angular_velocity = nullptr;
  double time_step = 0.0;
  double gravity = 0.0;
  bool freeze_rotation = false;
  // With a kick: leave force, torque (the fused pair sums) and contact_sum at zero for the
  // next pass instead of storing the force and torque (the kick has them).
  bool zero_sums = false;
};

// The finish of grains i..i+lanes-1 (their pair sums and wall contacts, then the second
// half kick), exactly as the scalar finish, when none of them is asleep or stands at or
// below the wall (lanes 8 or 4; 1: never): returns whether it did. Lowers first_bad to the
// first grain whose velocity became non-finite and raises worst_ratio to the largest wall
// overlap / diameter. With `kick`, it then kicks and drifts the same grains for the next
// step, exactly as kick_grains, raising moved2.
bool finish_grains(int lanes, const FinishArgs& a, std::ptrdiff_t i, std::ptrdiff_t& first_bad,
                   double& worst_ratio, const KickArgs* kick, double& moved2);

}  // namespace saltus::solver
