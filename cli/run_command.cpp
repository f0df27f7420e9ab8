// `saltus run CONFIG.json --out DIR`: one job without a daemon (docs/api.md
// "Command line"). Validates the config with the daemon's checks (JSON Schema, then the
// solver's semantic rules), runs the scene, and writes DIR/summary.json durably (and the
// HDF5 result through storage/). The daemon runs every job as this command in a child
// process and reads --progress. Exit: 0 success, 1 failed run, 2 invalid config,
// 3 stopped by SIGTERM after a checkpoint (continue with --resume).
#include <atomic>
#include <chrono>
#include <csignal>
#include <filesystem>
#include <fstream>
#include <iostream>
#include <iterator>
#include <optional>

#include <nlohmann/json.hpp>
#include <spdlog/fmt/fmt.h>
#include <spdlog/spdlog.h>
#include <unistd.h>

#include "cli/commands.hpp"
#include "cli/progress_bar.hpp"
#include "server/json_document.hpp"
#include "solver/core/errors.hpp"
#include "solver/config/job_config.hpp"
#include "solver/dem/progress_eta.hpp"
#include "solver/scenes/scene_runner.hpp"
#include "solver/core/version.hpp"
#include "storage/atomic_file.hpp"
#include "storage/disk_space.hpp"
#include "storage/hdf5_bed_cache.hpp"
#include "storage/hdf5_checkpoint_store.hpp"
#include "storage/hdf5_handle.hpp"
#include "storage/hdf5_result_writer.hpp"

namespace saltus::cli {

namespace {

std::atomic<bool> g_stop{false};
extern "C" void on_terminate(int) {
  g_stop.store(true);
}

class ProgressReporter {
 public:
  ProgressReporter(std::string path, bool bar) : path_(std::move(path)), bar_(std::cerr, bar) {}

  void report(const solver::Progress& p, bool final = false) {
    const auto now = std::chrono::steady_clock::now();
    const double wall = std::chrono::duration<double>(now - start_).count();
    if (!final && std::chrono::duration<double>(now - last_).count() < 1.0) return;
    last_ = now;
    const double fraction = std::clamp(p.fraction, fraction_, 1.0);  // never goes backwards
    fraction_ = fraction;
    solver::Progress clamped = p;
    clamped.fraction = fraction;
    // The bed phase is counted apart: no estimate while it lasts (solver/dem/progress_eta.hpp).
    nlohmann::json eta = nullptr;
    if (const auto left = eta_.update(clamped, wall)) eta = *left;
    if (!path_.empty()) {
      nlohmann::json doc = {{"fraction", fraction}, {"simulated_time", p.simulated_time},
                            {"step", p.step},       {"wall_seconds", wall},
                            {"eta_seconds", eta},   {"phase", p.bed_phase ? "bed" : "run"}};
      try {
        storage::write_file_atomically(path_, doc.dump());
      } catch (const std::exception& e) {
        spdlog::warn("cannot write progress file: {}", e.what());
      }
    }
    bar_.draw(fraction, "",
              p.bed_phase ? std::string("building the bed")
                          : fmt::format("t={:.4g} s", p.simulated_time),
              eta.is_null() ? std::nullopt : std::optional<double>(eta.get<double>()));
    if (final) bar_.finish();
  }

 private:
  std::string path_;
  ProgressBar bar_;
  double fraction_ = 0.0;
  solver::ProgressEta eta_;
  std::chrono::steady_clock::time_point start_ = std::chrono::steady_clock::now();
  std::chrono::steady_clock::time_point last_{};
};

// Forwards to the HDF5 writer and makes sure the file gets begun (scenes without grains to
// describe never call begin) and finished with the whole summary document.
class ResultSink : public solver::OutputSink {
 public:
  ResultSink(storage::Hdf5ResultWriter& writer, const solver::JobConfig& config)
      : writer_(writer), config_(config) {}
  void begin(const solver::RunDescription& run) override {
    writer_.begin(run);
    begun_ = true;
  }
  void frame(std::int64_t step, double time, const solver::Particles& p,
             const std::vector<std::int32_t>& bonds) override {
    writer_.frame(step, time, p, bonds);
  }
  void observables(const solver::ObservableRow& row) override {
    ensure_begun();
    writer_.observables(row);
  }
  void splash(const std::vector<solver::SplashGrainRow>& g,
              const std::vector<solver::ReboundRow>& r) override {
    ensure_begun();
    writer_.splash(g, r);
  }
  void bond_breaks(const std::vector<solver::BondBreakRow>& b) override {
    ensure_begun();
    writer_.bond_breaks(b);
  }
  void flush() override {
    if (begun_) writer_.flush();
  }
  void finish(const nlohmann::json& summary) override {
    ensure_begun();
    writer_.finish(summary);
  }

