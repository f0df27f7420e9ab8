// BedCache: settled beds (bed_scene.hpp) kept between jobs, so that repeated splash and
// saltation jobs on the same bed skip its deposition and settling (tens of seconds for the
// reference bed). A bed is looked up by a content key: the SHA-256 of a canonical JSON of
// everything build_settled_bed's result depends on, namely
//   - the whole config (to_json) except the fields that only the scene after the bed reads:
//     scene, name, impactor, collision, realizations, wind, bed_model, calibration,
//     splash_function, output, and the numerics duration, output/wind/checkpoint intervals
//     and threads;
//   - the time step the bed is settled with, resolved (numerics.time_step or
//     t_c,min / contact_steps, which depends on the scene through the impactor's diameter);
//   - kBedRecipeVersion.
// A calibration's worn bed (bed_wear.hpp) is stored under a key of its own: these fields
// plus the wear and the impactor's diameter.
// It is a deny-list on purpose: a config key added later is part of the key until someone
// shows it does not change the bed (a needless miss, never a wrong bed). Threads are left
// out because the DEM is bit-identical for any thread count (dem_system.hpp; tested in
// tests/solver/bed_cache_test.cpp).
//
// The solver does no I/O: BedCache is implemented in storage/ (hdf5_bed_cache.hpp). A
// cache may be shared by concurrent jobs; implementations say how they stay consistent.
#pragma once

#include <map>
#include <mutex>
#include <optional>
#include <string>

#include <nlohmann/json.hpp>

#include "solver/core/checkpoint.hpp"
#include "solver/dem/dem_system.hpp"
#include "solver/config/job_config.hpp"

namespace saltus::solver {

struct SettledBed;

// Bump whenever deposition, settling, bonding or the DEM itself change what a config
// produces (bed_builder.cpp, bed_scene.cpp, dem_system.cpp, contact laws), so that beds
// cached by an older Saltus are not reused.
// 2: beds in Morton order. 3: falling grains are not quenched; a cohesive bed comes to
// rest on its own bonds.
inline constexpr int kBedRecipeVersion = 3;

struct BedCacheKey {
  std::string hash;       // 64 hex digits
  nlohmann::json fields;  // what was hashed (stored with the entry for inspection)
};

BedCacheKey bed_cache_key(const JobConfig& config);

class BedCache {
 public:
  virtual ~BedCache() = default;
  // The state stored under `key`, or nullopt when there is none or it cannot be read.
  virtual std::optional<SolverState> load(const std::string& key) = 0;
  // Stores `state` under `key`, replacing any entry. Throws on I/O failure.
  virtual void store(const std::string& key, const SolverState& state) = 0;
};

// A cache that lives as long as the object, in memory: what a job that reuses its own
// beds (the splash_calibration scene, whose points share their beds) uses when its host
// gives it no cache. Thread-safe (one lock; entries are copied in and out).
class MemoryBedCache final : public BedCache {
 public:
  std::optional<SolverState> load(const std::string& key) override {
    std::lock_guard lock(mutex_);
    const auto it = entries_.find(key);
    return it == entries_.end() ? std::nullopt : std::optional<SolverState>(it->second);
  }
  void store(const std::string& key, const SolverState& state) override {
    std::lock_guard lock(mutex_);
    entries_[key] = state;
  }
  std::size_t size() const {
    std::lock_guard lock(mutex_);
    return entries_.size();
  }

 private:
  mutable std::mutex mutex_;
  std::map<std::string, SolverState> entries_;
};

// The settled bed as a cache entry: its DemSystem (dem_state.hpp, prefix "dem/"), the
// measured bed properties and, in the header, the key it was built for.
SolverState settled_bed_to_state(const SettledBed& bed, const BedCacheKey& key);

// The bed back, its system built with `settings` (the job's, as build_settled_bed makes
// them). Throws std::invalid_argument when the entry is not a bed of `key` (another key,
// another recipe version or time step, missing or inconsistent arrays).
SettledBed settled_bed_from_state(const SolverState& state, const DemSettings& settings,
                                  const BedCacheKey& key);

}  // namespace saltus::solver
