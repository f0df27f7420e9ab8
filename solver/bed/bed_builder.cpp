#include "solver/bed/bed_builder.hpp"

#include <algorithm>
#include <array>
#include <cmath>
#include <limits>
#include <numbers>
#include <random>
#include <vector>

#include "solver/bed/bed_surface.hpp"

namespace saltus::solver {

namespace {

constexpr double kEps = 1e-12;
constexpr double kNone = std::numeric_limits<double>::infinity();

// Grains deposited so far, with a column grid in x and y for neighbour look-ups.
class Deposit {
 public:
  Deposit(const PeriodicBox& box, double max_radius, double density)
      : box_(box), density_(density) {
    nx_ = std::max(1, static_cast<int>(box.length / (2.0 * max_radius)));
    ny_ = std::max(1, static_cast<int>(box.width / (2.0 * max_radius)));
    cells_.resize(static_cast<std::size_t>(nx_) * ny_);
    top_.assign(cells_.size(), 0.0);
  }

  std::size_t add(const Vec3& at, double radius, bool fixed) {
    Vec3 x = at;
    PeriodicBox::wrap(x.x, box_.length);
    PeriodicBox::wrap(x.y, box_.width);
    const std::size_t i = grains.add(x, radius, density_, fixed ? kFixed : 0);
    const std::size_t c = cell_of(x);
    cells_[c].push_back(static_cast<std::uint32_t>(i));
    top_[c] = std::max(top_[c], x.z + radius);
    return i;
  }

  // Grains whose horizontal distance to `at` may be below radius + R_j: the 3x3 columns.
  template <class Visit>
  void near(const Vec3& at, Visit visit) const {
    Vec3 x = at;
    PeriodicBox::wrap(x.x, box_.length);
    PeriodicBox::wrap(x.y, box_.width);
    const int cx = cell_x(x.x), cy = cell_y(x.y);
    std::array<int, 3> xs{}, ys{};
    int n_xs = 0, n_ys = 0;
    for (int d = -1; d <= 1; ++d) {
      const int wx = ((cx + d) % nx_ + nx_) % nx_, wy = ((cy + d) % ny_ + ny_) % ny_;
      if (std::find(xs.begin(), xs.begin() + n_xs, wx) == xs.begin() + n_xs) xs[n_xs++] = wx;
      if (std::find(ys.begin(), ys.begin() + n_ys, wy) == ys.begin() + n_ys) ys[n_ys++] = wy;
    }
    for (int a = 0; a < n_ys; ++a)
      for (int b = 0; b < n_xs; ++b)
        for (std::uint32_t j : cells_[static_cast<std::size_t>(ys[a]) * nx_ + xs[b]])
          visit(j, at + box_.separation(at, grains.position[j]));  // j's image near `at`
  }

  double lowest_column_top() const { return *std::min_element(top_.begin(), top_.end()); }
  double mean_column_top() const {
    double sum = 0.0;
    for (double t : top_) sum += t;
    return sum / static_cast<double>(top_.size());
  }

  Particles grains;

 private:
  int cell_x(double x) const { return std::min(nx_ - 1, static_cast<int>(x / box_.length * nx_)); }
  int cell_y(double y) const { return std::min(ny_ - 1, static_cast<int>(y / box_.width * ny_)); }
  std::size_t cell_of(const Vec3& x) const {
    return static_cast<std::size_t>(cell_y(x.y)) * nx_ + cell_x(x.x);
  }

  PeriodicBox box_;
  double density_;
  int nx_ = 1, ny_ = 1;
  std::vector<std::vector<std::uint32_t>> cells_;
  std::vector<double> top_;
};

// A supporting contact: a grain (its image position) or the floor (index -1).
struct Support {
  std::int64_t grain = -1;
  Vec3 center;         // image position of the supporting grain
  double reach = 0.0;  // R + R_j
};

// Smallest t in (t_min, t_max] with A sin t + B cos t = C, or kNone.
double first_root_sin_cos(double A, double B, double C, double t_min, double t_max) {
  const double K = std::hypot(A, B);
  if (K < kEps || std::abs(C) > K) return kNone;
  const double psi = std::atan2(A, B), delta = std::acos(std::clamp(C / K, -1.0, 1.0));
  double best = kNone;
  for (double root : {psi + delta, psi - delta}) {
    for (int wrap = -2; wrap <= 2; ++wrap) {
      const double t = root + 2.0 * std::numbers::pi * wrap;
      if (t > t_min + 1e-12 && t <= t_max && t < best) best = t;
    }
  }
  return best;
}

class Depositor {
 public:
  Depositor(Deposit& deposit, double floor_radius_offset)
      : deposit_(deposit), floor_(floor_radius_offset) {}

