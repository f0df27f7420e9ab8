// LocalPoolBackend: the sweep Backend (server/backend.hpp) on this daemon's job store and
// its job runner (server/job_runner.hpp: the local worker pool, or Slurm with
// `--backend slurm`; name() says which). A child is an ordinary job (GET /v1/jobs/{id}
// shows it), queued the same way POST /v1/jobs queues one: its folder and config first, then
// the row the runner may take.
#pragma once

#include <filesystem>
#include <functional>

#include "server/backend.hpp"
#include "server/job_runner.hpp"
#include "server/worker_pool.hpp"
#include "storage/job_store.hpp"

namespace saltus::server {

class LocalPoolBackend final : public Backend {
 public:
  // on_change: called after a child was queued, cancelled or removed (wakes long polls).
  LocalPoolBackend(storage::JobStore& store, JobRunner& pool, std::filesystem::path jobs_dir,
                   std::function<void()> on_change);

  std::string name() const override { return pool_.name(); }
  bool submit(const ChildJob& child) override;
  std::optional<ChildStatus> poll(const std::string& id) const override;
  void cancel(const std::string& id) override;
  storage::RemoveResult remove(const std::string& id) override;
  std::optional<nlohmann::json> summary(const std::string& id) const override;
  std::filesystem::path result_file(const std::string& id) const override;
  // The daemon's start-up recovery (server/daemon.hpp; the Slurm runner's own, before it
  // starts) has already requeued, ended or found again the jobs a previous daemon left
  // running; nothing is left to do here.
  void reconcile() override {}

 private:
  storage::JobStore& store_;
  JobRunner& pool_;
  std::filesystem::path jobs_dir_;
  std::function<void()> on_change_;
};

}  // namespace saltus::server
