#include "solver/splash/impact_statistics.hpp"

#include <algorithm>
#include <cmath>
#include <limits>
#include <stdexcept>

namespace saltus::solver {

namespace {

// R (ω × ẑ)·v_h / |v_h|²: the spin in the rolling direction of horizontal motion.
double spin_ratio(const Vec3& v, const Vec3& w, double radius) {
  const double h2 = v.x * v.x + v.y * v.y;
  if (!(h2 > 0.0)) return std::numeric_limits<double>::quiet_NaN();
  return radius * (w.y * v.x - w.x * v.y) / h2;  // ω × ẑ = (ω_y, −ω_x, 0)
}

nlohmann::json mean_or_null(double sum, std::int64_t count) {
  return count > 0 ? nlohmann::json(sum / static_cast<double>(count)) : nlohmann::json(nullptr);
}

}  // namespace

void ImpactStatistics::impact(const Impact& e) {
  if (!(e.speed > 0.0) || !std::isfinite(e.speed)) return;
  std::size_t k = 0;
  while (k + 1 < kBins && e.speed >= kSpeedEdges[k + 1]) ++k;
  Bin& b = current_.bins[k];
  ++b.impacts;
  b.speed_sum += e.speed;
  b.angle_sum += e.angle_deg;
  if (std::isfinite(e.spin_ratio)) {
    ++b.spins;
    b.spin_ratio_sum += e.spin_ratio;
  }
  if (e.rebounded) {
    ++b.rebounds;
    b.rebound_ratio_sum += e.rebound_speed / e.speed;
    b.rebound_angle_sum += e.rebound_angle_deg;
    b.rebound_streamwise_sum += e.rebound_streamwise / e.speed;
  }
}

void ImpactStatistics::ejection(double speed, double angle_deg, double streamwise) {
  ++current_.ejections;
  current_.ejection_speed_sum += speed;
  current_.ejection_angle_sum += angle_deg;
  current_.ejection_streamwise_sum += streamwise;
}

void ImpactStatistics::collision() { ++current_.collisions; }

void ImpactStatistics::close_row(double time) {
  current_.time = time;
  rows_.push_back(current_);
  current_ = Row{};
}

namespace {

void add(ImpactStatistics::Bin& to, const ImpactStatistics::Bin& b) {
  to.impacts += b.impacts;
  to.rebounds += b.rebounds;
  to.spins += b.spins;
  to.speed_sum += b.speed_sum;
  to.angle_sum += b.angle_sum;
  to.rebound_ratio_sum += b.rebound_ratio_sum;
  to.rebound_angle_sum += b.rebound_angle_sum;
  to.spin_ratio_sum += b.spin_ratio_sum;
  to.rebound_streamwise_sum += b.rebound_streamwise_sum;
}

nlohmann::json ratio_or_null(std::int64_t part, std::int64_t whole) {
  return whole > 0 ? nlohmann::json(static_cast<double>(part) / static_cast<double>(whole))
                   : nlohmann::json(nullptr);
}

// The keys a speed bin and the whole window share.
nlohmann::json bin_json(const ImpactStatistics::Bin& b) {
  return {{"impacts", b.impacts},
          {"rebound_fraction", ratio_or_null(b.rebounds, b.impacts)},
          {"mean_impact_speed", mean_or_null(b.speed_sum, b.impacts)},
          {"mean_impact_angle_deg", mean_or_null(b.angle_sum, b.impacts)},
          {"mean_impact_spin_ratio", mean_or_null(b.spin_ratio_sum, b.spins)},
          {"mean_rebound_ratio", mean_or_null(b.rebound_ratio_sum, b.rebounds)},
          {"mean_rebound_angle_deg", mean_or_null(b.rebound_angle_sum, b.rebounds)},
          {"mean_rebound_streamwise_ratio", mean_or_null(b.rebound_streamwise_sum, b.rebounds)}};
}

}  // namespace

nlohmann::json ImpactStatistics::summary(double from, double area, double to) const {
  std::array<Bin, kBins> bins{};
  std::int64_t ejections = 0, collisions = 0;
  double ejection_speed = 0.0, ejection_angle = 0.0, ejection_streamwise = 0.0;
  double start = from, end = from;
  bool any = false;
  for (std::size_t r = 0; r < rows_.size(); ++r) {
    const Row& row = rows_[r];
    if (!(row.time > from) || row.time > to) continue;
    if (!any) start = std::max(from, r > 0 ? rows_[r - 1].time : 0.0);
    any = true;
    end = row.time;
    for (std::size_t k = 0; k < kBins; ++k) add(bins[k], row.bins[k]);
    ejections += row.ejections;
    collisions += row.collisions;
    ejection_speed += row.ejection_speed_sum;
    ejection_angle += row.ejection_angle_sum;
    ejection_streamwise += row.ejection_streamwise_sum;
  }
  Bin all;
  nlohmann::json by_speed = nlohmann::json::array();
  for (std::size_t k = 0; k < kBins; ++k) {
    add(all, bins[k]);
    nlohmann::json bin = {{"speed_min", kSpeedEdges[k]},
                          {"speed_max", std::isfinite(kSpeedEdges[k + 1])
                                            ? nlohmann::json(kSpeedEdges[k + 1])
                                            : nlohmann::json(nullptr)}};
    bin.update(bin_json(bins[k]));
    by_speed.push_back(std::move(bin));
  }
  const double exposure = area * (end - start);
  nlohmann::json out = bin_json(all);
  out.update({{"window", {{"from", start}, {"to", end}}},
              {"impacts_per_area_second",
               exposure > 0.0 ? nlohmann::json(static_cast<double>(all.impacts) / exposure)
                              : nlohmann::json(nullptr)},
              {"ejections", ejections},
              {"airborne_collisions", collisions},
              {"ejections_per_impact", ratio_or_null(ejections, all.impacts)},
              {"mean_ejection_speed", mean_or_null(ejection_speed, ejections)},
              {"mean_ejection_angle_deg", mean_or_null(ejection_angle, ejections)},
              {"mean_ejection_streamwise_speed", mean_or_null(ejection_streamwise, ejections)},
              {"by_impact_speed", std::move(by_speed)}});
  return out;
}

void ImpactTracker::observe(const Particles& p, const std::vector<std::uint16_t>& contacts,
                            const std::vector<std::uint32_t>* moving, double surface,
                            double mean_diameter, double gravity, double time,
                            ImpactStatistics& stats) {
  const double threshold = surface + mean_diameter;
  const double slow = 0.05 * std::sqrt(gravity * mean_diameter);
  const std::size_t n = p.size();
  if (grains_.size() < n) {
    const std::size_t old = grains_.size();
    grains_.resize(n);
    for (std::size_t i = old; i < n; ++i) {
      Grain& g = grains_[i];
      g.in_contact = i < contacts.size() && contacts[i] > 0;
      g.high = !g.in_contact && p.position[i].z - p.radius[i] >= threshold;
      g.last_air_velocity = g.liftoff_velocity = p.velocity[i];
      g.last_air_spin = p.angular_velocity[i];
    }
    if (!started_) pending_.reserve(1024);
    started_ = true;
  }
  if (moving) {
    for (const std::uint32_t i : *moving)
      visit(i, p, contacts[i] > 0, surface, threshold, time, stats);
  } else {
    for (std::size_t i = 0; i < n; ++i)
      visit(i, p, contacts[i] > 0, surface, threshold, time, stats);
  }
  // Impacts still open: a deposit once the grain rests, sleeps or stays too long.
  for (std::size_t k = 0; k < pending_.size();) {
    const std::uint32_t i = pending_[k];
    Grain& g = grains_[i];
    bool done = !g.pending;  // resolved as a rebound in visit()
    if (!done && ((p.flags[i] & kAsleep) || time - g.impact_time > kPendingTimeout ||
                  (g.in_contact && norm2(p.velocity[i]) < slow * slow))) {
      resolve_deposit(i, stats);
      done = true;
    }
    if (done) {
      pending_[k] = pending_.back();
      pending_.pop_back();
    } else {
      ++k;
    }
  }
}

void ImpactTracker::visit(std::size_t i, const Particles& p, bool touching, double surface,
                          double threshold, double time, ImpactStatistics& stats) {
  if (p.flags[i] & kFixed) return;
  Grain& g = grains_[i];
  const Vec3& v = p.velocity[i];
  if (touching) {
    if (!g.in_contact) {
      if (g.high && p.position[i].z - p.radius[i] >= threshold) {
        stats.collision();  // a touch above h + <d>: another grain in the air, not the bed
      } else if (g.high) {  // a saltating grain strikes the bed
        if (g.pending) resolve_deposit(i, stats);
        g.pending = 1;
        g.impact_speed = norm(g.last_air_velocity);
        g.impact_angle_deg = -elevation_deg(g.last_air_velocity);
        g.impact_spin_ratio = spin_ratio(g.last_air_velocity, g.last_air_spin, p.radius[i]);
        g.impact_time = time;
        if (recorder_)
          recorder_->impact(i, time, p.position[i], g.last_air_velocity,
                            p.position[i].z - p.radius[i] - surface, 2.0 * p.radius[i]);
        pending_.push_back(static_cast<std::uint32_t>(i));
        g.high = 0;
      }
      g.in_contact = 1;
    }
    return;
  }
  if (g.in_contact) {
    g.liftoff_velocity = v;
    g.in_contact = 0;
    if (recorder_)
      recorder_->lost_contact(i, p.position[i], p.position[i].z - p.radius[i] - surface);
  }
  g.last_air_velocity = v;
  g.last_air_spin = p.angular_velocity[i];
  if (!g.high && p.position[i].z - p.radius[i] >= threshold) {
    g.high = 1;
    const Vec3& u = g.liftoff_velocity;
    if (g.pending) {
      stats.impact({.speed = g.impact_speed,
                    .angle_deg = g.impact_angle_deg,
                    .spin_ratio = g.impact_spin_ratio,
                    .rebounded = true,
                    .rebound_speed = norm(u),
                    .rebound_angle_deg = elevation_deg(u),
                    .rebound_streamwise = u.x});
      if (recorder_) recorder_->rebound(i, u);
      g.pending = 0;
    } else {
      stats.ejection(norm(u), elevation_deg(u), u.x);
      if (recorder_) recorder_->ejection(i, time, u, 2.0 * p.radius[i]);
    }
  }
}

void ImpactTracker::resolve_deposit(std::size_t i, ImpactStatistics& stats) {
  Grain& g = grains_[i];
  if (recorder_) recorder_->deposit(i);
  stats.impact(
      {.speed = g.impact_speed, .angle_deg = g.impact_angle_deg, .spin_ratio = g.impact_spin_ratio});
  g.pending = 0;
}

// Rows as flat records: time, per bin (impacts, rebounds, spins, six sums), ejections, three
// sums, collisions; under "rows_v2". Checkpoints written before the streamwise sums hold
// "rows", one real fewer a bin and one fewer at the end of a row; they load with those sums 0.
namespace {
constexpr std::size_t kRowWidth = 1 + 9 * ImpactStatistics::kBins + 5;
constexpr std::size_t kOldRowWidth = 1 + 8 * ImpactStatistics::kBins + 4;
constexpr std::size_t kGrainWidth = 13;  // ImpactTracker::Grain's reals

void append_row(const ImpactStatistics::Row& row, std::vector<double>& out) {
  out.push_back(row.time);
  for (const auto& b : row.bins)
    out.insert(out.end(), {static_cast<double>(b.impacts), static_cast<double>(b.rebounds),
                           static_cast<double>(b.spins), b.speed_sum, b.angle_sum,
                           b.rebound_ratio_sum, b.rebound_angle_sum, b.spin_ratio_sum,
                           b.rebound_streamwise_sum});
  out.insert(out.end(), {static_cast<double>(row.ejections), row.ejection_speed_sum,
                         row.ejection_angle_sum, static_cast<double>(row.collisions),
                         row.ejection_streamwise_sum});
}

ImpactStatistics::Row read_row(const double* x, bool old) {
  ImpactStatistics::Row row;
  row.time = *x++;
  for (auto& b : row.bins) {
    b.impacts = static_cast<std::int64_t>(x[0]);
    b.rebounds = static_cast<std::int64_t>(x[1]);
    b.spins = static_cast<std::int64_t>(x[2]);
    b.speed_sum = x[3];
    b.angle_sum = x[4];
    b.rebound_ratio_sum = x[5];
    b.rebound_angle_sum = x[6];
    b.spin_ratio_sum = x[7];
    if (!old) b.rebound_streamwise_sum = x[8];
    x += old ? 8 : 9;
  }
  row.ejections = static_cast<std::int64_t>(x[0]);
  row.ejection_speed_sum = x[1];
  row.ejection_angle_sum = x[2];
  row.collisions = static_cast<std::int64_t>(x[3]);
  if (!old) row.ejection_streamwise_sum = x[4];
  return row;
}

const std::vector<double>& reals_at(const SolverState& state, const std::string& name) {
  const auto it = state.reals.find(name);
  if (it == state.reals.end())
    throw std::invalid_argument("checkpoint: " + name + " is missing");
  return it->second;
}
}  // namespace

void ImpactStatistics::save(SolverState& state, const std::string& prefix) const {
  auto& out = state.reals[prefix + "rows_v2"];
  out.clear();
  for (const Row& row : rows_) append_row(row, out);
  append_row(current_, out);  // the open row last
}

void ImpactStatistics::load(const SolverState& state, const std::string& prefix) {
  const bool old = !state.reals.contains(prefix + "rows_v2");
  const std::string name = prefix + (old ? "rows" : "rows_v2");
  const std::size_t width = old ? kOldRowWidth : kRowWidth;
  const auto& in = reals_at(state, name);
  if (in.empty() || in.size() % width != 0)
    throw std::invalid_argument("checkpoint: " + name + " has the wrong length");
  rows_.clear();
  for (std::size_t k = 0; k + width < in.size(); k += width)
    rows_.push_back(read_row(in.data() + k, old));
  current_ = read_row(in.data() + in.size() - width, old);
}

void ImpactTracker::save(SolverState& state, const std::string& prefix) const {
  auto& flags = state.integers[prefix + "flags"];
  auto& reals = state.reals[prefix + "grains"];
  flags.clear();
  reals.clear();
  for (const Grain& g : grains_) {
    flags.push_back(g.in_contact | (g.high << 1) | (g.pending << 2));
    reals.insert(reals.end(),
                 {g.last_air_velocity.x, g.last_air_velocity.y, g.last_air_velocity.z,
                  g.last_air_spin.x, g.last_air_spin.y, g.last_air_spin.z, g.liftoff_velocity.x,
                  g.liftoff_velocity.y, g.liftoff_velocity.z, g.impact_speed, g.impact_angle_deg,
                  g.impact_spin_ratio, g.impact_time});
  }
  auto& pending = state.integers[prefix + "pending"];
  pending.assign(pending_.begin(), pending_.end());
}

void ImpactTracker::load(const SolverState& state, const std::string& prefix) {
  const auto flags = state.integers.find(prefix + "flags");
  const auto pending = state.integers.find(prefix + "pending");
  const auto& reals = reals_at(state, prefix + "grains");
  if (flags == state.integers.end() || pending == state.integers.end() ||
      reals.size() != kGrainWidth * flags->second.size())
    throw std::invalid_argument("checkpoint: " + prefix + " impact tracker is incomplete");
  grains_.assign(flags->second.size(), Grain{});
  for (std::size_t i = 0; i < grains_.size(); ++i) {
    Grain& g = grains_[i];
    const std::int64_t f = flags->second[i];
    g.in_contact = f & 1;
    g.high = (f >> 1) & 1;
    g.pending = (f >> 2) & 1;
    const double* x = reals.data() + kGrainWidth * i;
    g.last_air_velocity = {x[0], x[1], x[2]};
    g.last_air_spin = {x[3], x[4], x[5]};
    g.liftoff_velocity = {x[6], x[7], x[8]};
    g.impact_speed = x[9];
    g.impact_angle_deg = x[10];
    g.impact_spin_ratio = x[11];
    g.impact_time = x[12];
  }
  pending_.clear();
  pending_.reserve(std::max<std::size_t>(1024, pending->second.size()));
  for (const std::int64_t i : pending->second) {
    if (i < 0 || static_cast<std::size_t>(i) >= grains_.size())
      throw std::invalid_argument("checkpoint: " + prefix + "pending holds a bad grain index");
    pending_.push_back(static_cast<std::uint32_t>(i));
  }
  started_ = !grains_.empty();
}

}  // namespace saltus::solver
