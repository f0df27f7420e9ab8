// Chooses the vector pair path this CPU runs (pair_kernel.hpp).
#include "solver/pair_kernel.hpp"

namespace saltus::solver {

#if defined(__x86_64__) && defined(__GNUC__)

std::uint32_t evaluate_pairs_avx2(const ContactLaw& law, const PairKernelArgs& a,
                                  std::uint32_t begin, std::uint32_t end, double& worst_ratio);
std::uint32_t evaluate_pairs_avx512(const ContactLaw& law, const PairKernelArgs& a,
                                    std::uint32_t begin, std::uint32_t end, double& worst_ratio);

int pair_kernel_lanes() {
  static const int lanes = [] {
    __builtin_cpu_init();
    if (__builtin_cpu_supports("avx512f") && __builtin_cpu_supports("avx512dq")) return 8;
    if (__builtin_cpu_supports("avx2")) return 4;
    return 1;
  }();
  return lanes;
}

std::uint32_t evaluate_unbonded_pairs(int lanes, const ContactLaw& law, const PairKernelArgs& a,
                                      std::uint32_t begin, std::uint32_t end,
                                      double& worst_ratio) {
  if (lanes >= 8) return evaluate_pairs_avx512(law, a, begin, end, worst_ratio);
  if (lanes >= 4) return evaluate_pairs_avx2(law, a, begin, end, worst_ratio);
  return begin;
}

#else

int pair_kernel_lanes() { return 1; }

std::uint32_t evaluate_unbonded_pairs(int, const ContactLaw&, const PairKernelArgs&,
                                      std::uint32_t begin, std::uint32_t, double&) {
  return begin;
}

#endif

}  // namespace saltus::solver
