// The vector pair path for AVX-512 (F and DQ), eight pairs at a time
// (pair_kernel_impl.hpp).
#include <algorithm>
#include <cstdint>

#include "solver/pair_kernel.hpp"

#if defined(__x86_64__) && defined(__GNUC__)
#include <immintrin.h>

namespace saltus::solver {
namespace {

#pragma GCC push_options
#pragma GCC target("avx2,avx512f,avx512dq")
// GCC 12's AVX-512 intrinsics fill unused inputs with _mm512_undefined_pd(), which
// -Wmaybe-uninitialized reports at every use (GCC bug 105593).
#pragma GCC diagnostic ignored "-Wmaybe-uninitialized"

#include "solver/pair_kernel_impl.hpp"

struct Avx512 {
  using V = __v8df;  // __m512d without the may_alias attribute (lost in template arguments)
  using M = __mmask8;
  static constexpr int kLanes = 8;

  static V splat(double x) { return _mm512_set1_pd(x); }
  static V zero() { return _mm512_setzero_pd(); }
  static V negate(V a) { return _mm512_xor_pd(a, _mm512_set1_pd(-0.0)); }
  static V sqrt(V a) { return _mm512_sqrt_pd(a); }
  static V min(V a, V b) { return _mm512_min_pd(a, b); }
  static V load(const double* p) { return _mm512_loadu_pd(p); }
  static void store(double* p, V v) { _mm512_store_pd(p, v); }
  static M less(V a, V b) { return _mm512_cmp_pd_mask(a, b, _CMP_LT_OQ); }
  static M less_equal(V a, V b) { return _mm512_cmp_pd_mask(a, b, _CMP_LE_OQ); }
  static M greater(V a, V b) { return _mm512_cmp_pd_mask(a, b, _CMP_GT_OQ); }
  static M not_greater_equal(V a, V b) { return _mm512_cmp_pd_mask(a, b, _CMP_NGE_UQ); }
  static V select(V a, V b, M m) { return _mm512_mask_blend_pd(m, a, b); }
  static M both(M a, M b) { return static_cast<M>(a & b); }
  static M first_not(M a, M b) { return static_cast<M>(~a & b); }
  static unsigned bits(M m) { return m; }
  static M from_bits(unsigned b) { return static_cast<M>(b); }

