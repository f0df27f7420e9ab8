// The Slurm backend (server/slurm_runner.hpp; docs/deployment.md, "Running on a Slurm
// cluster") against the real single-node cluster of scripts/slurm_local.sh: the same sweep
// through the local pool and through Slurm, a daemon killed with SIGKILL while its Slurm
// jobs run, one that died between sbatch and recording the id, a job Slurm has forgotten,
// cancel, a job over its Slurm time limit, and a job Slurm holds PENDING (queued until Slurm
// runs it). CTest label `slurm`; CI starts the
// cluster first (.ci/run). Without a cluster every test is skipped, saying so.
#include <cstdlib>
#include <set>

#include "tests/server/test_support.hpp"
#include <fcntl.h>
#include <signal.h>
#include <sys/wait.h>

namespace saltus::testing {
namespace {

// True when Slurm answers: SLURM_CONF, or the test cluster's configuration
// (${SALTUS_SLURM_DIR:-/tmp/saltus-slurm}/slurm.conf), and `squeue` succeeding.
bool slurm_up() {
  if (!std::getenv("SLURM_CONF")) {
    const char* dir = std::getenv("SALTUS_SLURM_DIR");
    const fs::path conf = fs::path(dir && *dir ? dir : "/tmp/saltus-slurm") / "slurm.conf";
    if (!fs::exists(conf)) return false;
    ::setenv("SLURM_CONF", conf.c_str(), 1);
  }
  // A configured but stopped controller keeps squeue retrying for ~10 s.
  return std::system("timeout 5 squeue -h >/dev/null 2>&1") == 0;
}

#define SKIP_WITHOUT_SLURM()                                                               \
  if (!slurm_up())                                                                         \
  GTEST_SKIP() << "no Slurm cluster answers (start one: scripts/slurm_local.sh start, as " \
                  "root; CI does)"

// A stand-in for `saltus run` with the child-process contract of cli/run_command.cpp; the
// job's name picks the behaviour:
//   (default)  progress, result and summary at once, exit 0
//   medium     progress for 4 s, then finishes
//   endless    progress until SIGTERM, which writes a checkpoint and exits 3; with --resume
//              it finishes at once
inline const char* kSlurmFakeRun = R"sh(#!/bin/sh
cfg="$1"; out="$3"; prog="$5"; resume=no
for a in "$@"; do [ "$a" = "--resume" ] && resume=yes; done
name=$(sed -n 's/.*"name": *"\([a-z]*\)".*/\1/p' "$cfg" | head -n 1)
progress() { printf '{"fraction":%s,"simulated_time":0.001,"step":%s,"wall_seconds":1,"eta_seconds":5}' "$1" "$2" > "$prog.tmp" && mv "$prog.tmp" "$prog"; }
finish() {
  progress 1.0 100
  head -c 1000 /dev/urandom > "$out/result.h5.partial" && mv "$out/result.h5.partial" "$out/result.h5"
  echo '{"scene":"collision","restitution":0.9}' > "$out/summary.json"
  echo "fake run done (resume=$resume, OMP_NUM_THREADS=$OMP_NUM_THREADS)" >&2
  exit 0
}
echo "fake run: name=$name resume=$resume in $SLURM_JOB_ID" >&2
[ "$resume" = yes ] && finish
case "$name" in
  medium) i=0; while [ $i -lt 40 ]; do i=$((i+1)); progress "0.0$i" $i; sleep 0.1; done; finish ;;
  endless)
    trap 'echo checkpoint > "$out/checkpoint.h5"; echo "stopped by SIGTERM after a checkpoint" >&2; exit 3' TERM
    i=0; while :; do i=$((i+1)); progress 0.01 $i; sleep 0.1 & wait $!; done ;;
  *) finish ;;
esac
)sh";

fs::path install_slurm_fake_run(const fs::path& dir) {
  const fs::path script = dir / "slurm_fake_run.sh";
  write_text(script, kSlurmFakeRun);
  fs::permissions(script, fs::perms::owner_all | fs::perms::group_read | fs::perms::others_read);
  return script;
}