  // Drops a grain of radius R at (x, y) from above; returns its resting centre.
  Vec3 drop(double x, double y, double R, bool stick) {
    Vec3 c{x, y, kNone};
    Support first;
    if (!fall(c, R, {-2, -2, -2}, first)) return c;  // landed on the floor
    if (stick) return c;
    const Vec3 rolled = roll(c, R, first);
    // The rolling geometry can, in rare degenerate configurations (near-tangent circles),
    // end inside a neighbour; then the grain keeps its first contact, which never overlaps.
    return overlaps(rolled, R) ? c : rolled;
  }

  bool overlaps(const Vec3& at, double R) const {
    if (at.z < R * floor_ * (1.0 - 1e-9)) return true;
    bool bad = false;
    deposit_.near(at, [&](std::uint32_t j, const Vec3& q) {
      const double reach = R + deposit_.grains.radius[j];
      if (norm2(q - at) < reach * reach * (1.0 - 1e-9)) bad = true;
    });
    return bad;
  }

 private:
  // Falls vertically from c (c.z may be infinite) excluding grains in `skip`; sets c to the
  // first contact. Returns false when it lands on the floor.
  bool fall(Vec3& c, double R, std::array<std::int64_t, 3> skip, Support& hit) {
    double best = R * floor_;  // floor contact height of the centre
    hit = {};
    const Vec3 probe{c.x, c.y, 0.0};
    deposit_.near(probe, [&](std::uint32_t j, const Vec3& q) {
      if (j == skip[0] || j == skip[1] || j == skip[2]) return;
      const double reach = R + deposit_.grains.radius[j];
      const double dxy2 = (q.x - c.x) * (q.x - c.x) + (q.y - c.y) * (q.y - c.y);
      if (dxy2 >= reach * reach) return;
      const double z = q.z + std::sqrt(reach * reach - dxy2);
      if (z > best && z <= c.z + 1e-12) {
        best = z;
        hit = {static_cast<std::int64_t>(j), q, reach};
      }
    });
    c.z = best;
    return hit.grain >= 0;
  }

  Vec3 roll(Vec3 c, double R, Support a) {
    Support contacts[3] = {a, {}, {}};
    int count = 1;
    for (int transitions = 0; transitions < 64; ++transitions) {
      if (count == 1) {
        Support b;
        const int outcome = roll_on_one(c, R, contacts[0], b);
        if (outcome == 0) return c;  // floor
        if (outcome == 1) {
          contacts[1] = b;
          count = 2;
          continue;
        }
        // Left the grain at its equator: fall again.
        Support hit;
        if (!fall(c, R, {contacts[0].grain, -2, -2}, hit)) return c;
        contacts[0] = hit;
        count = 1;
        continue;
      }
      if (count == 2) {
        Support third;
        int drop = -1;
        const int outcome = roll_on_two(c, R, contacts[0], contacts[1], third, drop);
        if (outcome == 0) return c;  // floor or stable on two
        if (outcome == 1) {          // third contact
          contacts[2] = third;
          count = 3;
          continue;
        }
        // A contact pulls: roll on the other alone.
        contacts[0] = contacts[drop == 0 ? 1 : 0];
        count = 1;
        continue;
      }
      // Three contacts: stable if gravity is carried by compressive forces only.
      Vec3 n[3];
      for (int k = 0; k < 3; ++k) n[k] = (1.0 / contacts[k].reach) * (c - contacts[k].center);
      double coeff[3];
      if (!solve3(n, coeff)) return c;
      int worst = 0;
      for (int k = 1; k < 3; ++k)
        if (coeff[k] < coeff[worst]) worst = k;
      if (coeff[worst] >= 0.0) return c;
      // Drop the pulling contact, keep rolling on the other two.
      Support keep[2];
      int m = 0;
      for (int k = 0; k < 3; ++k)
        if (k != worst) keep[m++] = contacts[k];
      contacts[0] = keep[0];
      contacts[1] = keep[1];
      count = 2;
    }
    return c;
  }

