// The vector pair path (pair_kernel.hpp). Each statement mirrors one of the scalar loop
// (dem_system.cpp compute_forces_all) or of ContactLaw::force, in the same order of
// operations, so that the two paths agree bit for bit; the comments name the scalar step.
#include "solver/pair_kernel.hpp"

#include <algorithm>

#if defined(__x86_64__) && defined(__GNUC__)
#include <immintrin.h>
#define SALTUS_PAIR_KERNEL_AVX2 1
#endif

namespace saltus::solver {

#ifdef SALTUS_PAIR_KERNEL_AVX2
namespace {

// Everything below the pragma is compiled for AVX2 and has internal linkage, so no
// AVX2 copy of an inline function can stand in for the portable one elsewhere.
#pragma GCC push_options
#pragma GCC target("avx2")

using V = __m256d;
struct V3 {
  V x, y, z;
};

[[gnu::always_inline]] inline V splat(double s) { return _mm256_set1_pd(s); }
[[gnu::always_inline]] inline V negate(V a) { return _mm256_xor_pd(a, _mm256_set1_pd(-0.0)); }
[[gnu::always_inline]] inline V less(V a, V b) { return _mm256_cmp_pd(a, b, _CMP_LT_OQ); }
// mask ? b : a, lane by lane
[[gnu::always_inline]] inline V select(V a, V b, V mask) { return _mm256_blendv_pd(a, b, mask); }
[[gnu::always_inline]] inline V3 select(const V3& a, const V3& b, V mask) {
  return {select(a.x, b.x, mask), select(a.y, b.y, mask), select(a.z, b.z, mask)};
}

[[gnu::always_inline]] inline V3 add(const V3& a, const V3& b) {
  return {a.x + b.x, a.y + b.y, a.z + b.z};
}
[[gnu::always_inline]] inline V3 sub(const V3& a, const V3& b) {
  return {a.x - b.x, a.y - b.y, a.z - b.z};
}
[[gnu::always_inline]] inline V3 scale(const V3& a, V s) { return {a.x * s, a.y * s, a.z * s}; }
[[gnu::always_inline]] inline V vdot(const V3& a, const V3& b) {
  return a.x * b.x + a.y * b.y + a.z * b.z;
}
[[gnu::always_inline]] inline V3 vcross(const V3& a, const V3& b) {
  return {a.y * b.z - a.z * b.y, a.z * b.x - a.x * b.z, a.x * b.y - a.y * b.x};
}

// Four Vec3 (lanes 0..3) as three component vectors. The masked loads read exactly the
// 24 bytes of each Vec3, never past an array's end.
[[gnu::always_inline]] inline V3 transpose(const Vec3* p0, const Vec3* p1, const Vec3* p2,
                                           const Vec3* p3) {
  const __m256i xyz = _mm256_set_epi64x(0, -1, -1, -1);
  const V a0 = _mm256_maskload_pd(&p0->x, xyz), a1 = _mm256_maskload_pd(&p1->x, xyz);
  const V a2 = _mm256_maskload_pd(&p2->x, xyz), a3 = _mm256_maskload_pd(&p3->x, xyz);
  const V t0 = _mm256_unpacklo_pd(a0, a1);  // x0 x1 z0 z1
  const V t1 = _mm256_unpackhi_pd(a0, a1);  // y0 y1 0 0
  const V t2 = _mm256_unpacklo_pd(a2, a3);  // x2 x3 z2 z3
  const V t3 = _mm256_unpackhi_pd(a2, a3);  // y2 y3 0 0
  return {_mm256_permute2f128_pd(t0, t2, 0x20), _mm256_permute2f128_pd(t1, t3, 0x20),
          _mm256_permute2f128_pd(t0, t2, 0x31)};
}
[[gnu::always_inline]] inline V3 gather(const Vec3* base, const std::uint32_t* idx) {
  return transpose(base + idx[0], base + idx[1], base + idx[2], base + idx[3]);
}
[[gnu::always_inline]] inline V gather(const double* base, const std::uint32_t* idx) {
  return _mm256_set_pd(base[idx[3]], base[idx[2]], base[idx[1]], base[idx[0]]);
}

struct Lanes {
  alignas(32) double force[3][4];
  alignas(32) double torque_first[3][4];
  alignas(32) double torque_second[3][4];
  alignas(32) double elastic[3][4];
  alignas(32) double ratio[4];
};

[[gnu::always_inline]] inline void store(double (&out)[3][4], const V3& v) {
  _mm256_store_pd(out[0], v.x);
  _mm256_store_pd(out[1], v.y);
  _mm256_store_pd(out[2], v.z);
}
[[gnu::always_inline]] inline Vec3 lane(const double (&in)[3][4], int l) {
  return {in[0][l], in[1][l], in[2][l]};
}

std::uint32_t evaluate_avx2(const ContactLaw& law, const PairKernelArgs& a, std::uint32_t k,
                            std::uint32_t end, double& worst_ratio) {
  const V zero = _mm256_setzero_pd(), one = splat(1.0), half = splat(0.5), two = splat(2.0);
  const V3 zero3{zero, zero, zero};
  const V dt = splat(law.time_step), friction = splat(law.friction);
  const V ks_ratio = splat(law.tangential_stiffness_ratio);
  const V cs_ratio = splat(law.tangential_damping_ratio);
  const bool onset_on = law.time_step > 0.0;
  Lanes out;
  // The sums of the current row's first grain stay in registers: pairs are sorted by
  // their first grain, and every pair in which it is second lies in an earlier row, so
  // loading its sums at the row's start and storing them at its end adds in pair order.
  std::uint32_t row = UINT32_MAX;
  bool row_sums = false;
  Vec3 row_force, row_torque;
  std::uint16_t row_contacts = 0;
  auto flush = [&] {
    if (!row_sums) return;
    a.force_sum[row] = row_force;
    a.torque_sum[row] = row_torque;
    a.contact_sum[row] = row_contacts;
  };
  for (; k + 4 <= end; k += 4) {
    ContactState* s = a.state + k;
    const std::uint8_t flags[4] = {s[0].flags, s[1].flags, s[2].flags, s[3].flags};
    if ((flags[0] | flags[1] | flags[2] | flags[3]) & kBonded) break;
    const std::uint32_t* i = a.first + k;
    const std::uint32_t* j = a.second + k;

    // d = x_j + shift - x_i; the pair is in reach unless |d|^2 >= (R_i + R_j)^2.
    const V3 xi = gather(a.position, i), xj = gather(a.position, j);
    const V3 shift = transpose(a.shift + k, a.shift + k + 1, a.shift + k + 2, a.shift + k + 3);
    const V3 d = sub(add(xj, shift), xi);
    const V ri = gather(a.radius, i), rj = gather(a.radius, j);
    const V reach = ri + rj;
    const V dist2 = vdot(d, d);
    const int near = _mm256_movemask_pd(_mm256_cmp_pd(dist2, reach * reach, _CMP_NGE_UQ));
    if (near == 0) {
      for (int l = 0; l < 4; ++l)
        if (flags[l]) s[l].flags = 0;
      continue;
    }

    const V dist = _mm256_sqrt_pd(dist2);
    const V3 n = scale(d, one / dist);
    const V overlap = reach - dist;
    const V arm_i = ri - half * overlap, arm_j = rj - half * overlap;
    const V3 vi = gather(a.velocity, i), vj = gather(a.velocity, j);
    const V3 wi = gather(a.angular_velocity, i), wj = gather(a.angular_velocity, j);
    const V3 cv = sub(sub(vj, scale(vcross(wj, n), arm_j)), add(vi, scale(vcross(wi, n), arm_i)));

    // ContactLaw::force, unbonded.
    const V normal_speed = vdot(cv, n);
    const V3 tv = sub(cv, scale(n, normal_speed));
    const V touching = _mm256_castsi256_pd(_mm256_set_epi64x(
        -static_cast<long long>(flags[3] & kTouching), -static_cast<long long>(flags[2] & kTouching),
        -static_cast<long long>(flags[1] & kTouching), -static_cast<long long>(flags[0] & kTouching)));
    V3 elastic = select(zero3, transpose(&s[0].shear_force, &s[1].shear_force, &s[2].shear_force,
                                         &s[3].shear_force),
                        touching);  // a new contact starts unstressed
    V onset = one;
    if (onset_on && _mm256_movemask_pd(touching) != 0xf) {
      const V approach = negate(normal_speed);
      const V q = overlap / (approach * dt);
      const V begins = _mm256_andnot_pd(
          touching, _mm256_and_pd(less(zero, approach), less(zero, overlap)));
      onset = select(one, half + select(one, q, less(q, one)), begins);
    }
    const V kn = _mm256_loadu_pd(a.stiffness + k), damping = _mm256_loadu_pd(a.damping + k);
    const V cn = damping * onset;
    const V ks = kn * ks_ratio, cs = damping * cs_ratio * onset;

    // TangentialLaw::trial
    const V before2 = vdot(elastic, elastic);
    V3 turned = sub(elastic, scale(n, vdot(elastic, n)));
    const V after2 = vdot(turned, turned);
    turned = select(turned, scale(turned, _mm256_sqrt_pd(before2 / after2)), less(zero, after2));
    elastic = select(elastic, turned, less(zero, before2));
    elastic = sub(elastic, scale(tv, ks * dt));
    V3 shear = sub(elastic, scale(tv, cs));

    // NormalLaw::total, clamped; TangentialLaw::coulomb
    const V f_normal = kn * overlap - cn * normal_speed;
    const V fn = select(zero, f_normal, less(zero, f_normal));
    const V f2 = vdot(shear, shear);
    const V limit = friction * fn;
    const V slip = _mm256_cmp_pd(f2, limit * limit, _CMP_GT_OQ);
    if (_mm256_movemask_pd(slip)) {
      const V factor = select(zero, limit / _mm256_sqrt_pd(f2), less(zero, f2));
      const V3 capped = scale(shear, factor);
      elastic = select(elastic, add(capped, scale(tv, cs)), slip);
      shear = select(shear, capped, slip);
    }
    // A pair in reach with no overlap (rounding at |d| = R_i + R_j) ends its contact.
    const V ends = _mm256_cmp_pd(overlap, zero, _CMP_LE_OQ);
    const V3 f = select(add(scale(n, fn), shear), zero3, ends);
    elastic = select(elastic, zero3, ends);
    const V3 nxf = vcross(n, f);
    store(out.force, f);
    store(out.torque_first, sub(scale(nxf, negate(arm_i)), zero3));
    store(out.torque_second, add(scale(nxf, negate(arm_j)), zero3));
    store(out.elastic, elastic);
    _mm256_store_pd(out.ratio, overlap / (two * _mm256_min_pd(ri, rj)));
    const int ended = _mm256_movemask_pd(ends);

    for (int l = 0; l < 4; ++l) {
      ContactState& state = s[l];
      if (!((near >> l) & 1)) {
        if (flags[l]) state.flags = 0;
        continue;
      }
      const PairForce pf{lane(out.force, l), lane(out.torque_first, l),
                         lane(out.torque_second, l)};
      a.pair_force[k + l] = pf;
      worst_ratio = std::max(worst_ratio, out.ratio[l]);
      if ((ended >> l) & 1) {
        state = {};
        continue;
      }
      state.shear_force = lane(out.elastic, l);
      state.flags = kTouching;
      if (i[l] != row) {
        flush();
        row = i[l];
        row_sums = !a.shared[row];
        if (row_sums) {
          row_force = a.force_sum[row];
          row_torque = a.torque_sum[row];
          row_contacts = a.contact_sum[row];
        }
      }
      if (row_sums) {
        row_force -= pf.force_on_second;
        row_torque += pf.torque_first;
        ++row_contacts;
      }
      if (!a.shared[j[l]]) {
        a.force_sum[j[l]] += pf.force_on_second;
        a.torque_sum[j[l]] += pf.torque_second;
        ++a.contact_sum[j[l]];
      }
    }
  }
  flush();
  return k;
}

#pragma GCC pop_options
}  // namespace

bool pair_kernel_available() { return __builtin_cpu_supports("avx2"); }

std::uint32_t evaluate_unbonded_pairs(const ContactLaw& law, const PairKernelArgs& a,
                                      std::uint32_t begin, std::uint32_t end,
                                      double& worst_ratio) {
  return evaluate_avx2(law, a, begin, end, worst_ratio);
}

#else

bool pair_kernel_available() { return false; }

std::uint32_t evaluate_unbonded_pairs(const ContactLaw&, const PairKernelArgs&,
                                      std::uint32_t begin, std::uint32_t, double&) {
  return begin;
}

#endif

}  // namespace saltus::solver