void slurm_backend(server::DaemonOptions& o) {
  o.backend = "slurm";
  o.slurm.min_time_minutes = 1;
  o.slurm.poll_interval = std::chrono::milliseconds(300);
}

json wait_sweep(TestServer& s, const std::string& id, std::chrono::seconds timeout) {
  const auto deadline = std::chrono::steady_clock::now() + timeout;
  json sw;
  for (;;) {
    auto res = s.client->Get(("/v1/sweeps/" + id + "?wait=2").c_str());
    if (res && res->status == 200) sw = json::parse(res->body);
    const std::string state = sw.value("state", "");
    if (state == "succeeded" || state == "failed" || state == "cancelled" ||
        std::chrono::steady_clock::now() > deadline)
      return sw;
  }
}

// Each child's summary, in point order, without what differs from run to run (its job id
// and the wall clock).
std::vector<json> sweep_summaries(TestServer& s, const json& sweep) {
  std::vector<json> out;
  for (const json& c : sweep["children"]) {
    auto res = s.client->Get(("/v1/jobs/" + c["id"].get<std::string>() + "/summary").c_str());
    EXPECT_TRUE(res && res->status == 200) << (res ? res->body : "no answer");
    if (!res || res->status != 200) continue;
    json summary = json::parse(res->body);
    for (const char* key : {"job_id", "wall_seconds", "particle_steps_per_second"})
      summary.erase(key);
    out.push_back(summary);
  }
  return out;
}

// The output of a shell command.
std::string output_of(const std::string& command) {
  std::string out;
  FILE* pipe = ::popen(command.c_str(), "r");
  if (!pipe) return out;
  char buf[4096];
  for (std::size_t n; (n = std::fread(buf, 1, sizeof buf, pipe)) > 0;) out.append(buf, n);
  ::pclose(pipe);
  return out;
}

// The first line of text, without its line end.
std::string trimmed_line(const std::string& text) {
  std::string line = text.substr(0, text.find('\n'));
  while (!line.empty() && std::isspace(static_cast<unsigned char>(line.back()))) line.pop_back();
  return line;
}

// The ids of the Slurm jobs named saltus-<job id> that squeue lists (pending or running).
std::vector<std::string> slurm_jobs_named(const std::string& job_id) {
  std::istringstream lines(output_of("squeue -h -n saltus-" + job_id + " -o %i"));
  std::vector<std::string> ids;
  for (std::string line; std::getline(lines, line);)
    if (!line.empty()) ids.push_back(line);
  return ids;
}

int count_lines_with(const fs::path& file, const std::string& needle) {
  std::istringstream lines(read_text(file));
  int n = 0;
  for (std::string line; std::getline(lines, line);) n += line.find(needle) != std::string::npos;
  return n;
}

