#include "storage/hdf5_checkpoint_store.hpp"

#include <cstring>
#include <fstream>
#include <limits>
#include <random>

#include "tests/storage/synthetic_run.hpp"
#include <gtest/gtest.h>

#include "storage/hdf5_handle.hpp"

namespace saltus::storage {
namespace {

using saltus::storage::testing::fresh_folder;

bool bit_identical(const std::vector<double>& a, const std::vector<double>& b) {
  return a.size() == b.size() &&
         (a.empty() || std::memcmp(a.data(), b.data(), a.size() * sizeof(double)) == 0);
}

solver::SolverState sample_state() {
  solver::SolverState state;
  state.header = {{"scene", "saltation"},
                  {"step", 123456789},
                  {"time", 0.1 + 0.2},
                  {"rng", "13249875612398765 98712 3 4"},
                  {"counters", {{"bonds_broken_tension", 3}}}};
  std::mt19937_64 rng(42);
  std::uniform_real_distribution<double> uniform(-1.0, 1.0);
  std::vector<double> position(3000);
  for (auto& x : position) x = uniform(rng) * 1.0e-3;
  position[0] = -0.0;
  position[1] = std::numeric_limits<double>::denorm_min();
  position[2] = std::numeric_limits<double>::infinity();
  position[3] = -std::numeric_limits<double>::max();
  std::uint64_t payload = 0x7ff8dead'beef0001ULL;  // a NaN with a payload
  std::memcpy(&position[4], &payload, sizeof payload);
  state.reals["position"] = position;
  state.reals["contact/history tangential"] = {1.0 / 3.0,
                                               2.0e-300};  // key with a slash and a space
  state.reals["empty"] = {};
  state.integers["contact_pairs"] = {std::numeric_limits<std::int64_t>::min(), -1, 0,
                                     std::numeric_limits<std::int64_t>::max()};
  state.integers["rng%state"] = {7};
  return state;
}

TEST(Hdf5CheckpointStore, LoadIsEmptyBeforeTheFirstSave) {
  const auto folder = fresh_folder("checkpoint_empty");
  Hdf5CheckpointStore store(folder);
  EXPECT_FALSE(store.load().has_value());
  std::filesystem::remove_all(folder);
}

TEST(Hdf5CheckpointStore, RoundTripsEveryArrayBitForBit) {
  const auto folder = fresh_folder("checkpoint_round_trip");
  const auto state = sample_state();
  Hdf5CheckpointStore store(folder);
  store.save(state);
  EXPECT_TRUE(std::filesystem::exists(folder / "checkpoint.h5"));
  EXPECT_FALSE(std::filesystem::exists(folder / "checkpoint.h5.tmp"));

  const auto loaded = Hdf5CheckpointStore(folder).load();  // a fresh store, as after a restart
  ASSERT_TRUE(loaded.has_value());
  EXPECT_EQ(loaded->header, state.header);
  ASSERT_EQ(loaded->reals.size(), state.reals.size());
  for (const auto& [key, values] : state.reals) {
    ASSERT_TRUE(loaded->reals.contains(key)) << key;
    EXPECT_TRUE(bit_identical(loaded->reals.at(key), values)) << key;
  }
  EXPECT_EQ(loaded->integers, state.integers);
  std::filesystem::remove_all(folder);
}

TEST(Hdf5CheckpointStore, SaveReplacesThePreviousCheckpoint) {
  const auto folder = fresh_folder("checkpoint_replace");
  Hdf5CheckpointStore store(folder);
  store.save(sample_state());
  solver::SolverState second;
  second.header = {{"step", 2}};
  second.reals["position"] = {1.0};
  store.save(second);
  const auto loaded = store.load();
  ASSERT_TRUE(loaded.has_value());
  EXPECT_EQ(loaded->header, second.header);
  EXPECT_EQ(loaded->reals.size(), 1u);
  EXPECT_TRUE(loaded->integers.empty());
  EXPECT_FALSE(std::filesystem::exists(folder / "checkpoint.h5.tmp"));
  std::filesystem::remove_all(folder);
}

TEST(Hdf5CheckpointStore, RejectsAnEmptyKeyAndKeepsTheOldCheckpoint) {
  const auto folder = fresh_folder("checkpoint_bad_key");
  Hdf5CheckpointStore store(folder);
  store.save(sample_state());
  solver::SolverState bad;
  bad.reals[""] = {1.0};
  EXPECT_THROW(store.save(bad), std::invalid_argument);
  EXPECT_FALSE(std::filesystem::exists(folder / "checkpoint.h5.tmp"));
  ASSERT_TRUE(store.load().has_value());
  EXPECT_EQ(store.load()->header, sample_state().header);
  std::filesystem::remove_all(folder);
}

TEST(Hdf5CheckpointStore, DetectsACorruptedArray) {
  const auto folder = fresh_folder("checkpoint_corrupt");
  Hdf5CheckpointStore store(folder);
  store.save(sample_state());
  haddr_t address = HADDR_UNDEF;
  hsize_t size = 0;
  {  // Locate the one chunk of /reals/position.
    Hdf5QuietErrors quiet;
    Hid file(H5Fopen(store.path().c_str(), H5F_ACC_RDONLY, H5P_DEFAULT), "open");
    Hid dataset(H5Dopen2(file.get(), "/reals/position", H5P_DEFAULT), "open position");
    hsize_t offset[1];
    unsigned filter_mask = 0;
    Hid space(H5Dget_space(dataset.get()), "space");
    check_status(
        H5Dget_chunk_info(dataset.get(), space.get(), 0, offset, &filter_mask, &address, &size),
        "chunk info");
  }
  ASSERT_GT(size, 16u);
  {
    std::fstream f(store.path(), std::ios::in | std::ios::out | std::ios::binary);
    f.seekg(static_cast<std::streamoff>(address + size / 2));
    char byte = 0;
    f.read(&byte, 1);
    byte = static_cast<char>(byte ^ 0x5a);
    f.seekp(static_cast<std::streamoff>(address + size / 2));
    f.write(&byte, 1);
  }
  EXPECT_THROW(store.load(), Hdf5Error);
  std::filesystem::remove_all(folder);
}

}  // namespace
}  // namespace saltus::storage