  // Rolls down the sphere of reach `a` around a.center. Returns 0 on the floor, 1 at a second
  // contact (b), 2 when the grain leaves at the equator (c set there).
  int roll_on_one(Vec3& c, double R, const Support& a, Support& b) {
    const Vec3 rel = c - a.center;
    Vec3 h{rel.x, rel.y, 0.0};
    double hn = norm(h);
    if (hn < 1e-9 * a.reach) {  // balanced on top: nudge in a fixed direction
      h = {1.0, 0.0, 0.0};
      hn = 1.0;
    }
    h *= 1.0 / hn;
    const double rho = a.reach;
    const double theta0 = std::acos(std::clamp(rel.z / rho, -1.0, 1.0));
    const double theta_max = 0.5 * std::numbers::pi;
    double best = kNone;
    Support hit;
    deposit_.near(c, [&](std::uint32_t j, const Vec3& q) {
      if (static_cast<std::int64_t>(j) == a.grain) return;
      const double reach = R + deposit_.grains.radius[j];
      const Vec3 p = a.center - q;
      const double t = first_root_sin_cos(2 * rho * dot(p, h), 2 * rho * p.z,
                                          reach * reach - norm2(p) - rho * rho, theta0, theta_max);
      if (t < best) {
        best = t;
        hit = {static_cast<std::int64_t>(j), q, reach};
      }
    });
    const double floor_z = R * floor_;
    double floor_t = kNone;
    const double cf = (floor_z - a.center.z) / rho;
    if (std::abs(cf) <= 1.0) {
      const double t = std::acos(cf);
      if (t > theta0 && t <= theta_max) floor_t = t;
    }
    const double t = std::min({best, floor_t, theta_max});
    c = a.center + rho * (std::sin(t) * h + Vec3{0, 0, std::cos(t)});
    if (t == floor_t) return 0;
    if (t == best) {
      b = hit;
      return 1;
    }
    return 2;
  }

  // Rolls along the circle of points touching both a and b. Returns 0 when it rests (floor,
  // or stable at the circle's bottom), 1 at a third contact, 2 when contact `drop` (0 = a,
  // 1 = b) would have to pull.
  int roll_on_two(Vec3& c, double R, const Support& a, const Support& b, Support& third,
                  int& drop) {
    const Vec3 ab = b.center - a.center;
    const double D = norm(ab);
    const Vec3 u = (1.0 / D) * ab;
    const double s = (D * D + a.reach * a.reach - b.reach * b.reach) / (2 * D);
    const double rho = std::sqrt(std::max(0.0, a.reach * a.reach - s * s));
    const Vec3 m = a.center + s * u;
    Vec3 e1 = Vec3{0, 0, -1} + u.z * u;  // lowest direction on the circle
    if (norm(e1) < 1e-9) return 0;       // horizontal circle: no way down
    e1 *= 1.0 / norm(e1);
    const Vec3 e2 = cross(u, e1);
    const double phi0 = std::atan2(dot(c - m, e2), dot(c - m, e1));

    auto support_check = [&](const Vec3& at, const Vec3& tangent) {
      // z_perp = alpha n_a + beta n_b in the plane normal to the motion.
      const Vec3 z{0, 0, 1};
      const Vec3 zp = z - dot(z, tangent) * tangent;
      const Vec3 na = (1.0 / a.reach) * (at - a.center), nb = (1.0 / b.reach) * (at - b.center);
      const double g11 = dot(na, na), g12 = dot(na, nb), g22 = dot(nb, nb);
      const double r1 = dot(zp, na), r2 = dot(zp, nb), det = g11 * g22 - g12 * g12;
      if (std::abs(det) < 1e-14) return -1;
      const double alpha = (r1 * g22 - r2 * g12) / det, beta = (g11 * r2 - g12 * r1) / det;
      if (alpha < 0 && alpha <= beta) return 0;
      if (beta < 0) return 1;
      return -1;
    };
    if (std::abs(phi0) < 1e-9) {  // already at the bottom
      drop = support_check(c, e2);
      return drop < 0 ? 0 : 2;
    }
    const double direction = phi0 > 0 ? -1.0 : 1.0;  // towards phi = 0
    const Vec3 tangent = direction * (-std::sin(phi0) * e1 + std::cos(phi0) * e2);
    drop = support_check(c, tangent);
    if (drop >= 0) return 2;

    // Parametrize phi = phi0 + direction * tau, tau in (0, |phi0|].
    const double tau_max = std::abs(phi0);
    auto tau_of = [&](double A, double B, double C) {
      // A cos(phi) + B sin(phi) = C with phi = phi0 + dir tau:
      // cos(phi) = cos(phi0) cos(tau) - dir sin(phi0) sin(tau), sin(phi) = sin(phi0) cos(tau) + dir
      // cos(phi0) sin(tau)
      const double cs = std::cos(phi0), sn = std::sin(phi0);
      const double coef_sin = -A * direction * sn + B * direction * cs;
      const double coef_cos = A * cs + B * sn;
      return first_root_sin_cos(coef_sin, coef_cos, C, 0.0, tau_max);
    };
    double best = kNone;
    Support hit;
    deposit_.near(c, [&](std::uint32_t j, const Vec3& q) {
      if (static_cast<std::int64_t>(j) == a.grain || static_cast<std::int64_t>(j) == b.grain)
        return;
      const double reach = R + deposit_.grains.radius[j];
      const Vec3 p = m - q;
      const double t =
          tau_of(2 * rho * dot(p, e1), 2 * rho * dot(p, e2), reach * reach - norm2(p) - rho * rho);
      if (t < best) {
        best = t;
        hit = {static_cast<std::int64_t>(j), q, reach};
      }
    });
    // Floor: m.z + rho (cos(phi) e1.z + sin(phi) e2.z) = floor.
    const double floor_t = tau_of(rho * e1.z, rho * e2.z, R * floor_ - m.z);
    const double t = std::min({best, floor_t, tau_max});
    const double phi = phi0 + direction * t;
    c = m + rho * (std::cos(phi) * e1 + std::sin(phi) * e2);
    if (t == floor_t) return 0;
    if (t == best) {
      third = hit;
      return 1;
    }
    drop = support_check(c, e2);
    return drop < 0 ? 0 : 2;
  }