TEST(SlurmBackend, TheSameSweepThroughLocalAndSlurmGivesBitIdenticalSummaries) {
  SKIP_WITHOUT_SLURM();
  const nlohmann::ordered_json body = {
      {"base", {{"scene", "collision"}}},
      {"axes", {{"material.restitution", {0.5, 0.9}}, {"collision.speed", {0.5, 1.0}}}}};
  std::vector<json> local, slurm;
  {
    TestServer s([](server::DaemonOptions& o) { o.worker_command = {SALTUS_BINARY, "run"}; });
    auto res = s.client->Post("/v1/sweeps", body.dump(), "application/json");
    ASSERT_TRUE(res && res->status == 202) << (res ? res->body : "no answer");
    const json done = wait_sweep(s, json::parse(res->body)["id"], std::chrono::seconds(60));
    ASSERT_EQ(done.value("state", ""), "succeeded") << done.dump();
    EXPECT_EQ(done.value("backend", ""), "local");
    local = sweep_summaries(s, done);
  }
  {
    TestServer s([](server::DaemonOptions& o) {
      o.worker_command = {SALTUS_BINARY, "run"};
      slurm_backend(o);
    });
    auto res = s.client->Post("/v1/sweeps", body.dump(), "application/json");
    ASSERT_TRUE(res && res->status == 202) << (res ? res->body : "no answer");
    const json done = wait_sweep(s, json::parse(res->body)["id"], std::chrono::seconds(120));
    ASSERT_EQ(done.value("state", ""), "succeeded") << done.dump();
    EXPECT_EQ(done.value("backend", ""), "slurm");
    slurm = sweep_summaries(s, done);
    // Each child ran as one Slurm job, its log appended to the job's own log, and has the
    // started_at of a job that ran, even one that started and ended between two polls.
    for (const json& c : done["children"]) {
      const json child = s.job(c["id"]);
      ASSERT_TRUE(child["started_at"].is_string()) << child.dump();
      EXPECT_GE(child["started_at"].get<std::string>(), child.value("created_at", ""));
      EXPECT_LE(child["started_at"].get<std::string>(), child.value("finished_at", ""));
      const fs::path log = s.job_dir(c["id"]) / "job.log";
      EXPECT_EQ(count_lines_with(log, "sbatch, time limit 1 min"), 1) << read_text(log);
      EXPECT_EQ(count_lines_with(log, "ended COMPLETED, run exit status 0"), 1) << read_text(log);
    }
  }
  ASSERT_EQ(local.size(), 4u);
  ASSERT_EQ(slurm.size(), 4u);
  for (std::size_t i = 0; i < local.size(); ++i)
    EXPECT_EQ(local[i], slurm[i]) << "point " << i;  // every double compared exactly
}

// `saltus serve --backend slurm` as a real process, for SIGKILL.
class SlurmServe {
 public:
  // extra: more `saltus serve` arguments, e.g. {"--slurm-extra-args", "--hold"}.
  SlurmServe(const fs::path& data, const fs::path& fake_run, const fs::path& log,
             const std::vector<std::string>& extra = {}) {
    std::vector<std::string> args = {SALTUS_BINARY,      "serve", "--port",       "0",
                                     "--data",           data,    "--backend",    "slurm",
                                     "--slurm-min-time", "1",     "--slurm-poll", "0.3"};
    args.insert(args.end(), extra.begin(), extra.end());
    std::vector<char*> argv;
    for (auto& a : args) argv.push_back(a.data());
    argv.push_back(nullptr);
    pid_ = ::fork();
    if (pid_ == 0) {
      const int fd = ::open(log.c_str(), O_WRONLY | O_CREAT | O_APPEND, 0644);
      ::dup2(fd, 1);
      ::dup2(fd, 2);
      ::setenv("SALTUS_WORKER_COMMAND", ("/bin/sh " + fake_run.string()).c_str(), 1);
      ::execv(SALTUS_BINARY, argv.data());
      ::_exit(127);
    }
    const std::string marker = "listening on http://127.0.0.1:";
    const bool up = eventually(
        [&] {
          const std::string text = read_text(log);
          const auto at = text.rfind(marker);
          if (at == std::string::npos || text.find('\n', at) == std::string::npos) return false;
          port_ = std::stoi(text.substr(at + marker.size()));
          return true;
        },
        std::chrono::seconds(20));
    EXPECT_TRUE(up) << read_text(log);
    client_ = std::make_unique<httplib::Client>("127.0.0.1", port_);
    client_->set_read_timeout(10);
  }
  ~SlurmServe() {
    if (pid_ > 0) {
      ::kill(pid_, SIGKILL);
      ::waitpid(pid_, nullptr, 0);
    }
  }
  int stop(int sig) {
    ::kill(pid_, sig);
    int status = 0;
    const bool ended = eventually([&] { return ::waitpid(pid_, &status, WNOHANG) == pid_; },
                                  std::chrono::seconds(20));
    EXPECT_TRUE(ended);
    if (!ended) return -1000;
    pid_ = 0;
    return WIFEXITED(status) ? WEXITSTATUS(status) : -WTERMSIG(status);
  }
  json get(const std::string& path) {
    auto res = client_->Get(path.c_str());
    return res && res->status == 200 ? json::parse(res->body) : json::object();
  }
  // The status of a POST; its answer in *answer.
  int post(const std::string& path, const json& body = json::object(), json* answer = nullptr) {
    auto res = client_->Post(path.c_str(), body.dump(), "application/json");
    if (res && answer) *answer = json::parse(res->body, nullptr, false);
    return res ? res->status : 0;
  }
  std::string submit(const json& config) {
    auto res = client_->Post("/v1/jobs", config.dump(), "application/json");
    EXPECT_TRUE(res && res->status == 202) << (res ? res->body : "no answer");
    return res && res->status == 202 ? json::parse(res->body).value("id", "") : "";
  }

