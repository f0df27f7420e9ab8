// `saltus run --bed-cache DIR` end to end: the second job on the same bed restores it from
// the cache (bed_from_cache), prepares it much faster, and reports the same summary.
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <sstream>
#include <string>

#include <gtest/gtest.h>
#include <nlohmann/json.hpp>
#include <sys/wait.h>

namespace {

namespace fs = std::filesystem;

struct JobRun {
  int status = -1;
  std::string output;
  nlohmann::json summary;
};

fs::path scratch(const std::string& name) {
  return fs::temp_directory_path() / "saltus_bed_cache_test" / name;
}

JobRun run_saltus(const std::string& config_json, const fs::path& out, const std::string& extra) {
  fs::remove_all(out);
  fs::create_directories(out.parent_path());
  const fs::path config = out.string() + ".json";
  std::ofstream(config) << config_json;
  const fs::path log = out.string() + ".log";
  const std::string command = std::string(SALTUS_BINARY) + " run " + config.string() + " --out " +
                              out.string() + " --quiet " + extra + " > " + log.string() + " 2>&1";
  const int raw = std::system(command.c_str());
  JobRun r;
  r.status = WIFEXITED(raw) ? WEXITSTATUS(raw) : -1;
  std::stringstream text;
  text << std::ifstream(log).rdbuf();
  r.output = text.str();
  if (r.status == 0) std::ifstream(out / "summary.json") >> r.summary;
  return r;
}

std::size_t entries(const fs::path& folder) {
  std::size_t n = 0;
  for (const auto& item : fs::directory_iterator(folder)) n += item.path().extension() == ".h5";
  return n;
}

// The summary without the job's id, its wall times and where its bed came from.
nlohmann::json comparable(nlohmann::json s) {
  for (const char* key : {"job_id", "wall_seconds", "particle_steps_per_second", "bed_from_cache"})
    s.erase(key);
  s["bed"].erase("seconds");
  return s;
}

std::string splash_config(int seed) {
  return R"({"scene": "splash", "seed": )" + std::to_string(seed) +
         R"(, "realizations": 2, "material": {"cohesion": 1e-4},
             "bed": {"length": 2.4e-3, "width": 2.0e-3, "height": 1.2e-3},
             "numerics": {"duration": 0.003}, "output": {"snapshots": false}})";
}

TEST(BedCacheRun, SecondSplashOnTheSameBedComesFromTheCacheWithTheSameSummary) {
  const fs::path cache = scratch("cache");
  fs::remove_all(cache);
  const std::string flag = "--bed-cache " + cache.string();
  const JobRun first = run_saltus(splash_config(3), scratch("first"), flag);
  ASSERT_EQ(first.status, 0) << first.output;
  const JobRun second = run_saltus(splash_config(3), scratch("second"), flag);
  ASSERT_EQ(second.status, 0) << second.output;

  EXPECT_FALSE(first.summary["bed_from_cache"].get<bool>());
  EXPECT_TRUE(second.summary["bed_from_cache"].get<bool>());
  const std::string key = first.summary["bed_cache_key"].get<std::string>();
  EXPECT_EQ(key.size(), 64u);
  EXPECT_EQ(second.summary["bed_cache_key"], key);
  EXPECT_TRUE(fs::exists(cache / (key + ".h5")));
  EXPECT_EQ(entries(cache), 1u);
  // Restoring reads a file; settling steps every grain thousands of times.
  const double fresh_seconds = first.summary["bed"]["seconds"].get<double>();
  const double cached_seconds = second.summary["bed"]["seconds"].get<double>();
  EXPECT_LT(cached_seconds, 0.25 * fresh_seconds) << fresh_seconds << " s fresh";
  EXPECT_EQ(comparable(second.summary), comparable(first.summary));

  // Another seed is another bed: a miss, and a second entry.
  const JobRun other = run_saltus(splash_config(4), scratch("other"), flag);
  ASSERT_EQ(other.status, 0) << other.output;
  EXPECT_FALSE(other.summary["bed_from_cache"].get<bool>());
  EXPECT_NE(other.summary["bed_cache_key"], key);
  EXPECT_EQ(entries(cache), 2u);
}

TEST(BedCacheRun, WithoutTheFlagNothingIsCached) {
  const JobRun r = run_saltus(splash_config(3), scratch("uncached"), "");
  ASSERT_EQ(r.status, 0) << r.output;
  EXPECT_FALSE(r.summary["bed_from_cache"].get<bool>());
  EXPECT_EQ(r.summary["bed_cache_key"].get<std::string>().size(), 64u);
}

TEST(BedCacheRun, BedSceneReportsTheCacheToo) {
  const fs::path cache = scratch("bed_scene_cache");
  fs::remove_all(cache);
  const std::string config =
      R"({"scene": "bed", "material": {"cohesion": 1e-4},
          "bed": {"length": 2.4e-3, "width": 2.0e-3, "height": 1.2e-3}})";
  const JobRun first = run_saltus(config, scratch("bed_first"), "--bed-cache " + cache.string());
  ASSERT_EQ(first.status, 0) << first.output;
  const JobRun second = run_saltus(config, scratch("bed_second"), "--bed-cache " + cache.string());
  ASSERT_EQ(second.status, 0) << second.output;
  EXPECT_FALSE(first.summary["bed_from_cache"].get<bool>());
  EXPECT_TRUE(second.summary["bed_from_cache"].get<bool>());
  for (const char* key : {"porosity", "height", "coordination_number", "bonds", "steps"})
    EXPECT_EQ(second.summary[key], first.summary[key]) << key;
}

}  // namespace
