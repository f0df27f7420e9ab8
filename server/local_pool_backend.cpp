#include "server/local_pool_backend.hpp"

#include <fstream>

#include <spdlog/spdlog.h>

#include "storage/atomic_file.hpp"

namespace saltus::server {

namespace fs = std::filesystem;
using storage::JobState;

LocalPoolBackend::LocalPoolBackend(storage::JobStore& store, JobRunner& pool,
                                   std::filesystem::path jobs_dir, std::function<void()> on_change)
    : store_(store), pool_(pool), jobs_dir_(std::move(jobs_dir)), on_change_(std::move(on_change)) {}

bool LocalPoolBackend::submit(const ChildJob& child) {
  if (store_.get(child.id)) return false;
  storage::JobRecord job;
  job.id = child.id;
  job.name = child.config.value("name", "");
  job.scene = child.config.value("scene", "");
  job.created_at = storage::JobStore::now();
  job.config_json = child.config.dump();
  job.particles = child.particles;
  job.particle_steps = child.particle_steps;
  job.owner = child.owner;
  // The folder and its config exist before the row that lets a worker take the job.
  const JobPaths paths = job_paths(jobs_dir_, job.id);
  fs::create_directories(paths.dir);
  storage::write_file_atomically(paths.config, child.config.dump(2) + "\n");
  store_.create(job);
  pool_.wake();
  if (on_change_) on_change_();
  return true;
}

std::optional<ChildStatus> LocalPoolBackend::poll(const std::string& id) const {
  const auto job = store_.get(id);
  if (!job) return std::nullopt;
  ChildStatus s;
  s.state = job->state;
  s.progress = storage::is_terminal(job->state) ? 1.0 : job->progress;
  s.eta_seconds = job->eta_seconds;
  s.started_at = job->started_at;
  s.finished_at = job->finished_at;
  s.error_code = job->error_code;
  return s;
}

void LocalPoolBackend::cancel(const std::string& id) {
  const auto after = store_.request_cancel(id);
  if (after && after->state == JobState::kCancelling) pool_.cancel(id);
  if (on_change_) on_change_();
}

storage::RemoveResult LocalPoolBackend::remove(const std::string& id) {
  const auto result = store_.remove(id);
  if (result == storage::RemoveResult::kRemoved) {
    std::error_code ec;
    fs::remove_all(job_paths(jobs_dir_, id).dir, ec);
    if (ec) spdlog::warn("job {}: deleted, but its folder stays: {}", id, ec.message());
    if (on_change_) on_change_();
  }
  return result;
}

std::optional<nlohmann::json> LocalPoolBackend::summary(const std::string& id) const {
  const auto job = store_.get(id);
  if (!job || job->state != JobState::kSucceeded) return std::nullopt;
  std::ifstream in(job_paths(jobs_dir_, id).summary);
  if (!in) return std::nullopt;
  try {
    nlohmann::json summary = nlohmann::json::parse(in);
    if (!summary.is_object()) return std::nullopt;
    return summary;
  } catch (const nlohmann::json::parse_error&) {
    return std::nullopt;
  }
}

fs::path LocalPoolBackend::result_file(const std::string& id) const {
  const fs::path file = job_paths(jobs_dir_, id).result;
  std::error_code ec;
  return fs::exists(file, ec) ? file : fs::path();
}

}  // namespace saltus::server