 private:
  pid_t pid_ = -1;
  int port_ = 0;
  std::unique_ptr<httplib::Client> client_;
};

TEST(SlurmBackend, DaemonKilledWithSigkillFindsItsRunningAndPendingSlurmJobsAgain) {
  SKIP_WITHOUT_SLURM();
  TempDir dir;
  const fs::path data = dir.path() / "data";
  const fs::path fake = install_slurm_fake_run(dir.path());
  std::vector<std::string> ids;
  {
    SlurmServe first(data, fake, dir.path() / "serve1.log");
    // Two CPUs on the test node: two run, the third waits in Slurm's queue.
    for (int i = 0; i < 3; ++i)
      ids.push_back(first.submit({{"scene", "collision"}, {"name", "medium"}}));
    ASSERT_TRUE(eventually(
        [&] {
          int running = 0;
          for (const auto& id : ids) running += first.get("/v1/jobs/" + id).value("step", 0) > 0;
          return running >= 2;
        },
        std::chrono::seconds(30)))
        << read_text(dir.path() / "serve1.log");
    EXPECT_EQ(first.stop(SIGKILL), -SIGKILL);
  }
  SlurmServe second(data, fake, dir.path() / "serve2.log");
  for (const auto& id : ids) {
    json j;
    eventually(
        [&] {
          j = second.get("/v1/jobs/" + id);
          return j.value("state", "") == "succeeded" || j.value("state", "") == "failed";
        },
        std::chrono::seconds(60));
    EXPECT_EQ(j.value("state", ""), "succeeded")
        << j.dump() << read_text(data / "jobs" / id / "job.log");
    // Found again, not submitted again: one attempt, one sbatch, one run.
    EXPECT_EQ(j.value("attempt", 0), 1);
    const fs::path log = data / "jobs" / id / "job.log";
    EXPECT_EQ(count_lines_with(log, "sbatch, time limit"), 1) << read_text(log);
    EXPECT_EQ(count_lines_with(log, "fake run: name=medium"), 1) << read_text(log);
    // --slurm-cpus-per-job (default 1) reaches the run as OMP_NUM_THREADS.
    EXPECT_EQ(count_lines_with(log, "OMP_NUM_THREADS=1)"), 1) << read_text(log);
  }
  EXPECT_EQ(second.get("/v1/jobs")["jobs"].size(), 3u);
  EXPECT_EQ(second.stop(SIGTERM), 0);
}