  static bool solve3(const Vec3 n[3], double out[3]) {
    // Solve [n0 n1 n2] x = z (columns are the normals) by Cramer's rule.
    const Vec3 z{0, 0, 1};
    const double det = dot(n[0], cross(n[1], n[2]));
    if (std::abs(det) < 1e-12) return false;
    out[0] = dot(z, cross(n[1], n[2])) / det;
    out[1] = dot(n[0], cross(z, n[2])) / det;
    out[2] = dot(n[0], cross(n[1], z)) / det;
    return true;
  }

  Deposit& deposit_;
  double floor_;  // floor contact height of a centre, in units of its radius (1: z = R)
};

}  // namespace

Particles deposit_grains(const BedRecipe& r, double sticking_fraction) {
  const SizeDistribution sizes(r.mean_diameter, r.std_diameter);
  std::mt19937_64 rng(r.seed);
  std::uniform_real_distribution<double> uniform(0.0, 1.0);
  Deposit deposit(r.box, 0.5 * sizes.max_diameter(), r.density);
  const double area = r.box.length * r.box.width;

  if (r.fixed_bottom_layer) {
    // Random sequential adsorption of a single layer resting on z = 0, then fixed.
    const double d = r.mean_diameter;
    const auto tries = static_cast<std::size_t>(40.0 * area / (d * d));
    for (std::size_t t = 0; t < tries; ++t) {
      const double radius = 0.5 * sizes.sample(rng);
      const Vec3 at{r.box.length * uniform(rng), r.box.width * uniform(rng), radius};
      bool free = true;
      deposit.near(at, [&](std::uint32_t j, const Vec3& q) {
        if (norm2(q - at) < std::pow(radius + deposit.grains.radius[j], 2) * (1 - 1e-12))
          free = false;
      });
      if (free) deposit.add(at, radius, true);
    }
  }

  Depositor depositor(deposit, 1.0);
  const double mean_volume = std::numbers::pi / 6.0 * std::pow(r.mean_diameter, 3) * 1.5;
  const auto max_grains =
      static_cast<std::size_t>(4.0 * area * (r.height + 4 * sizes.max_diameter()) / mean_volume) +
      100;
  // A rolling deposit grows until the mean column top reaches the target height and
  // nothing is removed (a grain removed from the top could leave a neighbour that leaned
  // on it without support). A sticky deposit has tall spikes: it grows until every column
  // reaches above the target, and the grains above it are removed (bonds hold leaners).
  // A levelled deposit also grows until every column reaches above the target; then a ruler
  // at the target takes every grain whose top is above it. A rolling grain rests on grains
  // below its centre, so what the ruler leaves is supported (of unequal sizes, nearly
  // always: the settling that follows seats the rest).
  const bool sticky = sticking_fraction > 0.0;
  auto growing = [&] {
    return sticky || r.level_surface ? deposit.lowest_column_top() < r.height + sizes.max_diameter()
                                     : deposit.mean_column_top() < r.height;
  };
  while (growing() && deposit.grains.size() < max_grains) {
    const double radius = 0.5 * sizes.sample(rng);
    const double x = r.box.length * uniform(rng), y = r.box.width * uniform(rng);
    const bool stick = uniform(rng) < sticking_fraction;
    const Vec3 at = depositor.drop(x, y, radius, stick);
    deposit.add(at, radius, false);
  }

  // Keep the grains (below the target, for a sticky deposit) that rest through a chain of
  // contacts on the bottom: sticky grains that hung from a removed grain would float.
  const auto& g = deposit.grains;
  const std::size_t n = g.size();
  std::vector<std::uint8_t> keep(n, 0);
  std::vector<std::uint32_t> queue;
  auto above = [&](std::size_t i) {
    if (r.level_surface) return g.position[i].z + g.radius[i] > r.height;
    return sticky && g.position[i].z > r.height;
  };
  for (std::size_t i = 0; i < n; ++i) {
    if (above(i)) continue;
    if (g.is_fixed(i) || g.position[i].z <= g.radius[i] * (1.0 + 1e-9)) {
      keep[i] = 1;
      queue.push_back(static_cast<std::uint32_t>(i));
    }
  }
  const double touch = 1e-6 * r.mean_diameter;
  for (std::size_t head = 0; head < queue.size(); ++head) {
    const std::uint32_t i = queue[head];
    deposit.near(g.position[i], [&](std::uint32_t j, const Vec3& q) {
      if (keep[j] || above(j)) return;
      if (norm(q - g.position[i]) <= g.radius[i] + g.radius[j] + touch) {
        keep[j] = 1;
        queue.push_back(j);
      }
    });
  }
  // The kept grains in Morton (Z-curve) order of <d>-sized cells: grains that are close in
  // space are close in memory, and so are their pairs in the neighbour list. A splash or a
  // saltation impact wakes a compact patch of the bed; in deposition order its grains and
  // pairs lay scattered over the whole arrays (a cache miss per pair on a 2x10^4 grain bed).
  auto spread = [](std::uint64_t v) {  // the low 21 bits of v, two zero bits between each
    v &= 0x1fffffULL;
    v = (v | v << 32) & 0x1f00000000ffffULL;
    v = (v | v << 16) & 0x1f0000ff0000ffULL;
    v = (v | v << 8) & 0x100f00f00f00f00fULL;
    v = (v | v << 4) & 0x10c30c30c30c30c3ULL;
    v = (v | v << 2) & 0x1249249249249249ULL;
    return v;
  };
  auto cell = [&](double coordinate) {
    return static_cast<std::uint64_t>(std::max(0.0, std::floor(coordinate / r.mean_diameter)));
  };
  std::vector<std::pair<std::uint64_t, std::uint32_t>> order;
  order.reserve(queue.size());
  for (std::size_t i = 0; i < n; ++i) {
    if (!keep[i]) continue;
    const Vec3& x = g.position[i];
    order.emplace_back(spread(cell(x.x)) | spread(cell(x.y)) << 1 | spread(cell(x.z)) << 2,
                       static_cast<std::uint32_t>(i));
  }
  std::sort(order.begin(), order.end());
  Particles bed;
  bed.reserve(order.size());
  for (const auto& [code, i] : order) bed.add(g.position[i], g.radius[i], r.density, g.flags[i]);
  return bed;
}

DepositedBed deposit_bed(const BedRecipe& r) {
  BedSurface surface(r.mean_diameter, r.box.length * r.box.width);
  auto measure = [&](double stick, DepositedBed& out) {
    out.particles = deposit_grains(r, stick);
    const auto m = surface.measure(out.particles, {});
    out.sticking_fraction = stick;
    out.solid_fraction = m.bulk_solid_fraction;
    out.height = m.height;
  };
  DepositedBed best;
  measure(0.0, best);
  if (!r.allow_sticking || best.solid_fraction <= r.target_solid_fraction) return best;
  // The solid fraction falls as more grains stick: bisect on the sticking fraction.
  double lo = 0.0, hi = 1.0;
  for (int it = 0; it < 10 && std::abs(best.solid_fraction - r.target_solid_fraction) > 0.004;
       ++it) {
    const double mid = 0.5 * (lo + hi);
    DepositedBed trial;
    measure(mid, trial);
    (trial.solid_fraction > r.target_solid_fraction ? lo : hi) = mid;
    if (std::abs(trial.solid_fraction - r.target_solid_fraction) <
        std::abs(best.solid_fraction - r.target_solid_fraction))
      best = std::move(trial);
  }
  return best;
}

}  // namespace saltus::solver