 private:
  void ensure_begun() {
    if (begun_) return;
    solver::RunDescription d;
    d.config = solver::to_json(config_);
    d.box = {config_.bed.length, config_.bed.width, config_.bed.height};
    begin(d);
  }
  storage::Hdf5ResultWriter& writer_;
  const solver::JobConfig& config_;
  bool begun_ = false;
};

// run_job's status when a write failed: the caller leaves HDF5 without its shutdown.
constexpr int kWriteFailed = -1;

int invalid(const std::string& where, const std::vector<solver::FieldError>& errors) {
  std::cerr << "saltus run: invalid config " << where << ":\n";
  for (const auto& e : errors) std::cerr << "  " << e.path << ": " << e.message << "\n";
  return 2;
}

// A failed write (a full disk under --out) ends the run with status 1 and a message naming
// the cause; HDF5's exit handler is kept out of it (storage/hdf5_handle.hpp).
void failed_to_write(const std::exception& e) {
  std::cerr << "saltus run: cannot write the results: " << e.what() << "\n";
  if (storage::is_no_space_error(e))
    std::cerr << "saltus run: the disk under --out is full; what was flushed stays in "
                 "result.h5.partial\n";
}

int run_job(const RunOptions& options) {
  std::error_code ec;
  if (std::filesystem::is_directory(options.config_path, ec)) {
    std::cerr << "saltus run: " << options.config_path << " is a directory, not a config file\n";
    return 2;
  }
  std::ifstream in(options.config_path, std::ios::binary);
  if (!in) {
    std::cerr << "saltus run: cannot read " << options.config_path << "\n";
    return 2;
  }
  const std::string text((std::istreambuf_iterator<char>(in)), std::istreambuf_iterator<char>());
  if (in.bad()) {
    std::cerr << "saltus run: cannot read " << options.config_path << "\n";
    return 2;
  }
  nlohmann::json document;
  if (server::JsonDocumentError bad; !server::parse_json_document(text, document, bad)) {
    std::cerr << "saltus run: " << options.config_path
              << " is not a valid config: " << (bad.pointer.empty() ? "(document)" : bad.pointer)
              << ": " << bad.message << " (byte " << bad.byte << ")\n";
    return 2;
  }
  solver::JobConfigParse parsed = solver::parse_job_config(document);
  if (!parsed.problems.empty()) return invalid(options.config_path, parsed.problems);
  const solver::JobConfig config = std::move(*parsed.config);

  const std::filesystem::path out = options.out_dir;
  std::filesystem::create_directories(out);
  std::signal(SIGTERM, on_terminate);
  std::signal(SIGINT, on_terminate);

  ProgressReporter progress(options.progress_path, !options.quiet && ::isatty(STDERR_FILENO));
  storage::Hdf5CheckpointStore checkpoints(out);
  storage::Hdf5ResultWriterOptions writer_options;
  if (options.resume) {
    // Keep what result.h5.partial holds up to the checkpoint and append after it.
    if (auto state = checkpoints.load()) {
      writer_options.resume_after_step = state->header.value("step", std::int64_t{0});
      writer_options.resume_splash_realizations = state->header.value("splash_realizations", 0);
    }
  }
  storage::Hdf5ResultWriter writer(out, writer_options);
  ResultSink sink(writer, config);
  solver::RunContext context;
  context.sink = &sink;
  context.checkpoints = &checkpoints;
  context.stop_requested = &g_stop;
  context.resume = options.resume;
  // A config's numerics.threads wins; its 0 takes --threads (the daemon's share per worker).
  context.threads = config.numerics.threads > 0 ? config.numerics.threads : options.threads;
  context.on_progress = [&](const solver::Progress& p) { progress.report(p); };
  std::optional<storage::Hdf5BedCache> bed_cache;
  if (!options.bed_cache_dir.empty()) {
    bed_cache.emplace(options.bed_cache_dir, static_cast<std::uintmax_t>(options.bed_cache_max_mb)
                                                 << 20);
    context.bed_cache = &*bed_cache;
  }

  spdlog::info("saltus {} running scene {} into {}", solver::saltus_version(),
               solver::scene_name(config.scene), out.string());
  const auto start = std::chrono::steady_clock::now();
  nlohmann::json summary;
  try {
    summary = solver::run_scene(config, context);
  } catch (const solver::RunStopped& e) {
    spdlog::warn("{}", e.what());
    return 3;
  } catch (const solver::ConfigError& e) {
    return invalid(options.config_path, e.errors());
  } catch (const solver::SimulationError& e) {
    spdlog::error("{}", e.what());
    try {
      sink.flush();
    } catch (const std::exception& flush_error) {
      failed_to_write(flush_error);
      return kWriteFailed;
    }
    return 1;
  } catch (const std::exception& e) {  // HDF5, fsync, rename: the results could not be written
    failed_to_write(e);
    return kWriteFailed;
  }
  const double wall =
      std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
  progress.report(
      {1.0, summary.value("simulated_time", config.numerics.duration), summary.value("steps", 0LL)},
      true);

  nlohmann::json full = {
      {"job_id", out.filename().string().empty() ? out.parent_path().filename().string()
                                                 : out.filename().string()},
      {"scene", solver::scene_name(config.scene)},
      {"saltus_version", solver::saltus_version()},
      {"wall_seconds", wall}};
  full.update(summary);
  try {
    sink.finish(full);  // result.h5 (renamed from .partial), result.xmf and summary.json, durably
  } catch (const std::exception& e) {
    failed_to_write(e);
    return kWriteFailed;
  }
  spdlog::info("done in {:.3f} s: {}", wall, (out / "summary.json").string());
  return 0;
}

}  // namespace

int run_command(const RunOptions& options) {
  storage::hdf5_manual_shutdown();
  const int status = run_job(options);
  if (status != kWriteFailed) storage::hdf5_shutdown();
  return status == kWriteFailed ? 1 : status;
}

}  // namespace saltus::cli