TEST(SlurmBackend, AJobSubmittedJustBeforeTheDaemonDiedIsFoundByItsNameNotSubmittedTwice) {
  SKIP_WITHOUT_SLURM();
  TempDir dir;
  const fs::path data = dir.path() / "data";
  const fs::path fake = install_slurm_fake_run(dir.path());
  const std::string id = "j_00000000000000ab";
  const fs::path folder = data / "jobs" / id;
  fs::create_directories(folder);
  write_text(folder / "config.json", R"({"scene": "collision", "name": "medium"})");
  {
    // The store as a daemon leaves it that died after sbatch and before recording the id:
    // the job handed to Slurm and still queued, its attempt counted, no Slurm job id.
    storage::JobStore store(data / "jobs.sqlite");
    storage::JobRecord job;
    job.id = id;
    job.name = std::string("medium");
    job.scene = std::string("collision");
    job.created_at = storage::JobStore::now();
    job.config_json = std::string(R"({"scene":"collision","name":"medium"})");
    store.create(job);
    ASSERT_TRUE(store.claim_for_submission());
  }
  const std::string script = "/bin/sh " + fake.string() + " " + (folder / "config.json").string() +
                             " --out " + folder.string() + " --progress " +
                             (folder / "progress.json").string() + "; echo $? > " +
                             (folder / "exit_status").string();
  // Held, so that the daemon finds it PENDING.
  const std::string slurm_id =
      trimmed_line(output_of("sbatch --parsable --hold --job-name=saltus-" + id +
                             " --output=" + (folder / "job.log").string() +
                             " --open-mode=append --time=1 --wrap '" + script + "'"));
  ASSERT_FALSE(slurm_id.empty());
  server::DaemonOptions o;
  o.port = 0;
  o.data_dir = data;
  o.worker_command = {"/bin/sh", fake.string()};
  slurm_backend(o);
  server::Daemon daemon(o);
  httplib::Client client("127.0.0.1", daemon.start());
  json j;
  ASSERT_TRUE(eventually(
      [&] { return count_lines_with(folder / "job.log", "Slurm job " + slurm_id + ": PENDING"); },
      std::chrono::seconds(20)))
      << read_text(folder / "job.log");
  if (auto res = client.Get(("/v1/jobs/" + id).c_str()); res && res->status == 200)
    j = json::parse(res->body);
  EXPECT_EQ(j.value("state", ""), "queued") << j.dump();
  EXPECT_TRUE(j["started_at"].is_null()) << j.dump();
  EXPECT_EQ(slurm_jobs_named(id).size(), 1u);
  ASSERT_EQ(std::system(("scontrol release " + slurm_id).c_str()), 0);
  eventually(
      [&] {
        auto res = client.Get(("/v1/jobs/" + id).c_str());
        if (res && res->status == 200) j = json::parse(res->body);
        return j.value("state", "") == "succeeded" || j.value("state", "") == "failed";
      },
      std::chrono::seconds(60));
  EXPECT_EQ(j.value("state", ""), "succeeded") << j.dump() << read_text(folder / "job.log");
  EXPECT_EQ(j.value("attempt", 0), 1);
  const fs::path log = folder / "job.log";
  EXPECT_EQ(count_lines_with(log, "by its name saltus-" + id), 1) << read_text(log);
  EXPECT_EQ(count_lines_with(log, "sbatch, time limit"), 0) << read_text(log);
  EXPECT_EQ(count_lines_with(log, "fake run: name=medium"), 1) << read_text(log);
  daemon.stop();
}

