// Hdf5ResultReader: reads what Hdf5ResultWriter wrote (layout in hdf5_result_writer.hpp),
// from a finalized result.h5 or from a result.h5.partial that a writer is still filling or
// that a crash left behind.
//
// Opening tries a plain read-only open first; when HDF5 refuses it because the file is
// marked open for writing (a live SWMR writer, or one killed by SIGKILL), it opens in
// SWMR-read mode, which needs no h5clear (HDF5 1.10 SWMR user guide). A .partial whose writer has
// not reached its first flush() cannot be opened (the writer holds the file lock) and
// throws Hdf5Error. In SWMR mode every read refreshes the dataset first and sizes a series
// by min(len(step), len(time), len(value)), so a half-appended sample is never returned.
// While the writer changes the file's structure (a new observable, finish()) it briefly
// leaves SWMR mode: opens and reads then may throw Hdf5Error; callers polling a live run
// should retry on the next poll.
//
// Not thread-safe (one reader per thread); HDF5 itself serializes calls process-wide, so
// keep reads out of latency-sensitive request paths or small.
#pragma once

#include <cstdint>
#include <filesystem>
#include <memory>
#include <optional>
#include <string>
#include <vector>

#include <nlohmann/json.hpp>

#include "solver/dem/output_sink.hpp"
#include "solver/core/vec3.hpp"

namespace saltus::storage {

struct ObservableSeries {
  std::vector<std::int64_t> step;
  std::vector<double> time;
  std::vector<double> value;  // row-major [samples][columns]
  std::size_t columns = 1;    // 1 for scalars, Nz for wind_profile
  std::size_t size() const { return step.size(); }
};

class Hdf5ResultReader {
 public:
  // Throws Hdf5Error when the file cannot be opened or is not a Saltus result.
  explicit Hdf5ResultReader(const std::filesystem::path& file);
  ~Hdf5ResultReader();
  Hdf5ResultReader(const Hdf5ResultReader&) = delete;
  Hdf5ResultReader& operator=(const Hdf5ResultReader&) = delete;

  // True when the file was opened in SWMR-read mode (a .partial still or last written).
  bool swmr() const { return swmr_; }
  // True when /summary has its json attribute, i.e. finish() ran.
  bool finalized() const;

  nlohmann::json config() const;  // /parameters config_json
  std::string saltus_version() const;
  std::optional<nlohmann::json> summary() const;  // nullopt before finish()

  std::vector<std::string> observable_names() const;           // sorted; wind_z (fixed) excluded
  ObservableSeries observable(const std::string& name) const;  // throws Hdf5Error if absent
  std::vector<double> wind_z() const;                          // empty when absent

  std::size_t particle_count() const;
  std::size_t frame_count() const;  // 0 without snapshots
  solver::Vec3 box_edges() const;
  std::vector<double> diameter() const;
  std::vector<double> mass() const;
  std::vector<std::int64_t> frame_steps() const;
  std::vector<double> frame_times() const;
  // One frame of a per-grain vector element ("position", "velocity", "angular_velocity").
  // Throws std::out_of_range for frame >= frame_count().
  std::vector<solver::Vec3> frame_vectors(const std::string& element, std::size_t frame) const;
  std::vector<solver::Vec3> positions(std::size_t frame) const {
    return frame_vectors("position", frame);
  }
  // Bond counts of one frame (-1 where a frame had none); empty when the run had no bonds.
  std::vector<std::int32_t> bonds_intact(std::size_t frame) const;

  std::vector<solver::SplashGrainRow> splash_grains() const;  // empty for other scenes
  std::vector<solver::ReboundRow> rebounds() const;
  // /observables/bond_breaks (docs/results.md "Broken bonds"); empty where absent.
  std::vector<solver::BondBreakRow> bond_breaks() const;

 private:
  struct Handles;
  std::unique_ptr<Handles> handles_;
  bool swmr_ = false;
};

}  // namespace saltus::storage
