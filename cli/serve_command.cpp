// `saltus serve`: runs the daemon until SIGTERM or SIGINT, then stops gracefully (running
// jobs checkpoint and continue at the next start). The signals are blocked in every
// thread and taken by sigwait() here, so no handler runs inside a library call.
#include <iostream>
#include <memory>
#include <stdexcept>
#include <sstream>

#include <nlohmann/json.hpp>
#include <signal.h>
#include <spdlog/pattern_formatter.h>
#include <spdlog/spdlog.h>

#include "cli/commands.hpp"
#include "server/daemon.hpp"

namespace saltus::cli {
namespace {

// %* in a pattern: the message as a JSON string, for JSON-lines logs.
class JsonMessageFlag : public spdlog::custom_flag_formatter {
 public:
  void format(const spdlog::details::log_msg& msg, const std::tm&,
              spdlog::memory_buf_t& dest) override {
    const std::string text =
        nlohmann::json(std::string(msg.payload.data(), msg.payload.size())).dump();
    dest.append(text.data(), text.data() + text.size());
  }
  std::unique_ptr<custom_flag_formatter> clone() const override {
    return std::make_unique<JsonMessageFlag>();
  }
};

void configure_logging(const ServeOptions& options) {
  if (options.log_format == "json") {
    auto formatter = std::make_unique<spdlog::pattern_formatter>(spdlog::pattern_time_type::utc);
    formatter->add_flag<JsonMessageFlag>('*').set_pattern(
        R"({"time":"%Y-%m-%dT%H:%M:%S.%eZ","level":"%l","message":%*})");
    spdlog::set_formatter(std::move(formatter));
  }
  spdlog::set_level(spdlog::level::from_str(options.log_level));
}

}  // namespace

int serve_command(const ServeOptions& options) {
  if (options.log_format != "text" && options.log_format != "json") {
    std::cerr << "saltus serve: --log-format must be text or json\n";
    return 2;
  }
  configure_logging(options);
  sigset_t signals;
  sigemptyset(&signals);
  sigaddset(&signals, SIGTERM);
  sigaddset(&signals, SIGINT);
  pthread_sigmask(SIG_BLOCK, &signals, nullptr);  // before any thread starts
  ::signal(SIGPIPE, SIG_IGN);

  server::DaemonOptions daemon_options;
  daemon_options.host = options.host;
  daemon_options.port = options.port;
  daemon_options.data_dir = options.data_dir;
  daemon_options.workers = options.workers;
  daemon_options.token_file = options.token_file;
  if (options.max_particles > 0) daemon_options.limits.max_particles = options.max_particles;
  if (options.max_particle_steps > 0)
    daemon_options.limits.max_particle_steps = options.max_particle_steps;
  if (options.max_queued_jobs > 0) daemon_options.limits.max_queued_jobs = options.max_queued_jobs;
  if (options.cancel_grace_seconds >= 0)
    daemon_options.cancel_grace =
        std::chrono::milliseconds(static_cast<long>(options.cancel_grace_seconds * 1000));

  if (options.stall_timeout_seconds < 0) {
    std::cerr << "saltus serve: --stall-timeout must be >= 0\n";
    return 2;
  }
  daemon_options.stall_timeout =
      std::chrono::milliseconds(static_cast<long long>(options.stall_timeout_seconds * 1000));

  daemon_options.min_free_bytes = static_cast<std::uint64_t>(options.min_free_mb) << 20;

  daemon_options.backend = options.backend;
  daemon_options.shared_dir = options.shared_dir;
  daemon_options.slurm.partition = options.slurm_partition;
  daemon_options.slurm.account = options.slurm_account;
  daemon_options.slurm.cpus_per_job = options.slurm_cpus_per_job;
  daemon_options.slurm.time_margin = options.slurm_time_margin;
  daemon_options.slurm.min_time_minutes = options.slurm_min_time_minutes;
  daemon_options.slurm.poll_interval =
      std::chrono::milliseconds(static_cast<long long>(options.slurm_poll_seconds * 1000));
  {
    std::istringstream words(options.slurm_extra_args);
    for (std::string word; words >> word;) {
      // Options only: the batch script is the daemon's.
      if (word.rfind("-", 0) != 0) {
        std::cerr << "saltus serve: --slurm-extra-args takes sbatch options (each starting "
                     "with -, joined as --opt=value), not \""
                  << word << "\"\n";
        return 2;
      }
      daemon_options.slurm.extra_args.push_back(word);
    }
  }
  if (options.backend != "slurm" &&
      (!options.slurm_partition.empty() || !options.slurm_account.empty() ||
       !options.slurm_extra_args.empty())) {
    std::cerr << "saltus serve: the --slurm-* options need --backend slurm\n";
    return 2;
  }

  std::unique_ptr<server::Daemon> made;
  try {
    made = std::make_unique<server::Daemon>(daemon_options);
  } catch (const std::invalid_argument& e) {  // a data folder this backend cannot take
    std::cerr << "saltus serve: " << e.what() << "\n";
    return 2;
  }
  server::Daemon& daemon = *made;
  const int port = daemon.start();
  std::cout << "saltus serve: listening on http://" << options.host << ":" << port << std::endl;
  int received = 0;
  sigwait(&signals, &received);
  spdlog::info("signal {}: stopping ({})", received,
               options.backend == "slurm" ? "Slurm jobs run on; the next start finds them again"
                                          : "running jobs checkpoint and resume at the next start");
  daemon.stop();
  return 0;
}

}  // namespace saltus::cli