TEST(SlurmBackend, AJobSlurmHoldsPendingIsQueuedUntilSlurmRunsItEvenAcrossASigkill) {
  SKIP_WITHOUT_SLURM();
  TempDir dir;
  const fs::path data = dir.path() / "data";
  const fs::path fake = install_slurm_fake_run(dir.path());
  const auto job_log = [&](const std::string& id) { return data / "jobs" / id / "job.log"; };
  std::string held, slurm_id;
  {
    // Every job submitted with `sbatch --hold`: Slurm keeps it PENDING (JobHeldUser).
    SlurmServe first(data, fake, dir.path() / "serve1.log", {"--slurm-extra-args", "--hold"});
    held = first.submit({{"scene", "collision"}, {"name", "medium"}});
    const std::string dropped = first.submit({{"scene", "collision"}, {"name", "medium"}});
    for (const auto& id : {held, dropped})
      ASSERT_TRUE(
          eventually([&] { return count_lines_with(job_log(id), ": PENDING (JobHeldUser)") == 1; },
                     std::chrono::seconds(20)))
          << read_text(job_log(id)) << read_text(dir.path() / "serve1.log");
    const auto ids = slurm_jobs_named(held);
    ASSERT_EQ(ids.size(), 1u);
    slurm_id = ids[0];
    EXPECT_EQ(count_lines_with(job_log(held), "Slurm job " + slurm_id + ": PENDING"), 1);
    json j = first.get("/v1/jobs/" + held);
    EXPECT_EQ(j.value("state", ""), "queued") << j.dump();
    EXPECT_TRUE(j["started_at"].is_null()) << j.dump();
    EXPECT_TRUE(j["eta_seconds"].is_null()) << j.dump();
    EXPECT_EQ(j.value("progress", -1.0), 0.0) << j.dump();
    EXPECT_EQ(first.get("/v1/jobs?state=queued")["jobs"].size(), 2u);
    EXPECT_EQ(first.get("/v1/jobs?state=running")["jobs"].size(), 0u);

    // A sweep whose children Slurm holds counts them queued, and its cancel takes them out.
    json sweep;
    ASSERT_EQ(first.post(
                  "/v1/sweeps",
                  {{"base", {{"scene", "collision"}}}, {"axes", {{"collision.speed", {0.5, 1.0}}}}},
                  &sweep),
              202)
        << sweep.dump();
    const std::string sweep_path = "/v1/sweeps/" + sweep.value("id", "");
    ASSERT_TRUE(eventually(
        [&] {
          sweep = first.get(sweep_path);
          int pending = 0;
          for (const json& c : sweep.value("children", json::array()))
            pending += count_lines_with(job_log(c.value("id", "")), ": PENDING (JobHeldUser)");
          return pending == 2;
        },
        std::chrono::seconds(20)))
        << sweep.dump();
    sweep = first.get(sweep_path);
    EXPECT_EQ(sweep.value("state", ""), "queued") << sweep.dump();
    EXPECT_EQ(sweep["counts"].value("queued", -1), 2) << sweep.dump();
    EXPECT_EQ(sweep["counts"].value("running", -1), 0) << sweep.dump();
    EXPECT_TRUE(sweep["eta_seconds"].is_null()) << sweep.dump();
    EXPECT_EQ(first.post(sweep_path + "/cancel"), 202);
    ASSERT_TRUE(eventually([&] { return first.get(sweep_path).value("state", "") == "cancelled"; },
                           std::chrono::seconds(20)))
        << first.get(sweep_path).dump();
    for (const json& c : first.get(sweep_path)["children"])
      EXPECT_TRUE(slurm_jobs_named(c.value("id", "")).empty()) << c.dump();

    // Cancel while PENDING: scancel, no grace; Slurm no longer lists it.
    EXPECT_EQ(first.post("/v1/jobs/" + dropped + "/cancel"), 202);
    ASSERT_TRUE(eventually(
        [&] { return first.get("/v1/jobs/" + dropped).value("state", "") == "cancelled"; },
        std::chrono::seconds(20)))
        << read_text(job_log(dropped));
    j = first.get("/v1/jobs/" + dropped);
    EXPECT_EQ(j["error"].value("code", ""), "cancelled") << j.dump();
    EXPECT_TRUE(j["started_at"].is_null()) << j.dump();
    EXPECT_TRUE(slurm_jobs_named(dropped).empty());
    EXPECT_EQ(count_lines_with(job_log(dropped), "cancel: scancel "), 1)
        << read_text(job_log(dropped));
    EXPECT_EQ(first.stop(SIGKILL), -SIGKILL);
  }
  {
    // What the killed daemon left: queued, handed to Slurm under the id squeue shows.
    storage::JobStore store(data / "jobs.sqlite");
    const auto job = store.get(held);
    ASSERT_TRUE(job);
    EXPECT_EQ(job->state, storage::JobState::kQueued);
    EXPECT_TRUE(job->submitted);
    EXPECT_EQ(job->started_at, "");
    EXPECT_EQ(store.slurm_job_id(held), slurm_id);
  }
  // The next daemon (without --hold) finds the Slurm job again by its id and submits nothing.
  SlurmServe second(data, fake, dir.path() / "serve2.log");
  ASSERT_TRUE(eventually(
      [&] { return count_lines_with(job_log(held), "Slurm job " + slurm_id + ": PENDING") == 2; },
      std::chrono::seconds(20)))
      << read_text(job_log(held)) << read_text(dir.path() / "serve2.log");
  EXPECT_EQ(second.get("/v1/jobs/" + held).value("state", ""), "queued");
  EXPECT_EQ(slurm_jobs_named(held), std::vector<std::string>{slurm_id});
  EXPECT_EQ(count_lines_with(job_log(held), "sbatch, time limit"), 1) << read_text(job_log(held));

  // Released, it runs (started_at the moment the daemon saw it running), then succeeds.
  const std::string released_at = storage::JobStore::now();
  ASSERT_EQ(std::system(("scontrol release " + slurm_id).c_str()), 0);
  json running;
  ASSERT_TRUE(eventually(
      [&] {
        running = second.get("/v1/jobs/" + held);
        return running.value("state", "") == "running";
      },
      std::chrono::seconds(20)))
      << running.dump() << read_text(job_log(held));
  ASSERT_TRUE(running["started_at"].is_string()) << running.dump();
  EXPECT_GE(running["started_at"].get<std::string>(), released_at);
  EXPECT_GT(running["started_at"].get<std::string>(), running.value("created_at", ""));
  json done;
  eventually(
      [&] {
        done = second.get("/v1/jobs/" + held);
        return done.value("state", "") == "succeeded" || done.value("state", "") == "failed";
      },
      std::chrono::seconds(30));
  EXPECT_EQ(done.value("state", ""), "succeeded") << done.dump() << read_text(job_log(held));
  EXPECT_EQ(done.value("started_at", ""), running["started_at"].get<std::string>());
  EXPECT_EQ(done.value("attempt", 0), 1);
  EXPECT_EQ(count_lines_with(job_log(held), "sbatch, time limit"), 1);
  EXPECT_EQ(count_lines_with(job_log(held), "fake run: name=medium"), 1);
  EXPECT_EQ(second.stop(SIGTERM), 0);
}

