// Hdf5BedCache (storage/hdf5_bed_cache.hpp): a settled bed survives the file bit for bit,
// an unreadable entry is a miss that the next build replaces, concurrent writers of one key
// never leave a torn entry, and the size cap removes the least recently used beds.
#include "storage/hdf5_bed_cache.hpp"

#include <bit>
#include <chrono>
#include <cstdint>
#include <fstream>
#include <vector>

#include "tests/storage/synthetic_run.hpp"
#include <gtest/gtest.h>
#include <sys/wait.h>
#include <unistd.h>

#include "solver/scenes/bed_scene.hpp"
#include "solver/scenes/scene_setup.hpp"

namespace saltus::storage {
namespace {

namespace fs = std::filesystem;
using saltus::storage::testing::fresh_folder;

solver::JobConfig small_bed() {
  solver::JobConfig c = solver::default_job_config(solver::Scene::kSplash);
  const double d = c.material.diameter_mean;
  c.material.cohesion = 1e-4;  // a bed that stands on its bonds
  c.bed.length = 10 * d;
  c.bed.width = 8 * d;
  c.bed.height = 5 * d;
  return c;
}

// One bed for the whole suite: settling it is the slow part.
const solver::SolverState& small_bed_state() {
  static const solver::SolverState state = [] {
    const solver::JobConfig c = small_bed();
    const solver::SettledBed bed = solver::build_settled_bed(c, 2);
    return solver::settled_bed_to_state(bed, solver::bed_cache_key(c));
  }();
  return state;
}

bool same_state(const solver::SolverState& a, const solver::SolverState& b) {
  if (a.header != b.header || a.integers != b.integers || a.reals.size() != b.reals.size())
    return false;
  for (const auto& [name, values] : a.reals) {
    const auto it = b.reals.find(name);
    if (it == b.reals.end() || it->second.size() != values.size()) return false;
    for (std::size_t i = 0; i < values.size(); ++i)
      if (std::bit_cast<std::uint64_t>(values[i]) != std::bit_cast<std::uint64_t>(it->second[i]))
        return false;
  }
  return true;
}

// The bed as if it had been built for `key` (the cache checks the key in the header).
solver::SolverState state_for(const std::string& key) {
  solver::SolverState state = small_bed_state();
  state.header["key"] = key;
  return state;
}

void overwrite_middle(const fs::path& file) {
  const auto size = fs::file_size(file);
  std::fstream f(file, std::ios::in | std::ios::out | std::ios::binary);
  f.seekp(static_cast<std::streamoff>(size / 3));
  const std::vector<char> garbage(size / 3, '\x5a');
  f.write(garbage.data(), static_cast<std::streamsize>(garbage.size()));
}

TEST(Hdf5BedCache, MissWhenEmpty) {
  Hdf5BedCache cache(fresh_folder("bed_cache_empty") / "never-created");
  EXPECT_FALSE(cache.load(std::string(64, 'a')).has_value());
}

TEST(Hdf5BedCache, SettledBedRoundTripsBitIdentical) {
  const solver::JobConfig c = small_bed();
  const solver::BedCacheKey key = solver::bed_cache_key(c);
  Hdf5BedCache cache(fresh_folder("bed_cache_round_trip"));
  cache.store(key.hash, small_bed_state());
  EXPECT_TRUE(fs::exists(cache.entry_path(key.hash)));
  const auto loaded = cache.load(key.hash);
  ASSERT_TRUE(loaded.has_value());
  EXPECT_TRUE(same_state(*loaded, small_bed_state()));
  // And back into a bed that saves to the very same arrays.
  const solver::SettledBed bed = solver::settled_bed_from_state(
      *loaded, solver::dem_settings(c, {c.bed.length, c.bed.width, true}, 2), key);
  EXPECT_TRUE(same_state(solver::settled_bed_to_state(bed, key), small_bed_state()));
}

TEST(Hdf5BedCache, CorruptEntryIsAMissAndTheNextBuildReplacesIt) {
  const solver::JobConfig c = small_bed();
  const std::string key = solver::bed_cache_key(c).hash;
  Hdf5BedCache cache(fresh_folder("bed_cache_corrupt"));
  cache.store(key, small_bed_state());
  overwrite_middle(cache.entry_path(key));
  EXPECT_FALSE(cache.load(key).has_value());

  const solver::SettledBed rebuilt = solver::build_settled_bed(c, 2, {}, &cache);
  EXPECT_FALSE(rebuilt.from_cache);
  const auto replaced = cache.load(key);
  ASSERT_TRUE(replaced.has_value());
  EXPECT_TRUE(same_state(*replaced, small_bed_state()));
  EXPECT_TRUE(solver::build_settled_bed(c, 2, {}, &cache).from_cache);

  // A truncated file and a file that is not HDF5 at all are misses too.
  fs::resize_file(cache.entry_path(key), fs::file_size(cache.entry_path(key)) / 2);
  EXPECT_FALSE(cache.load(key).has_value());
  std::ofstream(cache.entry_path(key)) << "not a bed";
  EXPECT_FALSE(cache.load(key).has_value());
}

TEST(Hdf5BedCache, EntryStoredUnderAnotherKeyIsAMiss) {
  Hdf5BedCache cache(fresh_folder("bed_cache_other_key"));
  const std::string key = solver::bed_cache_key(small_bed()).hash;
  cache.store(key, small_bed_state());
  const std::string other(64, 'b');
  fs::copy_file(cache.entry_path(key), cache.entry_path(other));
  EXPECT_FALSE(cache.load(other).has_value());
  EXPECT_TRUE(cache.load(key).has_value());
}

TEST(Hdf5BedCache, RejectsKeysThatAreNotPlainFileNames) {
  Hdf5BedCache cache(fresh_folder("bed_cache_bad_key"));
  for (const std::string& key :
       std::vector<std::string>{"", "../escape", "a/b", "with space", std::string(129, 'a')}) {
    EXPECT_THROW(cache.load(key), std::invalid_argument) << key;
    EXPECT_THROW(cache.store(key, small_bed_state()), std::invalid_argument) << key;
  }
}

TEST(Hdf5BedCache, ConcurrentWritersOfOneKeyNeverLeaveATornEntry) {
  const fs::path folder = fresh_folder("bed_cache_concurrent");
  const std::string key = solver::bed_cache_key(small_bed()).hash;
  const solver::SolverState& state = small_bed_state();
  // Processes, not threads: this is how jobs share the cache (and HDF5 is not thread-safe).
  std::vector<pid_t> writers;
  for (int w = 0; w < 3; ++w) {
    const pid_t pid = ::fork();
    ASSERT_GE(pid, 0);
    if (pid == 0) {
      int status = 0;
      try {
        Hdf5BedCache cache(folder);
        for (int i = 0; i < 8; ++i) cache.store(key, state);
      } catch (...) {
        status = 1;
      }
      ::_exit(status);
    }
    writers.push_back(pid);
  }
  Hdf5BedCache reader(folder);
  int hits = 0, reads = 0, failed_writers = 0;
  std::vector<bool> done(writers.size(), false);
  bool running = true;
  while (running) {
    running = false;
    for (std::size_t w = 0; w < writers.size(); ++w) {
      if (done[w]) continue;
      int status = 0;
      if (::waitpid(writers[w], &status, WNOHANG) == 0) {
        running = true;
      } else {
        done[w] = true;
        failed_writers += !(WIFEXITED(status) && WEXITSTATUS(status) == 0);
      }
    }
    if (auto loaded = reader.load(key)) {
      ++hits;
      ASSERT_TRUE(same_state(*loaded, state)) << "read " << reads;
    }
    ++reads;
  }
  EXPECT_EQ(failed_writers, 0);
  EXPECT_GT(hits, 0);
  const auto final_entry = reader.load(key);
  ASSERT_TRUE(final_entry.has_value());
  EXPECT_TRUE(same_state(*final_entry, state));
  for (const auto& item : fs::directory_iterator(folder))
    EXPECT_EQ(item.path().extension(), ".h5") << "left behind: " << item.path();
}

TEST(Hdf5BedCache, SizeCapRemovesTheLeastRecentlyUsedEntries) {
  const fs::path folder = fresh_folder("bed_cache_cap");
  Hdf5BedCache probe(folder);
  const std::string a(64, 'a'), b(64, 'b'), c(64, 'c');
  probe.store(a, state_for(a));
  const auto entry_bytes = fs::file_size(probe.entry_path(a));
  fs::remove(probe.entry_path(a));

  Hdf5BedCache cache(folder, entry_bytes * 5 / 2);  // room for two entries
  const auto now = fs::file_time_type::clock::now();
  cache.store(a, state_for(a));
  fs::last_write_time(cache.entry_path(a), now - std::chrono::minutes(20));
  cache.store(b, state_for(b));
  fs::last_write_time(cache.entry_path(b), now - std::chrono::minutes(10));
  ASSERT_TRUE(cache.load(a).has_value());  // a is now the most recently used
  cache.store(c, state_for(c));
  EXPECT_TRUE(fs::exists(cache.entry_path(a)));
  EXPECT_FALSE(fs::exists(cache.entry_path(b)));
  EXPECT_TRUE(fs::exists(cache.entry_path(c)));
}

TEST(Hdf5BedCache, StaleTemporaryFilesOfCrashedWritersAreRemoved) {
  const fs::path folder = fresh_folder("bed_cache_stale");
  const fs::path stale = folder / (std::string(64, 'd') + ".h5.tmp.99999.0");
  const fs::path recent = folder / (std::string(64, 'e') + ".h5.tmp.99999.1");
  std::ofstream(stale) << "torn";
  std::ofstream(recent) << "being written";
  fs::last_write_time(stale, fs::file_time_type::clock::now() - std::chrono::hours(2));
  Hdf5BedCache cache(folder);
  cache.store(std::string(64, 'a'), small_bed_state());
  EXPECT_FALSE(fs::exists(stale));
  EXPECT_TRUE(fs::exists(recent));  // may belong to a live writer
}

}  // namespace
}  // namespace saltus::storage
