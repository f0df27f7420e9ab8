// The vector pair path for AVX2, four pairs at a time (pair_kernel_impl.hpp).
#include <algorithm>
#include <cstdint>

#include "solver/pair_kernel.hpp"

#if defined(__x86_64__) && defined(__GNUC__)
#include <immintrin.h>

namespace saltus::solver {
namespace {

#pragma GCC push_options
#pragma GCC target("avx2")

#include "solver/pair_kernel_impl.hpp"

struct Avx2 {
  using V = __v4df;  // __m256d without the may_alias attribute (lost in template arguments)
  using M = __v4df;  // all-ones lanes
  static constexpr int kLanes = 4;

  static V splat(double x) { return _mm256_set1_pd(x); }
  static V zero() { return _mm256_setzero_pd(); }
  static V negate(V a) { return _mm256_xor_pd(a, _mm256_set1_pd(-0.0)); }
  static V sqrt(V a) { return _mm256_sqrt_pd(a); }
  static V min(V a, V b) { return _mm256_min_pd(a, b); }
  static V load(const double* p) { return _mm256_loadu_pd(p); }
  static void store(double* p, V v) { _mm256_store_pd(p, v); }
  static M less(V a, V b) { return _mm256_cmp_pd(a, b, _CMP_LT_OQ); }
  static M less_equal(V a, V b) { return _mm256_cmp_pd(a, b, _CMP_LE_OQ); }
  static M greater(V a, V b) { return _mm256_cmp_pd(a, b, _CMP_GT_OQ); }
  static M not_greater_equal(V a, V b) { return _mm256_cmp_pd(a, b, _CMP_NGE_UQ); }
  static V select(V a, V b, M m) { return _mm256_blendv_pd(a, b, m); }
  static M both(M a, M b) { return _mm256_and_pd(a, b); }
  static M first_not(M a, M b) { return _mm256_andnot_pd(a, b); }
  static unsigned bits(M m) { return static_cast<unsigned>(_mm256_movemask_pd(m)); }
  static M from_bits(unsigned b) {
    const __m256i lane_bit = _mm256_set_epi64x(8, 4, 2, 1);
    const __m256i set = _mm256_and_si256(_mm256_set1_epi64x(b), lane_bit);
    return _mm256_castsi256_pd(_mm256_cmpeq_epi64(set, lane_bit));
  }

  static Wide3<V> gather3(const Vec3* base, const std::uint32_t* idx) {
    return transpose4(&base[idx[0]].x, &base[idx[1]].x, &base[idx[2]].x, &base[idx[3]].x);
  }
  static Wide3<V> contiguous3(const Vec3* p) {
    return transpose4(&p[0].x, &p[1].x, &p[2].x, &p[3].x);
  }
  static Wide3<V> transpose_states(const ContactState* s) {
    return transpose4(&s[0].shear_force.x, &s[1].shear_force.x, &s[2].shear_force.x,
                      &s[3].shear_force.x);
  }
  static V gather(const double* base, const std::uint32_t* idx) {
    return _mm256_set_pd(base[idx[3]], base[idx[2]], base[idx[1]], base[idx[0]]);
  }
};

}  // namespace

std::uint32_t evaluate_pairs_avx2(const ContactLaw& law, const PairKernelArgs& a,
                                  std::uint32_t begin, std::uint32_t end, double& worst_ratio) {
  return evaluate_pairs<Avx2>(law, a, begin, end, worst_ratio);
}

#pragma GCC pop_options

}  // namespace saltus::solver

#endif