TEST(SlurmBackend, AJobSlurmHasForgottenIsSettledFromItsFolder) {
  SKIP_WITHOUT_SLURM();
  TempDir dir;
  const fs::path data = dir.path() / "data";
  const fs::path fake = install_slurm_fake_run(dir.path());
  std::string id;
  {
    SlurmServe first(data, fake, dir.path() / "serve1.log");
    id = first.submit({{"scene", "collision"}, {"name", "medium"}});
    ASSERT_TRUE(eventually([&] { return first.get("/v1/jobs/" + id).value("step", 0) > 0; },
                           std::chrono::seconds(30)));
    EXPECT_EQ(first.stop(SIGKILL), -SIGKILL);
  }
  // The run ends while no daemon watches, and slurmctld drops the record after MinJobAge
  // (scripts/slurm_local.sh: 10 s; purged on its next sweep).
  ASSERT_TRUE(eventually([&] { return fs::exists(data / "jobs" / id / "exit_status"); },
                         std::chrono::seconds(30)));
  ASSERT_TRUE(eventually(
      [&] { return std::system(("squeue -h -t all -o %j | grep -q saltus-" + id).c_str()) != 0; },
      std::chrono::seconds(150)))
      << "Slurm still knows the job";
  SlurmServe second(data, fake, dir.path() / "serve2.log");
  json j;
  eventually(
      [&] {
        j = second.get("/v1/jobs/" + id);
        return j.value("state", "") == "succeeded" || j.value("state", "") == "failed";
      },
      std::chrono::seconds(20));
  EXPECT_EQ(j.value("state", ""), "succeeded") << j.dump();
  EXPECT_EQ(j.value("attempt", 0), 1);
  EXPECT_EQ(count_lines_with(data / "jobs" / id / "job.log", "is no longer known to Slurm"), 1)
      << read_text(data / "jobs" / id / "job.log");
  EXPECT_EQ(second.stop(SIGTERM), 0);
}

