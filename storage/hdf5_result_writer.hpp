// Hdf5ResultWriter: the OutputSink that writes a run's result file in the H5MD 1.1 layout
// fixed by docs/api.md ("HDF5 result file"), crash-safely (docs/design.md, "The daemon"):
//
//   <folder>/result.h5.partial   while the run goes on (SWMR: readable live and after a crash)
//   <folder>/result.h5           after finish(): closed, fsynced, renamed, folder fsynced
//   <folder>/result.xmf          XDMF 2 sidecar for ParaView's legacy "XDMF Reader"
//   <folder>/summary.json        the summary document (optional, on by default)
//
// Layout (every time series is an H5MD element: step i8 [T], time f8 [T], value [T]...):
//   /h5md                      version {1,1}; author/name; creator/name "saltus", creator/version
//   /h5md/modules/units        version {1,0}, system "SI"; `unit` attributes (variable-length
//                              UTF-8 strings) on every dimensionful value and time
//   /parameters                attributes config_json (UTF-8 JSON), saltus_version, time_step
//   /particles/grains/box      dimension 3, boundary [periodic, periodic, none], edges f8 [3]
//   /particles/grains/{position,velocity,angular_velocity}  value f8 [T][N][3]; the three
//                              groups (and bonds_intact) share one step and one time dataset
//                              through hard links
//   /particles/grains/bonds_intact  value i4 [T][N], created by the first frame that has
//                              bond counts; earlier frames hold the fill value -1
//   /particles/grains/{diameter,mass} f8 [N], flags u1 [N] (solver::ParticleFlag bits at the
//                              start of the run; its attribute `description` names them)
//   /observables/<name>        one element per name of ObservableRow::values (value f8 [T]),
//                              each with its own step/time (names may appear mid-run);
//                              wind_profile value f8 [T][Nz] on the fixed /observables/wind_z
//   /splash                    realization i4, diameter, speed, angle_deg, time f8 [rows]
//   /splash/rebound            realization i4, rebounded u1, speed, angle_deg,
//                              vertical_restitution f8 [realizations]
//   /observables/bond_breaks   one row per broken bond: grains i4 [rows][2], position
//                              f8 [rows][3], time f8, mode u1 (1 tension, 2 shear),
//                              realization i4 (splash; docs/results.md "Broken bonds")
//   /summary                   attribute json (UTF-8), written by finish()
// All series are chunked, extendible, shuffle + deflate; per-grain chunks are one frame.
//
// Crash safety. The file uses libver "latest" and SWMR. Objects cannot be created while SWMR
// is on (HDF5 1.10), so SWMR starts at the first flush(), after begin() and the first rows
// have created the structure. A structure change later (an observable name seen for the
// first time, the first bond counts, the first splash rows) closes the file (consistent on
// disk), reopens it, creates the objects and restarts SWMR; for that short moment a crash
// may need `h5clear -s --increment`. The reopen skips HDF5's flock (H5Pset_file_locking),
// so a live SWMR reader holding the file does not make it fail (HDF5_USE_FILE_LOCKING=TRUE
// in the environment would override that); such a reader may see errors for that moment
// and should retry. After flush() returns, everything written so far
// survives SIGKILL: Hdf5ResultReader opens the .partial in SWMR-read mode. Within a frame the
// values are written before time and step, so a reader never sees a step without its frame.
//
// Resume: with Hdf5ResultWriterOptions::resume_after_step set, begin() recovers the
// .partial an interrupted attempt left (opened SWMR-read if it was killed, copied object by
// object into a fresh file, which also drops the crash marks), truncates every series to
// the checkpoint step and continues; the finished file then reads as one uninterrupted run.
//
// Without frames (output.snapshots false) box, diameter, mass are still written, no
// position/velocity groups exist, and result.xmf holds an empty Temporal collection.
//
// Not thread-safe: one thread drives one writer (the OutputSink call order).
#pragma once

#include <cstdint>
#include <filesystem>
#include <memory>
#include <optional>
#include <string>
#include <vector>

#include <nlohmann/json.hpp>

#include "solver/dem/output_sink.hpp"

namespace saltus::storage {

struct Hdf5ResultWriterOptions {
  std::string author = "saltus";   // /h5md/author/name
  int deflate_level = 4;           // 1..9; shuffle + deflate 4 gave 30:1 on bed frames
  bool write_summary_json = true;  // finish() also writes <folder>/summary.json durably
  // Resume (`saltus run --resume` from a checkpoint taken at this step): when a
  // result.h5.partial exists, begin() keeps what it holds up to and including this step
  // (frames, observables) and the splash rows of realizations below
  // resume_splash_realizations, drops the rest, and appends after it. Without a .partial,
  // begin() starts a fresh file.
  std::optional<std::int64_t> resume_after_step;
  int resume_splash_realizations = 0;
};

class Hdf5ResultWriter final : public solver::OutputSink {
 public:
  // `folder` is created if missing. Nothing is opened before begin().
  explicit Hdf5ResultWriter(std::filesystem::path folder, Hdf5ResultWriterOptions options = {});
  // Closes the file without finalizing it: the .partial stays, as after a crash.
  ~Hdf5ResultWriter() override;
  Hdf5ResultWriter(const Hdf5ResultWriter&) = delete;
  Hdf5ResultWriter& operator=(const Hdf5ResultWriter&) = delete;

  // All methods throw Hdf5Error (storage/hdf5_handle.hpp) on HDF5 failures,
  // std::invalid_argument on inconsistent input (wrong grain count, bad name),
  // std::logic_error when called out of order, std::system_error on fsync/rename failures.
  void begin(const solver::RunDescription& run) override;
  void frame(std::int64_t step, double time, const solver::Particles& particles,
             const std::vector<std::int32_t>& bonds_intact) override;
  void observables(const solver::ObservableRow& row) override;
  void splash(const std::vector<solver::SplashGrainRow>& grains,
              const std::vector<solver::ReboundRow>& rebounds) override;
  void bond_breaks(const std::vector<solver::BondBreakRow>& breaks) override;
  void flush() override;
  void finish(const nlohmann::json& summary) override;

  std::filesystem::path partial_path() const { return folder_ / "result.h5.partial"; }
  std::filesystem::path result_path() const { return folder_ / "result.h5"; }
  std::filesystem::path xdmf_path() const { return folder_ / "result.xmf"; }
  std::filesystem::path summary_path() const { return folder_ / "summary.json"; }
  std::size_t frames_written() const;

 private:
  struct State;
  std::filesystem::path folder_;
  Hdf5ResultWriterOptions options_;
  std::unique_ptr<State> state_;
};

}  // namespace saltus::storage
