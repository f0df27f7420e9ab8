#include "solver/dem/neighbor_list.hpp"

#include <algorithm>
#include <array>
#include <cmath>

namespace saltus::solver {

std::size_t CellListBuilder::rebuild(const Particles& p, const PeriodicBox& box,
                                     const NeighborListSettings& settings, NeighborList& list) {
  const std::size_t n = p.size();
  std::swap(previous_, list);

  double max_radius = 0.0, z_min = 0.0, z_max = 0.0;
  for (std::size_t i = 0; i < n; ++i) {
    max_radius = std::max(max_radius, p.radius[i]);
    z_min = i == 0 ? p.position[i].z : std::min(z_min, p.position[i].z);
    z_max = i == 0 ? p.position[i].z : std::max(z_max, p.position[i].z);
  }
  const double reach = 2.0 * max_radius + settings.skin;
  const int nx = std::max(1, static_cast<int>(box.length / reach));
  const int ny = std::max(1, static_cast<int>(box.width / reach));
  const int nz = std::max(1, static_cast<int>((z_max - z_min) / reach) + 1);
  const double cx = box.length / nx, cy = box.width / ny;
  const std::size_t cells = static_cast<std::size_t>(nx) * ny * nz;
  nx_ = nx, ny_ = ny, nz_ = nz;
  cell_x_ = cx, cell_y_ = cy, cell_z_ = reach, z_min_ = z_min, max_radius_ = max_radius;

  // Counting sort of grains into cells.
  cell_start_.assign(cells + 1, 0);
  grain_cell_.resize(n);
  for (std::size_t i = 0; i < n; ++i) {
    const Vec3& x = p.position[i];
    const int ix = std::min(nx - 1, std::max(0, static_cast<int>(x.x / cx)));
    const int iy = std::min(ny - 1, std::max(0, static_cast<int>(x.y / cy)));
    const int iz = std::min(nz - 1, std::max(0, static_cast<int>((x.z - z_min) / reach)));
    grain_cell_[i] = static_cast<std::uint32_t>((static_cast<std::size_t>(iz) * ny + iy) * nx + ix);
    ++cell_start_[grain_cell_[i] + 1];
  }
  for (std::size_t c = 0; c < cells; ++c) cell_start_[c + 1] += cell_start_[c];
  cell_grains_.resize(n);
  scratch_.assign(cell_start_.begin(), cell_start_.end() - 1);
  for (std::size_t i = 0; i < n; ++i)
    cell_grains_[scratch_[grain_cell_[i]]++] = static_cast<std::uint32_t>(i);

  // Candidates of grain i within the cutoff (pairs of two fixed grains omitted), over the
  // 27 stencil cells, each visited once even when the box is only one or two cells wide.
  auto search = [&](std::size_t i, auto&& visit) {
    const std::uint32_t c = grain_cell_[i];
    const int ix = static_cast<int>(c % nx), iy = static_cast<int>((c / nx) % ny),
              iz = static_cast<int>(c / (nx * ny));
    std::array<int, 3> xs{}, ys{};
    int n_xs = 0, n_ys = 0;
    for (int d = -1; d <= 1; ++d) {
      const int wx = ((ix + d) % nx + nx) % nx;
      if (std::find(xs.begin(), xs.begin() + n_xs, wx) == xs.begin() + n_xs) xs[n_xs++] = wx;
      const int wy = ((iy + d) % ny + ny) % ny;
      if (std::find(ys.begin(), ys.begin() + n_ys, wy) == ys.begin() + n_ys) ys[n_ys++] = wy;
    }
    const Vec3& xi = p.position[i];
    const bool i_fixed = p.is_fixed(i);
    for (int z = std::max(0, iz - 1); z <= std::min(nz - 1, iz + 1); ++z) {
      for (int a = 0; a < n_ys; ++a) {
        for (int b = 0; b < n_xs; ++b) {
          const std::size_t cell = (static_cast<std::size_t>(z) * ny + ys[a]) * nx + xs[b];
          for (std::uint32_t k = cell_start_[cell]; k < cell_start_[cell + 1]; ++k) {
            const std::uint32_t j = cell_grains_[k];
            if (j == i || (i_fixed && p.is_fixed(j))) continue;
            const Vec3 d = box.separation(xi, p.position[j]);
            const double cutoff = p.radius[i] + p.radius[j] + settings.skin;
            if (norm2(d) < cutoff * cutoff) visit(j);
          }
        }
      }
    }
  };

  const std::uint8_t* moved = settings.moved;
  if (moved && previous_.offset.size() != n + 1) moved = nullptr;  // no list to start from
  if (moved) {
    // One search per moved grain m: its own row (j > m), and the pairs it forms with
    // unmoved grains j < m, which belong to j's row.
    moved_offset_.assign(1, 0);
    moved_second_.clear();
    extras_.clear();
    for (std::size_t m = 0; m < n; ++m) {
      if (!moved[m]) continue;
      const std::size_t begin = moved_second_.size();
      search(m, [&](std::uint32_t j) {
        if (j > m)
          moved_second_.push_back(j);
        else if (!moved[j])
          extras_.emplace_back(j, static_cast<std::uint32_t>(m));
      });
      std::sort(moved_second_.begin() + static_cast<std::ptrdiff_t>(begin), moved_second_.end());
      moved_offset_.push_back(static_cast<std::uint32_t>(moved_second_.size()));
    }
    std::sort(extras_.begin(), extras_.end());
  }

  list.offset.assign(n + 1, 0);
  list.first.clear();
  list.second.clear();
  list.shift.clear();
  std::size_t next_moved = 0, next_extra = 0;
  for (std::size_t i = 0; i < n; ++i) {
    const std::size_t begin = list.second.size();
    if (!moved) {
      search(i, [&](std::uint32_t j) {
        if (j > i) list.second.push_back(j);
      });
      std::sort(list.second.begin() + static_cast<std::ptrdiff_t>(begin), list.second.end());
    } else if (moved[i]) {
      list.second.insert(list.second.end(), moved_second_.begin() + moved_offset_[next_moved],
                         moved_second_.begin() + moved_offset_[next_moved + 1]);
      ++next_moved;
    } else {
      // The previous row's unmoved partners merged with the moved ones found above.
      std::uint32_t k = previous_.offset[i];
      const std::uint32_t k_end = previous_.offset[i + 1];
      for (;;) {
        while (k < k_end && moved[previous_.second[k]]) ++k;
        const bool extra = next_extra < extras_.size() && extras_[next_extra].first == i;
        if (k == k_end && !extra) break;
        if (extra && (k == k_end || extras_[next_extra].second < previous_.second[k]))
          list.second.push_back(extras_[next_extra++].second);
        else
          list.second.push_back(previous_.second[k++]);
      }
    }
    list.offset[i + 1] = static_cast<std::uint32_t>(list.second.size());
  }

  const std::size_t pairs = list.second.size();
  // Resized without value-initialising what is overwritten below, and grown with 25 %
  // headroom: a pair count that creeps up would otherwise reallocate (and page-fault in)
  // ~100 MB of fresh memory at many rebuilds of a 3x10^5-grain bed.
  auto fit = [](auto& v, std::size_t size) {
    if (v.capacity() < size) v.reserve(size + size / 4);
    v.resize(size);
  };
  fit(list.first, pairs);
  fit(list.shift, pairs);
  fit(list.state, pairs);
  fit(list.stiffness, pairs);
  fit(list.damping, pairs);
  fit(list.pair_force, pairs);
  const bool moments = settings.bond_moments;
  if (moments)
    fit(list.bond_moment, pairs);
  else
    list.bond_moment.clear();
  const bool old_moments = previous_.bond_moment.size() == previous_.second.size();
  std::size_t bonds_lost = 0;
  lost_bonds_.clear();
  // Grains are only ever appended, so the old list covers the first old_n grains.
  const std::size_t old_n = previous_.offset.empty() ? 0 : std::min(n, previous_.offset.size() - 1);
  for (std::size_t i = 0; i < n; ++i) {
    std::uint32_t old_k = i < old_n ? previous_.offset[i] : 0;
    const std::uint32_t old_end = i < old_n ? previous_.offset[i + 1] : 0;
    for (std::uint32_t k = list.offset[i]; k < list.offset[i + 1]; ++k) {
      const std::uint32_t j = list.second[k];
      list.first[k] = static_cast<std::uint32_t>(i);
      const Vec3 direct = p.position[j] - p.position[i];
      const Vec3 image = box.separation(p.position[i], p.position[j]);
      list.shift[k] = image - direct;
      while (old_k < old_end && previous_.second[old_k] < j) {
        if (previous_.state[old_k].flags & kBonded) {
          ++bonds_lost;
          lost_bonds_.push_back({static_cast<std::uint32_t>(i), previous_.second[old_k]});
        }
        ++old_k;
      }
      if (old_k < old_end && previous_.second[old_k] == j) {
        // The last pair force travels too: a pair of two sleeping grains is not
        // re-evaluated (active_set.hpp), and its force is still what its grains feel.
        // The stiffness depends on the two radii only: the same value. (Not the damping:
        // DemSystem rescales it for pairs with a fixed grain, and a grain can be unfixed.)
        list.state[k] = previous_.state[old_k];
        list.pair_force[k] = previous_.pair_force[old_k];
        if (moments) list.bond_moment[k] = old_moments ? previous_.bond_moment[old_k] : Vec3{};
        list.stiffness[k] = previous_.stiffness[old_k++];
      } else {
        list.state[k] = ContactState{};
        list.pair_force[k] = PairForce{};
        if (moments) list.bond_moment[k] = {};
        list.stiffness[k] = settings.pair_stiffness(settings.context, p.radius[i], p.radius[j]);
      }
      list.damping[k] =
          settings.pair_damping(settings.context, list.stiffness[k], p.mass[i], p.mass[j]);
    }
    for (; old_k < old_end; ++old_k) {
      if (previous_.state[old_k].flags & kBonded) {
        ++bonds_lost;
        lost_bonds_.push_back({static_cast<std::uint32_t>(i), previous_.second[old_k]});
      }
    }
  }

  // Incidence lists for the fixed-order gather.
  list.incident_offset.assign(n + 1, 0);
  for (std::size_t k = 0; k < pairs; ++k) {
    ++list.incident_offset[list.first[k] + 1];
    ++list.incident_offset[list.second[k] + 1];
  }
  for (std::size_t i = 0; i < n; ++i) list.incident_offset[i + 1] += list.incident_offset[i];
  fit(list.incident, 2 * pairs);
  scratch_.assign(list.incident_offset.begin(), list.incident_offset.end() - 1);
  for (std::size_t k = 0; k < pairs; ++k) {
    list.incident[scratch_[list.first[k]]++] = static_cast<std::uint32_t>(2 * k);
    list.incident[scratch_[list.second[k]]++] = static_cast<std::uint32_t>(2 * k + 1);
  }
  return bonds_lost;
}

bool CellListBuilder::clear_of_all(const Particles& p, const PeriodicBox& box, std::size_t i,
                                   double clearance, double slack,
                                   const std::vector<std::uint32_t>& others) const {
  const Vec3& x = p.position[i];
  const double ri = p.radius[i];
  auto clear = [&](std::uint32_t j) {
    if (j == i) return true;
    const double cutoff = ri + p.radius[j] + clearance;
    return norm2(box.separation(x, p.position[j])) >= cutoff * cutoff;
  };
  for (const std::uint32_t j : others)
    if (!clear(j)) return false;
  if (nx_ == 0 || cell_start_.empty()) return false;
  // Cells whose grains (at their positions of the last rebuild) can come within the cutoff.
  const double range = ri + max_radius_ + clearance + slack;
  const int x_lo = static_cast<int>(std::floor((x.x - range) / cell_x_));
  const int x_hi = static_cast<int>(std::floor((x.x + range) / cell_x_));
  const int y_lo = static_cast<int>(std::floor((x.y - range) / cell_y_));
  const int y_hi = static_cast<int>(std::floor((x.y + range) / cell_y_));
  const int z_lo = std::max(0, static_cast<int>(std::floor((x.z - range - z_min_) / cell_z_)));
  const int z_hi = std::min(nz_ - 1, static_cast<int>(std::floor((x.z + range - z_min_) / cell_z_)));
  const int x_count = std::min(nx_, x_hi - x_lo + 1), y_count = std::min(ny_, y_hi - y_lo + 1);
  for (int z = std::min(z_lo, nz_ - 1); z <= std::max(z_hi, 0); ++z) {
    for (int b = 0; b < y_count; ++b) {
      const int cy = ((y_lo + b) % ny_ + ny_) % ny_;
      for (int a = 0; a < x_count; ++a) {
        const int cx = ((x_lo + a) % nx_ + nx_) % nx_;
        const std::size_t cell = (static_cast<std::size_t>(z) * ny_ + cy) * nx_ + cx;
        for (std::uint32_t k = cell_start_[cell]; k < cell_start_[cell + 1]; ++k)
          if (!clear(cell_grains_[k])) return false;
      }
    }
  }
  return true;
}

}  // namespace saltus::solver
