#include "solver/dem/dem_system.hpp"

#include <algorithm>
#include <atomic>
#include <cmath>
#include <limits>
#include <string>
#include <thread>
#include <utility>

#include <omp.h>

#include "solver/core/errors.hpp"
#include "solver/dem/pair_kernel.hpp"

namespace saltus::solver {

namespace {

double stiffness_callback(const void* context, double ri, double rj) {
  return static_cast<const DemSystem*>(context)->pair_stiffness(ri, rj);
}
double damping_callback(const void* context, double k, double mi, double mj) {
  return static_cast<const DemSystem*>(context)->pair_damping(k, mi, mj);
}

// Below DemSettings::parallel_min_pairs and parallel_min_grains a loop runs on one thread:
// with a small active set the fork and the barrier of a parallel region cost more than the
// work (and far more on a busy machine).
// Such a loop runs outside any OpenMP construct, not under if(false): libgomp still wakes
// its thread pool through a futex for a region it runs on one thread, about 3 us per
// region here, which was a third of a splash step (strace -c: 3 futex calls per step).
// The loop bodies above are lambdas called from a parallel and a serial loop; GCC would
// otherwise keep one out-of-line copy and call it per pair.
#define SALTUS_INLINE __attribute__((always_inline))

// The loop over all pairs is cut into at most this many chunks, one per thread; threads
// beyond it have no pairs there.
constexpr int kMaxChunks = PairPartition::kMaxChunks;

// One turn of a spin wait: a pause, and after a few thousand of them a yield, so that a
// thread waiting for one that is not running (more threads than cores) gives the core up.
inline void spin_pause(int& turns) {
  if (++turns < 4096) {
#if defined(__x86_64__) || defined(__i386__)
    __builtin_ia32_pause();
#endif
    return;
  }
  std::this_thread::yield();
}

// The contact of grain i with the flat wall at z = 0, by the same law as grain pairs: adds
// its force and torque into f and t, counts it and raises `worst` (overlap / diameter); a
// grain off the wall (or fixed) loses its wall history. `velocities()` gives the full-step
// velocity and angular velocity the dashpots see, evaluated only for a grain that touches.
template <class Velocities>
[[gnu::always_inline]] inline void add_wall_contact(const ContactLaw& law,
                                                    const StiffnessModel& stiffness, double zeta, double radius, double height,
                                                    double mass, bool fixed, Velocities velocities,
                                                    ContactState& history, Vec3& f, Vec3& t,
                                                    std::uint16_t& contacts, double& worst) {
  const double overlap = radius - height;
  if (!(overlap > 0.0) || fixed) {
    if (history.flags) history = {};
    return;
  }
  const Vec3 normal{0.0, 0.0, 1.0};  // from the wall to the grain
  const double arm = radius - 0.5 * overlap;
  const auto [v, w] = velocities();
  const Vec3 contact_velocity = v - arm * cross(w, normal);
  const double k_wall = wall_normal_stiffness(stiffness, radius);
  const double c_wall = dashpot_coefficient(zeta, mass, k_wall);
  Vec3 fw, moment;  // a wall is never bonded: no moment
  law.force(normal, overlap, contact_velocity, Vec3{}, radius, k_wall, c_wall, history, nullptr,
            fw, moment);
  f += fw;
  t += -arm * cross(normal, fw);
  ++contacts;
  worst = std::max(worst, overlap / (2.0 * radius));
}

// Effective mass of a pair where a fixed grain (infinite mass) takes the other's mass.
double pair_effective_mass(double mi, double mj, bool fixed_i, bool fixed_j) {
  if (fixed_i) return mj;
  if (fixed_j) return mi;
  return effective_mass(mi, mj);
}

}  // namespace

DemSystem::DemSystem(Particles particles, const DemSettings& settings)
    : particles_(std::move(particles)), settings_(settings) {
  zeta_ = settings_.damping_ratio >= 0.0 ? settings_.damping_ratio
                                         : clamped_damping_ratio(settings_.restitution);
  law_.friction = settings_.friction;
  law_.tangential_stiffness_ratio = 1.0 / settings_.stiffness.stiffness_ratio;
  law_.tangential_damping_ratio = settings_.tangential_damping_ratio >= 0.0
                                      ? settings_.tangential_damping_ratio
                                      : std::sqrt(law_.tangential_stiffness_ratio);
  law_.bond_strength = settings_.cohesion;
  law_.bond_radius_ratio = settings_.bond_radius_ratio;
  law_.time_step = settings_.time_step;
  if (settings_.skin <= 0.0) {
    double mean = 0.0;
    for (double r : particles_.radius) mean += 2.0 * r;
    settings_.skin = particles_.empty() ? 0.0 : 0.1 * mean / static_cast<double>(particles_.size());
  }
  const std::size_t n = particles_.size();
  contact_count_.assign(n, 0);
  wall_state_.assign(n, ContactState{});
  external_force_.assign(n, Vec3{});
  active_.resize(n);
  flights_.resize(n);
  set_active_set(settings_.active_set);
}

double DemSystem::pair_stiffness(double ri, double rj) const {
  return pair_normal_stiffness(settings_.stiffness, ri, rj);
}

double DemSystem::pair_damping(double stiffness, double mi, double mj) const {
  // Fixed grains are handled as infinitely heavy in compute_forces via their inverse
  // mass; the list stores the dashpot for the free-free case and fixes it up below.
  return dashpot_coefficient(zeta_, effective_mass(mi, mj), stiffness);
}

double DemSystem::wall_stiffness(double radius) const {
  return wall_normal_stiffness(settings_.stiffness, radius);
}

int DemSystem::vector_lanes() const {
  const int widest = pair_kernel_lanes();
  return settings_.pair_lanes > 0 ? std::min(settings_.pair_lanes, widest) : widest;
}

void DemSystem::wrap_positions() {
  auto& p = particles_;
  for (std::size_t i = 0; i < p.size(); ++i) {
    p.image_x[i] += PeriodicBox::wrap(p.position[i].x, settings_.box.length);
    p.image_y[i] += PeriodicBox::wrap(p.position[i].y, settings_.box.width);
  }
}

void DemSystem::rebuild_neighbors(bool full) {
  wrap_positions();
  NeighborListSettings s;
  s.skin = settings_.skin;
  s.pair_stiffness = stiffness_callback;
  s.pair_damping = damping_callback;
  s.context = this;
  s.bond_moments = settings_.bond_radius_ratio > 0.0;
  const std::size_t n = particles_.size();
  if (!full && reference_position_.size() == n && reference_fixed_.size() == n) {
    // A grain moved if its position (bit for bit) or its fixed flag changed; re-anchored
    // grains count as moved too (their reference moved without a rebuild).
    moved_.resize(n);
    for (std::size_t i = 0; i < n; ++i) {
      const Vec3& x = particles_.position[i];
      const Vec3& x0 = reference_position_[i];
      moved_[i] = x.x != x0.x || x.y != x0.y || x.z != x0.z ||
                  reference_fixed_[i] != static_cast<std::uint8_t>(particles_.is_fixed(i));
    }
    for (const std::uint32_t i : reanchored_) moved_[i] = 1;
    s.moved = moved_.data();
  }
  const std::size_t lost = builder_.rebuild(particles_, settings_.box, s, list_);
  broken_tension_ += static_cast<std::int64_t>(lost);
  if (record_breaks_) {
    for (const auto& [i, j] : builder_.lost_bonds()) {
      const Vec3& xi = particles_.position[i];
      note_break(i, j, xi + 0.5 * settings_.box.separation(xi, particles_.position[j]),
                 BondBreak::kTension);
    }
  }
  // A fixed grain acts as an infinitely heavy partner: m_eff is the free grain's mass.
  for (std::size_t k = 0; k < list_.size(); ++k) {
    const std::uint32_t i = list_.first[k], j = list_.second[k];
    const bool fi = particles_.is_fixed(i), fj = particles_.is_fixed(j);
    if (fi || fj) {
      list_.damping[k] = dashpot_coefficient(
          zeta_, pair_effective_mass(particles_.mass[i], particles_.mass[j], fi, fj),
          list_.stiffness[k]);
    }
  }
  reference_position_ = particles_.position;
  reference_fixed_.resize(n);
  for (std::size_t i = 0; i < n; ++i)
    reference_fixed_[i] = static_cast<std::uint8_t>(particles_.is_fixed(i));
  free_count_ = 0;
  for (std::size_t i = 0; i < particles_.size(); ++i) free_count_ += !particles_.is_fixed(i);
  max_displacement2_ = 0.0;
  reanchored_.clear();
  rebuild_pending_ = false;
  active_.invalidate();
  partition_.invalidate();
  ++rebuilds_;
}

void DemSystem::kick_and_drift() {
  if (active_.enabled()) {
    if (active_.dirty()) update_active_lists();
    kick_and_drift_over<true>();
  } else {
    if (predicted_velocity_.size() != particles_.size()) resize_step_buffers();
    kick_and_drift_over<false>();
  }
}

// Active: over the awake list only. Otherwise over every grain, and the full-step
// velocities of the dashpots are predicted here, where v, F and T are already loaded.
template <bool Active>
void DemSystem::kick_and_drift_over() {
  auto& p = particles_;
  const std::ptrdiff_t n = static_cast<std::ptrdiff_t>(Active ? active_.awake().size() : p.size());
  const std::uint32_t* awake = active_.awake().data();
  double max_d2 = 0.0;
  const int threads = settings_.threads > 0 ? settings_.threads : omp_get_max_threads();
  const KickArgs kick = kick_args();
  auto grain = [&](std::ptrdiff_t m, double& moved2) SALTUS_INLINE {
    kick_grain(kick, Active ? static_cast<std::ptrdiff_t>(awake[m]) : m, !Active, moved2);
  };
  if constexpr (!Active) {
    // Every grain: eight or four at a time (pair_kernel.hpp, the same results bit for bit),
    // over one range of consecutive grains per thread.
    const int lanes = vector_lanes();
    auto range = [&](std::ptrdiff_t begin, std::ptrdiff_t end, double& moved2) {
      for (std::ptrdiff_t m = kick_grains(lanes, kick, begin, end, moved2); m < end; ++m)
        grain(m, moved2);
    };
    if (n >= settings_.parallel_min_grains) {
#pragma omp parallel reduction(max : max_d2) num_threads(threads)
      {
        const std::ptrdiff_t team = omp_get_num_threads(), me = omp_get_thread_num();
        range(n * me / team, n * (me + 1) / team, max_d2);
      }
    } else {
      range(0, n, max_d2);
    }
  } else if (n >= settings_.parallel_min_grains) {
#pragma omp parallel for schedule(static) reduction(max : max_d2) num_threads(threads)
    for (std::ptrdiff_t m = 0; m < n; ++m) grain(m, max_d2);
  } else {
    for (std::ptrdiff_t m = 0; m < n; ++m) grain(m, max_d2);
  }
  max_displacement2_ = max_d2;
}

KickArgs DemSystem::kick_args() {
  auto& p = particles_;
  return {.position = p.position.data(),
          .velocity = p.velocity.data(),
          .angular_velocity = p.angular_velocity.data(),
          .force = p.force.data(),
          .torque = p.torque.data(),
          .inv_mass = p.inv_mass.data(),
          .inv_inertia = p.inv_inertia.data(),
          .flags = p.flags.data(),
          .reference_position = reference_position_.data(),
          .predicted_velocity = predicted_velocity_.data(),
          .predicted_angular_velocity = predicted_angular_velocity_.data(),
          .time_step = settings_.time_step,
          .gravity = settings_.gravity,
          .freeze_rotation = settings_.freeze_rotation};
}

void DemSystem::run(std::int64_t steps) {
  try {
    for (std::int64_t s = 0; s < steps; ++s) {
      prekick_next_ = s + 1 < steps && !active_.enabled() && !multirate_on() &&
                      external_ == nullptr;
      step();
    }
  } catch (...) {
    prekick_next_ = prekicked_ = false;
    throw;
  }
  prekick_next_ = false;
}

// A grain that moved half a skin since the last rebuild but has no pair in the list (an
// airborne grain, far from everything) does not need a rebuild of the whole list: if no
// grain is within two skins of it now, its reference position moves to where it is. The
// list stays valid: the others have moved less than a skin since the rebuild and a flying
// grain stands at most a quarter skin from its true position (free_flight.hpp), so the gap
// stays above 2 - 1 - 1/2 - 1/4 skins until one of them moves half a skin again. Any other
// grain over the limit, or too many re-anchored grains, means a rebuild.
bool DemSystem::try_reanchor() {
  constexpr std::size_t kMaxReanchored = 256;
  auto& p = particles_;
  const auto& L = list_;
  const std::size_t n = p.size();
  if (L.incident_offset.size() != n + 1) return false;
  const double half = 0.5 * settings_.skin;
  const bool compact = active_.enabled();
  const std::size_t count = compact ? active_.awake().size() : n;
  reanchor_candidates_.clear();
  for (std::size_t m = 0; m < count; ++m) {
    const std::uint32_t i = compact ? active_.awake()[m] : static_cast<std::uint32_t>(m);
    if (p.flags[i] & (kFixed | kAsleep | kFlying)) continue;
    if (norm2(p.position[i] - reference_position_[i]) <= half * half) continue;
    if (L.incident_offset[i + 1] != L.incident_offset[i] || contact_count_[i] > 0) return false;
    reanchor_candidates_.push_back(i);
    if (reanchor_candidates_.size() + reanchored_.size() > kMaxReanchored) return false;
  }
  for (const std::uint32_t i : reanchor_candidates_)
    if (!builder_.clear_of_all(p, settings_.box, i, 4.0 * half, half, reanchored_)) return false;
  for (const std::uint32_t i : reanchor_candidates_) {
    p.image_x[i] += PeriodicBox::wrap(p.position[i].x, settings_.box.length);
    p.image_y[i] += PeriodicBox::wrap(p.position[i].y, settings_.box.width);
    reference_position_[i] = p.position[i];
    reanchored_.push_back(i);
    ++reanchors_;
  }
  return true;
}

void DemSystem::predict_velocities() {
  auto& p = particles_;
  if (predicted_velocity_.size() != p.size()) resize_step_buffers();
  const double half = 0.5 * settings_.time_step, g = settings_.gravity;
  for (std::size_t i = 0; i < p.size(); ++i) {
    predicted_velocity_[i] = full_step_velocity(p.velocity[i], p.force[i], p.inv_mass[i], half, g);
    predicted_angular_velocity_[i] = p.angular_velocity[i] + (half * p.inv_inertia[i]) * p.torque[i];
  }
}

void DemSystem::resize_step_buffers() {
  const std::size_t n = particles_.size();
  predicted_velocity_.resize(n);
  predicted_angular_velocity_.resize(n);
  // The pair sums apart from the grains' force and torque are needed only beside an
  // external force (compute_forces_all); without one they stay empty.
  pair_force_sum_.resize(external_ ? n : 0);
  pair_torque_sum_.resize(external_ ? n : 0);
  pair_contacts_.resize(n);
  partition_.invalidate();
  sums_zeroed_ = false;
}

void DemSystem::partition_pairs(int chunks) {
  resize_step_buffers();
  partition_.cut(list_, particles_.size(), chunks);
}

void DemSystem::step() {
  if (reference_position_.size() != particles_.size()) rebuild_neighbors();
  if (multirate_on()) advance_flights();
  if (prekicked_)
    prekicked_ = false;  // the last force pass did it (run())
  else
    kick_and_drift();
  const double half_skin = 0.5 * settings_.skin;
  if (rebuild_pending_ || (max_displacement2_ > half_skin * half_skin && !try_reanchor())) {
    if (!flights_.flyers().empty()) land_flyers_for_rebuild();
    rebuild_neighbors(rebuild_pending_);
  }
  compute_forces();
  ++step_;
  if (breaks_stamped_ < breaks_.size()) stamp_breaks();
}

void DemSystem::note_break(std::uint32_t i, std::uint32_t j, const Vec3& midpoint,
                           BondBreak mode) {
  BondBreakRecord r;
  r.first = std::min(i, j);
  r.second = std::max(i, j);
  r.position = midpoint;
  r.mode = mode;
  breaks_.push_back(r);
}

// The records of the step just taken get its time and a fixed order: the threads of the
// force pass append them in whatever order they finish.
void DemSystem::stamp_breaks() {
  const auto from = breaks_.begin() + static_cast<std::ptrdiff_t>(breaks_stamped_);
  std::sort(from, breaks_.end(), [](const BondBreakRecord& a, const BondBreakRecord& b) {
    return a.first != b.first ? a.first < b.first : a.second < b.second;
  });
  for (auto it = from; it != breaks_.end(); ++it) it->time = time();
  breaks_stamped_ = breaks_.size();
}

std::vector<BondBreakRecord> DemSystem::take_bond_breaks() {
  if (breaks_stamped_ < breaks_.size()) stamp_breaks();
  std::vector<BondBreakRecord> taken;
  taken.swap(breaks_);
  breaks_stamped_ = 0;
  return taken;
}

void DemSystem::record_force_passes(ForcePassLog* log) {
  if (log) log->prepare(kMaxChunks);
  pass_log_ = log;
}

void DemSystem::refresh_forces() {
  land_all_flyers();
  if (rebuild_pending_) rebuild_neighbors();
  // Evaluate forces at the current state with a zero time step so that no history moves.
  // The time steps and the store flag come back even if the force pass throws (an
  // unstable state is reported as an error; the system must stay as it was set up).
  struct Restore {
    DemSystem& s;
    double law_dt, dt;
    ~Restore() {
      s.store_all_pair_forces_ = false;
      s.settings_.time_step = dt;
      s.law_.time_step = law_dt;
    }
  } restore{*this, law_.time_step, settings_.time_step};
  law_.time_step = 0.0;
  settings_.time_step = 0.0;
  if (!active_.enabled()) predict_velocities();
  store_all_pair_forces_ = true;
  compute_forces();
}

void DemSystem::compute_forces() {
  if (active_.enabled())
    compute_forces_active();
  else
    compute_forces_all();
}

// The active set off: every pair, then every grain. Each chunk of the pair list (pairs of
// consecutive first grains, one chunk per thread) adds its pair forces straight into the
// sums of its own grains, in pair order: the order the gather over the incidence lists
// uses, so the sums are bit for bit the gather's. The few pairs from an earlier chunk into
// a chunk's grains (into its shared grains) it evaluates once more itself, first, as
// ghosts (partition_pairs). Each grain is then finished by its chunk's thread without
// waiting for the others (when no external force needs all contact counts first).
void DemSystem::compute_forces_all() {
  auto& p = particles_;
  auto& L = list_;
  const std::size_t n = p.size();
  const std::ptrdiff_t pairs = static_cast<std::ptrdiff_t>(L.size());
  const int threads = settings_.threads > 0 ? settings_.threads : omp_get_max_threads();
  const bool parallel = pairs >= settings_.parallel_min_pairs;
  const int chunks = parallel ? std::min(threads, kMaxChunks) : 1;
  if (partition_.stale(chunks, n)) partition_pairs(chunks);
  if (predicted_velocity_.size() != n) resize_step_buffers();

  const ContactLaw law = law_;
  const Vec3* x = p.position.data();
  const double* r = p.radius.data();
  const Vec3* v_pred = predicted_velocity_.data();
  const Vec3* w_pred = predicted_angular_velocity_.data();
  const std::uint8_t* flags = p.flags.data();
  const std::uint8_t* shared = partition_.shared();
  std::uint8_t* group_deferred = partition_.group_deferred();
  enum : std::uint8_t { kSharedLater, kGroupLater, kGroupKicked };
  const std::uint32_t* chunk_first = partition_.chunk_first();
  const std::uint32_t* shared_grains = partition_.shared_grains();
  const std::uint32_t* shared_offset = partition_.shared_offset();
  const std::uint32_t* ghost_pairs = partition_.ghost_pairs();
  const std::uint32_t* ghost_offset = partition_.ghost_offset();
  const std::uint32_t* crossing = partition_.crossing();
  const std::uint32_t* crossing_offset = partition_.crossing_offset();
  ContactState* next_state = partition_.next_state();
  double* chunk_seconds = partition_.chunk_seconds();
  const bool balance = chunks > 1;
  const std::uint32_t* offset = L.offset.data();
  const std::uint32_t* first = L.first.data();
  const std::uint32_t* second = L.second.data();
  const Vec3* shift = L.shift.data();
  const double* stiffness = L.stiffness.data();
  const double* damping = L.damping.data();
  ContactState* state = L.state.data();
  Vec3* moments = L.bond_moment.empty() ? nullptr : L.bond_moment.data();
  PairForce* pair_force = L.pair_force.data();
  const bool store_all = store_all_pair_forces_;
  pair_forces_complete_ = store_all;
  // With the fused finish (no external force) a grain's pair sums build up in its own
  // force and torque, which nothing reads before its finish completes them: one pair of
  // grain arrays less to stream through per step. External forces see the pair sums
  // apart (and the grains' forces of the last step) until the finish after them.
  const bool has_external = external_ != nullptr;
  const bool fused = !has_external;
  if (has_external && pair_force_sum_.size() != n) resize_step_buffers();
  Vec3* force_sum = fused ? p.force.data() : pair_force_sum_.data();
  Vec3* torque_sum = fused ? p.torque.data() : pair_torque_sum_.data();
  std::uint16_t* contact_sum = pair_contacts_.data();

  const bool wall = settings_.box.wall_at_bottom;
  const bool freeze = settings_.freeze_rotation;
  const double half = 0.5 * settings_.time_step;
  const double g = settings_.gravity;
  const double wake_force = active_.settings().wake_force;
  Vec3* f_out = p.force.data();
  Vec3* t_out = p.torque.data();
  Vec3* v_out = p.velocity.data();
  Vec3* w_out = p.angular_velocity.data();
  const double* mass = p.mass.data();
  const double* im = p.inv_mass.data();
  const double* ii = p.inv_inertia.data();
  const Vec3* sleep_force = active_.sleep_forces().data();
  const Vec3* external = external_force_.data();
  std::uint8_t* wake = active_.wake_flags().data();
  std::uint16_t* contact_count = contact_count_.data();
  ContactState* wall_state = wall_state_.data();
  // run(): each grain, once finished, is kicked and drifted for the next step by the same
  // thread: a grain that is not shared once its chunk's pairs are done (the later chunks'
  // ghosts that read it are done before), a shared grain once the earlier chunks' pairs
  // that read it are done too.
  const bool prekick = fused && prekick_next_;
  // With the prekick each grain's sums are left at zero once it is kicked (the kick has its
  // force and torque; nothing reads them before the next pass, inside run()), so that the
  // next pass need not clear them first. run()'s last step stores the forces as usual.
  const bool zero_sums = prekick;
  const bool sums_zero = sums_zeroed_;
  sums_zeroed_ = false;
  auto clear_sums = [&](std::uint32_t i, std::uint32_t end) {
    for (; i < end; ++i) {
      force_sum[i] = {};
      torque_sum[i] = {};
      contact_sum[i] = 0;
    }
  };
  const KickArgs kick = kick_args();
  double moved2 = 0.0;
  const int lanes = vector_lanes();
  const bool vector = lanes > 1 && moments == nullptr;
  const PairKernelArgs kernel{.position = x,
                              .radius = r,
                              .velocity = v_pred,
                              .angular_velocity = w_pred,
                              .first = first,
                              .second = second,
                              .shift = shift,
                              .stiffness = stiffness,
                              .damping = damping,
                              .uniform_parameters = partition_.uniform_parameters(),
                              .state = state,
                              .next_state = next_state,
                              .pair_force = pair_force,
                              .store_all_pair_forces = store_all,
                              .force_sum = force_sum,
                              .torque_sum = torque_sum,
                              .contact_sum = contact_sum,
                              .screen = settings_.pair_screen};

  const FinishArgs finish_args{.force_sum = force_sum,
                               .torque_sum = torque_sum,
                               .contact_sum = contact_sum,
                               .flags = flags,
                               .radius = r,
                               .position = x,
                               .wall_state = wall ? wall_state : nullptr,
                               .law = &law,
                               .stiffness = &settings_.stiffness,
                               .zeta = zeta_,
                               .mass = mass,
                               .predicted_velocity = v_pred,
                               .predicted_angular_velocity = w_pred,
                               .inv_mass = im,
                               .inv_inertia = ii,
                               .force = f_out,
                               .torque = t_out,
                               .contact_count = contact_count,
                               .velocity = v_out,
                               .angular_velocity = w_out,
                               .time_step = settings_.time_step,
                               .gravity = g,
                               .freeze_rotation = freeze,
                               .zero_sums = zero_sums};

  // Grain i after its pair forces are summed: wall contact, external force, second half
  // kick (as in compute_forces_active's gather).
  auto finish = [&](std::size_t i, double& worst, std::ptrdiff_t& bad) SALTUS_INLINE {
    Vec3 f = force_sum[i], t = torque_sum[i];
    std::uint16_t contacts = contact_sum[i];
    if (wall)
      add_wall_contact(
          law, settings_.stiffness, zeta_, r[i], x[i].z, mass[i],
          (flags[i] & kFixed) != 0, [&] { return std::pair{v_pred[i], w_pred[i]}; },
          wall_state[i], f, t, contacts, worst);
    if (has_external) f += external[i];
    contact_count[i] = contacts;
    f_out[i] = f;
    t_out[i] = t;
    if (flags[i] & kAsleep) {
      const double limit = wake_force * mass[i] * g;
      if (norm2(f - sleep_force[i]) > limit * limit) wake[i] = 1;
      return;
    }
    if (flags[i] & (kFixed | kFlying)) return;
    if (!second_half_kick(v_out[i], w_out[i], f, t, im[i], ii[i], half, g, freeze))
      bad = std::min(bad, static_cast<std::ptrdiff_t>(i));
  };

  // Each thread first evaluates its chunks' ghosts (the pairs of earlier chunks into their
  // shared grains), then their own pairs. A chunk's pairs into later chunks write their new
  // histories aside, copied in once those chunks have read the old ones as ghosts
  // (ghosts_done); its grains move for the next step only then too. A shared grain moves
  // only once the earlier chunks' pairs that read it are done (pairs_done). No other grain's finish
  // or kick reads or writes another chunk's data, so no thread waits at a barrier for the others'
  // grains.
  struct alignas(64) Signal {
    std::atomic<int> value{0};
  };
  Signal ghosts_done[kMaxChunks];
  Signal pairs_done[kMaxChunks];
  auto wait_for = [](const Signal& s) {
    for (int turns = 0; s.value.load(std::memory_order_acquire) == 0;) spin_pause(turns);
  };

  std::int64_t broken_tension = 0, broken_shear = 0;
  double worst_ratio = 0.0;
  const std::ptrdiff_t none = static_cast<std::ptrdiff_t>(n);
  std::ptrdiff_t first_bad = none;
  // This pass's row of the pass log, if it is timed.
  const ForcePassRow row(pass_log_);
  auto mark = [&](int thread, int which) { row.mark(thread, which); };
#pragma omp parallel reduction(+ : broken_tension, broken_shear) \
    reduction(max : worst_ratio, moved2) reduction(min : first_bad) if (parallel) \
    num_threads(threads)
  {
    const int team = omp_get_num_threads(), me = omp_get_thread_num();
    mark(me, 0);
    // Pair k through the contact law. Its own chunk (kGhost false) adds it into its first
    // grain, and into its second where that lies in the chunk too (second < own_end), and
    // keeps its history; as a ghost it is added into the second grain only, from a copy of
    // the history that is then dropped.
    auto scalar_pair = [&]<bool kGhost>(std::uint32_t k, std::uint32_t own_end) SALTUS_INLINE {
      const std::uint32_t i = first[k], j = second[k];
      ContactState copy;
      if constexpr (kGhost) copy = state[k];
      ContactState& s = kGhost ? copy : j < own_end ? state[k] : next_state[k];
      const Vec3 d = x[j] + shift[k] - x[i];
      const double reach = r[i] + r[j];
      const double dist2 = norm2(d);
      if (dist2 >= reach * reach && !(s.flags & kBonded)) {
        if (s.flags) s.flags = 0;
        return;
      }
      const double dist = std::sqrt(dist2);
      const Vec3 normal = (1.0 / dist) * d;
      const double overlap = reach - dist;
      const double arm_i = r[i] - 0.5 * overlap, arm_j = r[j] - 0.5 * overlap;
      // Dashpots see the full-step velocity predicted from the last acceleration
      // (kick_and_drift_over, predict_velocities).
      const Vec3 contact_velocity = ScalarContactLaw::contact_velocity(
          v_pred[i], v_pred[j], w_pred[i], w_pred[j], normal, arm_i, arm_j);
      Vec3 f, m, moment_copy;
      Vec3* moment = nullptr;
      if (moments) {
        moment = moments + k;
        if constexpr (kGhost) moment_copy = *moment, moment = &moment_copy;
      }
      const BondBreak broken =
          law.force(normal, overlap, contact_velocity, w_pred[j] - w_pred[i], std::min(r[i], r[j]),
                    stiffness[k], damping[k], s, moment, f, m);
      PairForce pf{f, {}, {}};
      ScalarContactLaw::torques(normal, f, m, arm_i, arm_j, pf.torque_first, pf.torque_second);
      if constexpr (!kGhost) {
        if (broken != BondBreak::kNone) {
          broken_tension += broken == BondBreak::kTension;
          broken_shear += broken == BondBreak::kShear;
          if (record_breaks_) {
#pragma omp critical(saltus_bond_break_log)
            note_break(i, j, x[i] + 0.5 * d, broken);
          }
        }
        // Only a grain put to sleep reads it, after refresh_forces.
        if (store_all) pair_force[k] = pf;
        worst_ratio = std::max(worst_ratio, overlap / (2.0 * std::min(r[i], r[j])));
      }
      if (!(s.flags & kTouching)) return;
      if constexpr (!kGhost) {
        force_sum[i] -= pf.force_on_second;
        torque_sum[i] += pf.torque_first;
        ++contact_sum[i];
      }
      if (kGhost || j < own_end) {
        force_sum[j] += pf.force_on_second;
        torque_sum[j] += pf.torque_second;
        ++contact_sum[j];
      }
    };
    const std::uint32_t group = static_cast<std::uint32_t>(lanes);

    for (int c = me; c < chunks; c += team) {
      const double start = balance ? omp_get_wtime() : 0.0;
      const std::uint32_t row_begin = chunk_first[c], row_end = chunk_first[c + 1];
      if (!sums_zero) clear_sums(row_begin, row_end);
      // The ghosts read what the earlier chunks' threads wrote last step (their grains'
      // positions and velocities, the pairs' histories): asked for all at once first, the
      // lines come over from the other cores in parallel rather than one miss at a time.
      for (std::uint32_t g = ghost_offset[c], g_end = ghost_offset[c + 1]; g < g_end; ++g) {
        const std::uint32_t k = ghost_pairs[g], i = first[k];
        __builtin_prefetch(state + k);
        __builtin_prefetch(x + i);
        __builtin_prefetch(v_pred + i);
        __builtin_prefetch(w_pred + i);
      }
      for (std::uint32_t g = ghost_offset[c], g_end = ghost_offset[c + 1]; g < g_end;) {
        if (vector) g = evaluate_ghost_pairs(lanes, law, kernel, ghost_pairs, g, g_end);
        for (const std::uint32_t stop = std::min(g_end, g + group); g < stop; ++g)
          scalar_pair.template operator()<true>(ghost_pairs[g], row_end);
      }
      ghosts_done[c].value.store(1, std::memory_order_release);
      mark(me, 1);
      if (balance) chunk_seconds[c] += omp_get_wtime() - start;
    }

    for (int c = me; c < chunks; c += team) {
      double start = balance ? omp_get_wtime() : 0.0;
      const std::uint32_t row_begin = chunk_first[c], row_end = chunk_first[c + 1];
      PairKernelArgs own = kernel;
      own.own_end = row_end;
      // Runs of unbonded pairs go eight or four at a time through the vector path
      // (pair_kernel.hpp, the same results bit for bit); a group holding a bonded pair, and
      // the last few pairs, take the scalar one, still in pair order.
      auto run_pairs = [&](std::uint32_t k, std::uint32_t k_end) {
        while (k < k_end) {
          if (vector) k = evaluate_unbonded_pairs(lanes, law, own, k, k_end, worst_ratio);
          for (const std::uint32_t stop = std::min(k_end, k + group); k < stop; ++k)
            scalar_pair.template operator()<false>(k, row_end);
        }
      };
      // The pairs into later chunks write their new histories aside (next_state) until
      // those chunks have read the old ones as ghosts. Parallel bonds' moments are not set
      // aside: there the pairs wait for the ghosts first.
      const std::uint32_t* cross = crossing + crossing_offset[c];
      const std::uint32_t crosses = crossing_offset[c + 1] - crossing_offset[c];
      for (std::uint32_t m = 0; m < crosses; ++m) next_state[cross[m]] = state[cross[m]];
      auto wait_for_ghosts = [&] {
        for (int later = c + 1; later < chunks; ++later) wait_for(ghosts_done[later]);
      };
      if (moments) wait_for_ghosts();
      run_pairs(offset[row_begin], offset[row_end]);
      if (balance) chunk_seconds[c] += omp_get_wtime() - start;
      mark(me, 2);
      wait_for_ghosts();
      mark(me, 3);
      if (balance) start = omp_get_wtime();
      for (std::uint32_t m = 0; m < crosses; ++m) state[cross[m]] = next_state[cross[m]];
      pairs_done[c].value.store(1, std::memory_order_release);
      auto busy = [&] {
        if (balance) chunk_seconds[c] += omp_get_wtime() - start;
      };
      if (!fused) {
        busy();
        continue;
      }
      // Eight or four at a time where the grains need only their pair sums and the kick
      // (pair_kernel.hpp, the same results bit for bit), with prekick kicked for the next
      // step in the same pass; a group that needs more (a sleeping or wall grain) and the
      // last few grains are finished one by one. A shared grain is kicked in this pass only
      // once the earlier chunks' pairs are done; else last, with its whole group where that
      // was finished eight or four at a time (group_deferred_).
      bool earlier_done = c == 0;
      auto shared_kick_now = [&](std::uint32_t i, std::uint32_t stop) {
        bool any = false;
        for (std::uint32_t l = i; l < stop; ++l) any |= shared[l] != 0;
        if (!any || earlier_done) return true;
        for (int earlier = 0; earlier < c; ++earlier)
          if (pairs_done[earlier].value.load(std::memory_order_acquire) == 0) return false;
        return earlier_done = true;
      };
      for (std::uint32_t i = row_begin; i < row_end;) {
        const std::uint32_t stop = std::min(row_end, i + group);
        const bool kick_here = prekick && shared_kick_now(i, stop);
        if (lanes > 1 && stop == i + group &&
            finish_grains(lanes, finish_args, i, first_bad, worst_ratio,
                          kick_here ? &kick : nullptr, moved2)) {
          if (prekick) group_deferred[i] = kick_here ? kGroupKicked : kGroupLater;
          i += group;
          continue;
        }
        if (prekick) group_deferred[i] = kick_here ? kGroupKicked : kSharedLater;
        for (; i < stop; ++i) {
          finish(i, worst_ratio, first_bad);
          if (prekick && (kick_here || !shared[i])) {
            kick_grain(kick, i, true, moved2);
            clear_sums(i, i + 1);
          }
        }
      }
      busy();
    }
    mark(me, 4);

    if (prekick) {
      for (int c = me; c < chunks; c += team) {
        const std::uint32_t begin = shared_offset[c], end = shared_offset[c + 1];
        const std::uint32_t row_begin = chunk_first[c];
        auto group_of = [&](std::uint32_t m) {
          return row_begin + (shared_grains[m] - row_begin) / group * group;
        };
        for (int earlier = 0; earlier < c; ++earlier) wait_for(pairs_done[earlier]);
        const double start = balance ? omp_get_wtime() : 0.0;
        for (std::uint32_t m = begin; m < end; ++m) {
          const std::uint32_t at = group_of(m);
          if (group_deferred[at] == kSharedLater) {
            kick_grain(kick, shared_grains[m], true, moved2);
            clear_sums(shared_grains[m], shared_grains[m] + 1);
          } else if (group_deferred[at] == kGroupLater && (m == begin || group_of(m - 1) < at)) {
            kick_grains(lanes, kick, at, at + group, moved2);  // at its first shared grain
            clear_sums(at, at + group);
          }
        }
        if (balance) chunk_seconds[c] += omp_get_wtime() - start;
      }
    }
    mark(me, 5);
  }
  row.end();
  if (prekick) {
    max_displacement2_ = moved2;
    prekicked_ = true;
  }
  if (balance) partition_.count_pass();
  broken_tension_ += broken_tension;
  broken_shear_ += broken_shear;

  if (has_external) {
    std::fill(external_force_.begin(), external_force_.end(), Vec3{});
    external_->add(p, contact_count_, settings_.time_step, external_force_);
    const std::ptrdiff_t grains = static_cast<std::ptrdiff_t>(n);
#pragma omp parallel for schedule(static) reduction(min : first_bad) \
    reduction(max : worst_ratio) if (grains >= settings_.parallel_min_grains) num_threads(threads)
    for (std::ptrdiff_t i = 0; i < grains; ++i)
      finish(static_cast<std::size_t>(i), worst_ratio, first_bad);
  }
  max_overlap_ratio_ = worst_ratio;

  if (first_bad < none) throw SimulationError(step_ + 1, first_bad, "non-finite velocity");
  if (max_overlap_ratio_ > settings_.max_overlap_ratio) throw_overlap_error();
  sums_zeroed_ = zero_sums;
}

// The active set on: pairs over the compact active list, and a gather of the stored pair
// forces for the grains that need it.
void DemSystem::compute_forces_active() {
  auto& p = particles_;
  auto& L = list_;
  if (active_.dirty()) update_active_lists();
  const std::ptrdiff_t pairs =
      static_cast<std::ptrdiff_t>(active_.pairs().size());
  const std::ptrdiff_t n = static_cast<std::ptrdiff_t>(p.size());
  const std::ptrdiff_t gathered = static_cast<std::ptrdiff_t>(active_.gather().size());
  const std::uint32_t* active_pairs = active_.pairs().data();
  const std::uint32_t* gather = active_.gather().data();
  std::uint8_t* wake = active_.wake_flags().data();
  const std::uint8_t* flags = p.flags.data();
  const double wake_speed = active_.settings().wake_speed;
  const int threads = settings_.threads > 0 ? settings_.threads : omp_get_max_threads();
  const ContactLaw law = law_;
  Vec3* moments = L.bond_moment.empty() ? nullptr : L.bond_moment.data();
  const Vec3* x = p.position.data();
  const Vec3* v = p.velocity.data();
  const Vec3* w = p.angular_velocity.data();
  const double* r = p.radius.data();
  std::int64_t broken_tension = 0, broken_shear = 0;
  double worst_ratio = 0.0;
  const double half = 0.5 * settings_.time_step;
  const double g = settings_.gravity;
  const Vec3* fq = p.force.data();
  const Vec3* tq = p.torque.data();
  const double* im = p.inv_mass.data();
  const double* ii = p.inv_inertia.data();
  auto predicted_velocity = [&](std::uint32_t q) {
    return full_step_velocity(v[q], fq[q], im[q], half, g);
  };

  auto pair = [&](std::ptrdiff_t m, std::int64_t& broken_tension, std::int64_t& broken_shear,
                  double& worst_ratio, bool& woke) SALTUS_INLINE {
    const std::size_t k = active_pairs[m];
    ContactState& state = L.state[k];
    const std::uint32_t i = L.first[k], j = L.second[k];
    const Vec3 d = x[j] + L.shift[k] - x[i];
    const double reach = r[i] + r[j];
    const double dist2 = norm2(d);
    if (dist2 >= reach * reach && !(state.flags & kBonded)) {
      if (state.flags) state.flags = 0;  // no store for the usual idle pair
      return;
    }
    const double dist = std::sqrt(dist2);
    const Vec3 normal = (1.0 / dist) * d;
    const double overlap = reach - dist;
    const double arm_i = r[i] - 0.5 * overlap, arm_j = r[j] - 0.5 * overlap;
    // Dashpots see the full-step velocity predicted from the last acceleration,
    // v^{n+1} ~ v^{n+1/2} + (dt/2) a^n: second order, where the bare half-step velocity
    // would bias the restitution by a few per cent at 25 steps per contact.
    const Vec3 vi = predicted_velocity(i), vj = predicted_velocity(j);
    const Vec3 wi = w[i] + (half * ii[i]) * tq[i], wj = w[j] + (half * ii[j]) * tq[j];
    const Vec3 contact_velocity =
        ScalarContactLaw::contact_velocity(vi, vj, wi, wj, normal, arm_i, arm_j);
    Vec3 f, moment;
    const BondBreak broken = law.force(normal, overlap, contact_velocity, wj - wi,
                                       std::min(r[i], r[j]), L.stiffness[k], L.damping[k],
                                       state, moments ? moments + k : nullptr, f, moment);
    if (state.flags & kTouching) {
      // A sleeper touched by a fast mover wakes. Decided here, where no velocity is being
      // written (the gather kicks grains while others read them).
      const bool asleep_i = flags[i] & kAsleep, asleep_j = flags[j] & kAsleep;
      if (asleep_i != asleep_j) {
        const std::uint32_t mover = asleep_i ? j : i, sleeper = asleep_i ? i : j;
        if (!(flags[mover] & kFixed) &&
            norm(v[mover]) + r[mover] * norm(w[mover]) > wake_speed) {
          std::atomic_ref<std::uint8_t>(wake[sleeper]).store(1, std::memory_order_relaxed);
          woke = true;
        }
      }
    }
    if (broken != BondBreak::kNone) {
      broken_tension += broken == BondBreak::kTension;
      broken_shear += broken == BondBreak::kShear;
      if (record_breaks_) {
#pragma omp critical(saltus_bond_break_log)
        note_break(i, j, x[i] + 0.5 * d, broken);
      }
      // A bond break wakes both grains.
      std::atomic_ref<std::uint8_t>(wake[i]).store(1, std::memory_order_relaxed);
      std::atomic_ref<std::uint8_t>(wake[j]).store(1, std::memory_order_relaxed);
      woke = true;
    }
    PairForce& pf = L.pair_force[k];
    pf.force_on_second = f;
    ScalarContactLaw::torques(normal, f, moment, arm_i, arm_j, pf.torque_first, pf.torque_second);
    worst_ratio = std::max(worst_ratio, overlap / (2.0 * std::min(r[i], r[j])));
  };
  // Whether any grain was flagged to wake: most steps wake none, and then the wake pass
  // over the gathered grains is skipped.
  bool woke = false;
  if (pairs >= settings_.parallel_min_pairs) {
#pragma omp parallel for schedule(static) reduction(+ : broken_tension, broken_shear) \
    reduction(max : worst_ratio) reduction(|| : woke) num_threads(threads)
    for (std::ptrdiff_t m = 0; m < pairs; ++m)
      pair(m, broken_tension, broken_shear, worst_ratio, woke);
  } else {
    for (std::ptrdiff_t m = 0; m < pairs; ++m)
      pair(m, broken_tension, broken_shear, worst_ratio, woke);
  }
  broken_tension_ += broken_tension;
  broken_shear_ += broken_shear;
  max_overlap_ratio_ = worst_ratio;

  if (external_) {
    // Only the gathered grains' entries are read, so only they are zeroed (a pass over
    // every grain was 7 % of a 22k-grain saltation step); the others are zeroed whenever
    // the lists change, so what add() writes outside them cannot pile up.
    for (const std::uint32_t i : active_.gather()) external_force_[i] = {};
    external_->add(p, contact_count_, settings_.time_step, external_force_);
  }

  const bool wall = settings_.box.wall_at_bottom;
  const bool has_external = external_ != nullptr;
  const bool freeze = settings_.freeze_rotation;
  const double wake_force = active_.settings().wake_force;
  std::ptrdiff_t first_bad = n;
  Vec3* f_out = p.force.data();
  Vec3* t_out = p.torque.data();
  Vec3* v_out = p.velocity.data();
  Vec3* w_out = p.angular_velocity.data();
  const double* mass = p.mass.data();
  const Vec3* sleep_force = active_.sleep_forces().data();
  const std::uint32_t* gather_offset = active_.gather_offset().data();
  const std::uint32_t* gather_codes = active_.gather_codes().data();
  const ActiveSet::FrozenSum* frozen = active_.frozen().data();

  auto gather_grain = [&](std::ptrdiff_t m, std::ptrdiff_t& first_bad, double& worst_ratio,
                          bool& woke) SALTUS_INLINE {
    const std::ptrdiff_t i = static_cast<std::ptrdiff_t>(gather[m]);
    const bool asleep = (flags[i] & kAsleep) != 0;
    // Frozen pairs first, then the evaluated ones in incidence order: for a moving grain
    // (no frozen pair) the same sum, bit for bit, as a gather over all its pairs.
    Vec3 f = frozen[m].force, t = frozen[m].torque;
    std::uint16_t contacts = frozen[m].contacts;
    for (std::uint32_t e = gather_offset[m]; e < gather_offset[m + 1]; ++e) {
      const std::uint32_t code = gather_codes[e];
      const std::uint32_t k = code >> 1;
      if (!(L.state[k].flags & kTouching)) continue;
      const PairForce& pf = L.pair_force[k];
      ++contacts;
      add_pair_share(code, pf, f, t);
    }
    if (wall)
      add_wall_contact(law, settings_.stiffness, zeta_, r[i], x[i].z, mass[i],
                       (flags[i] & kFixed) != 0,
                       [&] {
                         return std::pair{predicted_velocity(static_cast<std::uint32_t>(i)),
                                          w[i] + (half * ii[i]) * tq[i]};
                       },
                       wall_state_[i], f, t, contacts, worst_ratio);
    if (has_external) f += external_force_[i];
    contact_count_[i] = contacts;
    f_out[i] = f;
    t_out[i] = t;
    if (asleep) {
      const double limit = wake_force * mass[i] * g;
      if (norm2(f - sleep_force[i]) > limit * limit) {
        wake[i] = 1;
        woke = true;
      }
      return;
    }
    if (flags[i] & (kFixed | kFlying)) return;
    if (!second_half_kick(v_out[i], w_out[i], f, t, im[i], ii[i], half, g, freeze))
      first_bad = std::min(first_bad, i);
  };
  if (gathered >= settings_.parallel_min_grains) {
#pragma omp parallel for schedule(static) reduction(min : first_bad) \
    reduction(max : worst_ratio) reduction(|| : woke) num_threads(threads)
    for (std::ptrdiff_t m = 0; m < gathered; ++m) gather_grain(m, first_bad, worst_ratio, woke);
  } else {
    for (std::ptrdiff_t m = 0; m < gathered; ++m) gather_grain(m, first_bad, worst_ratio, woke);
  }
  max_overlap_ratio_ = worst_ratio;
  pair_forces_complete_ = true;  // every pair of a moving grain; frozen ones were before

  if (first_bad < n) throw SimulationError(step_ + 1, first_bad, "non-finite velocity");
  if (max_overlap_ratio_ > settings_.max_overlap_ratio) throw_overlap_error();

  // Wake serially in index order (deterministic), then let the still ones fall asleep.
  if (woke) active_.wake_flagged(p);
  if ((step_ + 1) % active_.settings().check_interval == 0)
    active_.check_sleep(p, contact_count_, settings_.gravity);
  if (active_.dirty()) update_active_lists();
}

bool DemSystem::multirate_on() const {
  return settings_.multirate > 1 && (external_ == nullptr || external_->supports_free_flight());
}

FlightStep DemSystem::flight_step() const {
  return {step_,         settings_.time_step,           settings_.gravity, settings_.skin,
          settings_.box.wall_at_bottom, settings_.multirate, external_};
}

void DemSystem::advance_flights() {
  const FlightStep s = flight_step();
  flights_.land_due(particles_, s);
  if (rebuild_pending_) return;
  flights_.launch(particles_, list_, contact_count_, reference_position_,
                  active_.enabled() ? &active_.awake() : nullptr, s);
}

void DemSystem::land_all_flyers() {
  if (!flights_.flyers().empty()) flights_.land_all(particles_, flight_step());
}

void DemSystem::land_flyers_for_rebuild() {
  // Everyone else has taken this step's kick and drift: land the flyers at the start of the
  // step, then give them the same kick and drift.
  const std::vector<std::uint32_t>& landed = flights_.land_all(particles_, flight_step());
  auto& p = particles_;
  const double dt = settings_.time_step, half = 0.5 * dt, g = settings_.gravity;
  for (const std::uint32_t i : landed) {
    if (p.flags[i] & (kFixed | kAsleep)) continue;
    p.velocity[i] += (half * p.inv_mass[i]) * p.force[i];
    p.velocity[i].z -= half * g;
    p.position[i] += dt * p.velocity[i];
  }
  // With the active set off the dashpots read the full-step velocities predicted in the
  // kick; the landed grains take theirs here.
  if (!active_.enabled() && predicted_velocity_.size() == p.size()) {
    for (const std::uint32_t i : landed) {
      predicted_velocity_[i] =
          full_step_velocity(p.velocity[i], p.force[i], p.inv_mass[i], half, g);
      predicted_angular_velocity_[i] =
          p.angular_velocity[i] + (half * p.inv_inertia[i]) * p.torque[i];
    }
  }
}

void DemSystem::update_active_lists() { active_.update_lists(particles_, list_, external_force_); }

void DemSystem::throw_overlap_error() const {
  const auto& p = particles_;
  const auto& L = list_;
  const Vec3* x = p.position.data();
  const double* r = p.radius.data();
  const bool wall = settings_.box.wall_at_bottom;
  // Name the grain: the first one whose contact exceeds the limit.
  std::int64_t grain = -1;
  for (std::size_t k = 0; k < L.size() && grain < 0; ++k) {
    if (!(L.state[k].flags & kTouching)) continue;
    const Vec3 d = x[L.second[k]] + L.shift[k] - x[L.first[k]];
    const double overlap = r[L.first[k]] + r[L.second[k]] - norm(d);
    if (overlap / (2.0 * std::min(r[L.first[k]], r[L.second[k]])) > settings_.max_overlap_ratio)
      grain = L.first[k];
  }
  if (grain < 0) {
    for (std::size_t i = 0; i < p.size(); ++i) {
      if (wall && (r[i] - x[i].z) / (2.0 * r[i]) > settings_.max_overlap_ratio) {
        grain = static_cast<std::int64_t>(i);
        break;
      }
    }
  }
  char ratio[32];
  std::snprintf(ratio, sizeof ratio, "%.3g", max_overlap_ratio_);
  throw SimulationError(step_ + 1, grain,
                        std::string("overlap of ") + ratio + " diameters exceeds the limit of " +
                            std::to_string(settings_.max_overlap_ratio) +
                            " (time step too large or impact too fast for the stiffness)");
}

bool DemSystem::slow(std::size_t i) const {
  return contact_count_[i] > 0 && active_.slow_moving(particles_, i);
}

bool DemSystem::active_lists_match_a_full_pass() {
  return active_.lists_match_a_full_pass(particles_, list_, external_force_);
}

void DemSystem::set_active_set(const ActiveSetSettings& settings) {
  ActiveSetSettings a = settings;
  const auto& p = particles_;
  double mean_d = 0.0, mean_m = 0.0;
  std::size_t free = 0;
  for (std::size_t i = 0; i < p.size(); ++i) {
    if (p.is_fixed(i)) continue;
    mean_d += 2.0 * p.radius[i];
    mean_m += p.mass[i];
    ++free;
  }
  if (free > 0) {
    mean_d /= static_cast<double>(free);
    mean_m /= static_cast<double>(free);
  }
  const double gd = std::sqrt(std::max(settings_.gravity, 1e-3) * mean_d);
  if (a.sleep_speed <= 0.0) a.sleep_speed = 0.3 * gd;
  if (a.wake_speed <= 0.0) a.wake_speed = gd;
  if (a.sleep_steps <= 0 && free > 0 && settings_.time_step > 0.0) {
    const double k = pair_stiffness(0.5 * mean_d, 0.5 * mean_d);
    const double contact = clamped_contact_duration(k, 0.5 * mean_m, zeta_);
    a.sleep_steps = static_cast<int>(std::ceil(10.0 * contact / settings_.time_step));
  }
  a.check_interval = std::max(1, a.check_interval);
  a.sleep_steps = std::max(a.sleep_steps, a.check_interval);
  const bool was_enabled = settings_.active_set.enabled;
  settings_.active_set = a;
  // Off -> on as well: a grain still asleep from a restored state would freeze (sum once)
  // pair forces that the loop over all pairs did not store. Grains go to sleep again by
  // sleep_resting_grains(), from complete pair forces, or after active steps.
  active_.configure(a);
  if (was_enabled != a.enabled) wake_all();
  active_.invalidate();
}

std::size_t DemSystem::sleep_resting_grains() {
  if (!active_.enabled()) return 0;
  // A grain put to sleep sums its pairs' stored forces once (update_active_lists); the
  // scenes call refresh_forces() just before, which stores them all.
  if (!pair_forces_complete_) refresh_forces();
  std::size_t count = 0;
  for (std::size_t i = 0; i < particles_.size(); ++i) {
    if (particles_.flags[i] & (kFixed | kAsleep)) continue;
    if (slow(i)) {
      active_.put_to_sleep(particles_, i);
      ++count;
    }
  }
  if (active_.dirty()) update_active_lists();
  return count;
}

void DemSystem::wake_all() { active_.wake_all(particles_); }

std::size_t DemSystem::awake_count() const {
  std::size_t n = 0;
  for (auto f : particles_.flags) n += !(f & (kFixed | kAsleep));
  return n;
}

std::int64_t DemSystem::install_bonds(double gap_tolerance) {
  if (rebuild_pending_) rebuild_neighbors();
  std::int64_t bonds = 0;
  for (std::size_t k = 0; k < list_.size(); ++k) {
    const std::uint32_t i = list_.first[k], j = list_.second[k];
    if ((particles_.flags[i] | particles_.flags[j]) & kImpactor) continue;
    const Vec3 d = particles_.position[j] + list_.shift[k] - particles_.position[i];
    const double gap = norm(d) - particles_.radius[i] - particles_.radius[j];
    // Grains placed exactly touching may differ from zero gap by rounding.
    if (gap <= std::max(gap_tolerance, 1e-9 * (particles_.radius[i] + particles_.radius[j]))) {
      list_.state[k].flags |= kBonded | kTouching;
      ++bonds;
    }
  }
  return bonds;
}

void DemSystem::clear_bonds() {
  for (auto& s : list_.state) s.flags &= static_cast<std::uint8_t>(~kBonded);
}

std::size_t DemSystem::add_particle(const Vec3& position, double radius, double density,
                                    std::uint8_t flags) {
  const std::size_t i = particles_.add(position, radius, density, flags);
  contact_count_.push_back(0);
  wall_state_.push_back({});
  external_force_.push_back({});
  reference_position_.push_back(position);
  active_.add_grain();
  flights_.add_grain();
  rebuild_pending_ = true;
  return i;
}

BondCounts DemSystem::bonds() const {
  BondCounts c;
  for (const auto& s : list_.state) c.intact += (s.flags & kBonded) != 0;
  c.broken_tension = broken_tension_;
  c.broken_shear = broken_shear_;
  return c;
}

std::int64_t DemSystem::touching_pairs() const {
  std::int64_t n = 0;
  for (const auto& s : list_.state) n += (s.flags & kTouching) != 0;
  return n;
}

}  // namespace saltus::solver