TEST(SlurmBackend, CancelSendsSigtermThroughScancelAndKeepsTheCheckpoint) {
  SKIP_WITHOUT_SLURM();
  TempDir scripts;
  const fs::path fake = install_slurm_fake_run(scripts.path());
  TestServer s([&](server::DaemonOptions& o) {
    slurm_backend(o);
    o.worker_command = {"/bin/sh", fake.string()};
  });
  const std::string running = s.submit_ok({{"scene", "collision"}, {"name", "endless"}});
  const std::string also = s.submit_ok({{"scene", "collision"}, {"name", "endless"}});
  const std::string pending = s.submit_ok({{"scene", "collision"}, {"name", "endless"}});
  ASSERT_TRUE(
      eventually([&] { return s.job(running).value("step", 0) > 0; }, std::chrono::seconds(30)));
  // The third waits for a CPU in Slurm's queue: cancelled outright.
  auto res = s.client->Post(("/v1/jobs/" + pending + "/cancel").c_str(), "", "application/json");
  ASSERT_TRUE(res);
  EXPECT_EQ(s.wait_for_state(pending, "cancelled", std::chrono::seconds(30)).value("state", ""),
            "cancelled");
  res = s.client->Post(("/v1/jobs/" + running + "/cancel").c_str(), "", "application/json");
  ASSERT_TRUE(res);
  EXPECT_LT(res->status, 300) << res->body;
  const json j = s.wait_for_state(running, "cancelled", std::chrono::seconds(30));
  EXPECT_EQ(j.value("state", ""), "cancelled") << j.dump();
  const fs::path log = s.job_dir(running) / "job.log";
  EXPECT_EQ(count_lines_with(log, "cancel: scancel --signal=TERM --full"), 1) << read_text(log);
  EXPECT_EQ(count_lines_with(log, "stopped by SIGTERM after a checkpoint"), 1) << read_text(log);
  EXPECT_TRUE(fs::exists(s.job_dir(running) / "checkpoint.h5"));
  s.client->Post(("/v1/jobs/" + also + "/cancel").c_str(), "", "application/json");
  EXPECT_EQ(s.wait_for_state(also, "cancelled", std::chrono::seconds(30)).value("state", ""),
            "cancelled");
}

TEST(SlurmBackend, AJobOverItsSlurmTimeLimitFailsWithSlurmsReasonAndKeepsItsCheckpoint) {
  SKIP_WITHOUT_SLURM();
  TempDir scripts;
  const fs::path fake = install_slurm_fake_run(scripts.path());
  TestServer s([&](server::DaemonOptions& o) {
    slurm_backend(o);
    o.worker_command = {"/bin/sh", fake.string()};
  });
  // A collision job is estimated at far under a minute: its time limit is the 1 min floor.
  const std::string id = s.submit_ok({{"scene", "collision"}, {"name", "endless"}});
  const json j = s.wait_for_state(id, "failed", std::chrono::seconds(150));
  ASSERT_EQ(j.value("state", ""), "failed") << j.dump();
  EXPECT_EQ(j["error"].value("code", ""), "slurm_timeout") << j.dump();
  const std::string message = j["error"].value("message", "");
  EXPECT_NE(message.find("TIMEOUT"), std::string::npos) << message;
  EXPECT_NE(message.find("checkpoint is kept"), std::string::npos) << message;
  EXPECT_TRUE(fs::exists(s.job_dir(id) / "checkpoint.h5"));
}

}  // namespace
}  // namespace saltus::testing