  // Eight Vec3 as three component vectors: two four-lane transposes joined.
  static V join(__v4df lo, __v4df hi) {
    return _mm512_insertf64x4(_mm512_zextpd256_pd512(lo), hi, 1);
  }
  static Wide3<V> transpose(const double* const (&p)[8]) {
    const Wide3<__v4df> lo = transpose4(p[0], p[1], p[2], p[3]);
    const Wide3<__v4df> hi = transpose4(p[4], p[5], p[6], p[7]);
    return {join(lo.x, hi.x), join(lo.y, hi.y), join(lo.z, hi.z)};
  }
  static Wide3<V> gather3(const Vec3* base, const std::uint32_t* idx) {
    const double* const p[8] = {&base[idx[0]].x, &base[idx[1]].x, &base[idx[2]].x,
                                &base[idx[3]].x, &base[idx[4]].x, &base[idx[5]].x,
                                &base[idx[6]].x, &base[idx[7]].x};
    return transpose(p);
  }
  static Wide3<V> contiguous3(const Vec3* q) {
    const double* const p[8] = {&q[0].x, &q[1].x, &q[2].x, &q[3].x,
                                &q[4].x, &q[5].x, &q[6].x, &q[7].x};
    return transpose(p);
  }
  static Wide3<V> transpose_states(const ContactState* s) {
    const double* const p[8] = {&s[0].shear_force.x, &s[1].shear_force.x, &s[2].shear_force.x,
                                &s[3].shear_force.x, &s[4].shear_force.x, &s[5].shear_force.x,
                                &s[6].shear_force.x, &s[7].shear_force.x};
    return transpose(p);
  }
  static V gather(const double* base, const std::uint32_t* idx) {
    return _mm512_set_pd(base[idx[7]], base[idx[6]], base[idx[5]], base[idx[4]], base[idx[3]],
                         base[idx[2]], base[idx[1]], base[idx[0]]);
  }
};

// Eight consecutive Vec3 (24 doubles from p) as component vectors, and back.
Wide3<__v8df> load8(const Vec3* p) {
  const double* d = &p->x;
  const __m512d a = _mm512_loadu_pd(d), b = _mm512_loadu_pd(d + 8), c = _mm512_loadu_pd(d + 16);
  // Lanes of a|b (indices 0-15) first, then the last ones from c (indices 8-15 of the second step).
  const __m512d x = _mm512_permutex2var_pd(a, _mm512_set_epi64(0, 0, 15, 12, 9, 6, 3, 0), b);
  const __m512d y = _mm512_permutex2var_pd(a, _mm512_set_epi64(0, 0, 0, 13, 10, 7, 4, 1), b);
  const __m512d z = _mm512_permutex2var_pd(a, _mm512_set_epi64(0, 0, 0, 14, 11, 8, 5, 2), b);
  return {_mm512_permutex2var_pd(x, _mm512_set_epi64(13, 10, 5, 4, 3, 2, 1, 0), c),
          _mm512_permutex2var_pd(y, _mm512_set_epi64(14, 11, 8, 4, 3, 2, 1, 0), c),
          _mm512_permutex2var_pd(z, _mm512_set_epi64(15, 12, 9, 4, 3, 2, 1, 0), c)};
}
void store8(Vec3* p, const Wide3<__v8df>& v) {
  double* d = &p->x;
  // x and y (indices 0-7, 8-15) first, then z (indices 8-15 of the second step).
  const __m512d a = _mm512_permutex2var_pd(v.x, _mm512_set_epi64(10, 2, 0, 9, 1, 0, 8, 0), v.y);
  const __m512d b = _mm512_permutex2var_pd(v.x, _mm512_set_epi64(5, 0, 12, 4, 0, 11, 3, 0), v.y);
  const __m512d c = _mm512_permutex2var_pd(v.x, _mm512_set_epi64(0, 15, 7, 0, 14, 6, 0, 13), v.y);
  _mm512_storeu_pd(d, _mm512_permutex2var_pd(a, _mm512_set_epi64(7, 6, 9, 4, 3, 8, 1, 0), v.z));
  _mm512_storeu_pd(d + 8,
                   _mm512_permutex2var_pd(b, _mm512_set_epi64(7, 12, 5, 4, 11, 2, 1, 10), v.z));
  _mm512_storeu_pd(d + 16,
                   _mm512_permutex2var_pd(c, _mm512_set_epi64(15, 6, 5, 14, 3, 2, 13, 0), v.z));
}

// A half kick of the moving lanes, as in DemSystem: v += (dt/2 / m) F, v_z -= (dt/2) g,
// w += (dt/2 / J) T unless rotation is frozen.
void half_kick(Wide3<__v8df>& v, Wide3<__v8df>& w, const Wide3<__v8df>& f,
               const Wide3<__v8df>& t, __v8df half_im, __v8df half_ii, __v8df half_g,
               __mmask8 moves, bool freeze_rotation) {
  using S = Avx512;
  Wide3<__v8df> kicked = add(v, scale(f, half_im));
  kicked.z = kicked.z - half_g;
  v = select3<S>(v, kicked, moves);
  if (!freeze_rotation) w = select3<S>(w, add(w, scale(t, half_ii)), moves);
}

}  // namespace

// DemSystem::kick_and_drift_over<false>, eight grains at a time, the same operations in
// the same order: a grain that is fixed, asleep or in free flight keeps x, v and w.
std::ptrdiff_t kick_grains_avx512(const KickArgs& a, std::ptrdiff_t i, std::ptrdiff_t end,
                                  double& moved2) {
  using S = Avx512;
  using V = S::V;
  using V3 = Wide3<V>;
  const double half_step = 0.5 * a.time_step;
  const V dt = S::splat(a.time_step), half = S::splat(half_step);
  const V half_g = S::splat(half_step * a.gravity), zero = S::zero();
  V most = S::splat(moved2);
  for (; i + 8 <= end; i += 8) {
    unsigned still_bits = 0;
    for (int l = 0; l < 8; ++l) {
      const bool still = (a.flags[i + l] & (kFixed | kAsleep | kFlying)) != 0;
      still_bits |= static_cast<unsigned>(still) << l;
    }
    const S::M moves = S::from_bits(~still_bits & 0xffu);
    const V im = S::load(a.inv_mass + i), ii = S::load(a.inv_inertia + i);
    const V3 f = load8(a.force + i), t = load8(a.torque + i);
    V3 v = load8(a.velocity + i), w = load8(a.angular_velocity + i);
    if (moves) {
      half_kick(v, w, f, t, half * im, half * ii, half_g, moves, a.freeze_rotation);
      const V3 x = load8(a.position + i);
      const V3 drifted = add(x, scale(v, dt));
      store8(a.position + i, select3<S>(x, drifted, moves));
      store8(a.velocity + i, v);
      store8(a.angular_velocity + i, w);
      const V3 moved = sub(drifted, load8(a.reference_position + i));
      const V d2 = wdot(moved, moved);
      most = S::select(most, d2, S::both(moves, S::less(most, d2)));
    }
    // full_step_velocity and the predicted spin
    V3 u = add(v, scale(f, half * im));
    u.z = S::select(u.z, u.z - half_g, S::less(zero, im));
    store8(a.predicted_velocity + i, u);
    store8(a.predicted_angular_velocity + i, add(w, scale(t, half * ii)));
  }
  alignas(64) double lanes[8];
  S::store(lanes, most);
  for (const double d2 : lanes) moved2 = std::max(moved2, d2);
  return i;
}

// The fused finish of compute_forces_all for eight grains that are neither shared, asleep
// nor on the wall: force and torque from the pair sums, then second_half_kick unless the
// grain is fixed or in free flight, the same operations in the same order.
bool finish_grains_avx512(const FinishArgs& a, std::ptrdiff_t i, std::ptrdiff_t& first_bad) {
  using S = Avx512;
  using V = S::V;
  using V3 = Wide3<V>;
  unsigned still_bits = 0;
  for (int l = 0; l < 8; ++l) {
    if (a.shared[i + l] || (a.flags[i + l] & kAsleep)) return false;
    if (a.wall_state) {
      // add_wall_contact: no contact unless overlap > 0 and not fixed; a stale history
      // would need clearing, which the scalar finish does.
      const bool fixed = (a.flags[i + l] & kFixed) != 0;
      if (a.wall_state[i + l].flags || (a.radius[i + l] - a.position[i + l].z > 0.0 && !fixed))
        return false;
    }
    still_bits |= static_cast<unsigned>((a.flags[i + l] & (kFixed | kFlying)) != 0) << l;
  }
  const V3 f = load8(a.force_sum + i), t = load8(a.torque_sum + i);
  for (int l = 0; l < 8; ++l) a.contact_count[i + l] = a.contact_sum[i + l];
  store8(a.force + i, f);
  store8(a.torque + i, t);
  const S::M moves = S::from_bits(~still_bits & 0xffu);
  if (!moves) return true;
  const double half_step = 0.5 * a.time_step;
  const V half = S::splat(half_step), half_g = S::splat(half_step * a.gravity);
  const V im = S::load(a.inv_mass + i), ii = S::load(a.inv_inertia + i);
  V3 v = load8(a.velocity + i), w = load8(a.angular_velocity + i);
  half_kick(v, w, f, t, half * im, half * ii, half_g, moves, a.freeze_rotation);
  store8(a.velocity + i, v);
  store8(a.angular_velocity + i, w);
  // std::isfinite(v.x + v.y + v.z + w.x + w.y + w.z): s - s is 0 exactly when s is finite.
  const V sum = v.x + v.y + v.z + w.x + w.y + w.z;
  const unsigned finite = _mm512_cmp_pd_mask(sum - sum, S::zero(), _CMP_EQ_OQ);
  const unsigned bad = moves & ~finite & 0xffu;
  if (bad) first_bad = std::min(first_bad, i + __builtin_ctz(bad));
  return true;
}

std::uint32_t evaluate_pairs_avx512(const ContactLaw& law, const PairKernelArgs& a,
                                    std::uint32_t begin, std::uint32_t end,
                                    double& worst_ratio) {
  return evaluate_pairs<Avx512>(law, a, begin, end, worst_ratio);
}

#pragma GCC pop_options

}  // namespace saltus::solver

#endif
