// The pair loop's vector path: unbonded grain pairs eight (AVX-512) or four (AVX2) at a
// time, the widest the CPU has, chosen at run time, so the default build stays portable. It is the scalar
// ContactLaw (contact_law.hpp) bit for bit: the same IEEE operations in the same order, no
// fused multiply-add, each branch of the law a blend of both outcomes. Bonded pairs and
// parallel bonds stay on the scalar path.
#pragma once

#include <cstdint>

#include "solver/contact_law.hpp"
#include "solver/contact_state.hpp"
#include "solver/neighbor_list.hpp"
#include "solver/vec3.hpp"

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
  ContactState* state = nullptr;
  PairForce* pair_force = nullptr;
  // Sums of the grains whose pairs all lie in the caller's chunk (shared[i] == 0): pair
  // forces are added into them in pair order, as the scalar loop does.
  const std::uint8_t* shared = nullptr;
  Vec3* force_sum = nullptr;
  Vec3* torque_sum = nullptr;
  std::uint16_t* contact_sum = nullptr;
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

}  // namespace saltus::solver
