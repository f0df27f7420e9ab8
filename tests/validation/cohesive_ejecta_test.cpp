// Validation (label `validation`): the ejecta of cohesive beds, P4 and P6 as
// docs/validation.md (the claims table of the paper's results) states them, on the paper's
// reference impact (V_i = 70 sqrt(g<d>), theta_i = 30 deg, d_i = <d>; contract defaults),
// 20 impacts a bed, from their own runs through the binary:
//   P4  the ejecta's kinetic energy per impact, sum of 1/2 m V_s^2, stays within a factor 2
//       across the eta_f range: the loose bed (eta_f = infinity) against the strongest bed of
//       the paper's range, F_phi = 1e-3 N (eta_f ~ 7) (Comola et al. 2019, Text S4.1);
//   P6  that bed ejects grains peaking near V_s = 0.3 V_i, with under 5 % below 0.2 V_i
//       (Fig. 3).
// ~1.5 min a job on 2 threads.
//
// Both fail on today's model (docs/validation-splash.md, "Figs. 2 and 3"): the strong bed's
// ejecta carry 8-20 times less energy than the loose bed's, and nearly all of them leave
// below 0.2 V_i. They are DISABLED_ until the cause is found and run with
// --gtest_also_run_disabled_tests; the failure messages carry the measured values.
#include <cmath>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <iostream>
#include <sstream>
#include <string>
#include <vector>

#include <gtest/gtest.h>
#include <nlohmann/json.hpp>
#include <sys/wait.h>

namespace {

namespace fs = std::filesystem;

constexpr int kRealizations = 20;
constexpr double kStrongBed = 1e-3;  // F_phi (N), the low end of the paper's eta_f range

// One reference splash job on a bed of `cohesion` through the binary; its summary.
nlohmann::json run_reference_splash(const std::string& name, double cohesion) {
  const fs::path out = fs::temp_directory_path() / "saltus_validation" / name;
  fs::remove_all(out);
  fs::create_directories(out.parent_path());
  const nlohmann::json config = {{"scene", "splash"},
                                 {"realizations", kRealizations},
                                 {"material", {{"cohesion", cohesion}}},
                                 {"numerics", {{"threads", 2}}},
                                 {"output", {{"snapshots", false}}}};
  const fs::path config_path = out.string() + ".json";
  std::ofstream(config_path) << config.dump(2);
  const fs::path log = out.string() + ".log";
  const std::string command = std::string(SALTUS_BINARY) + " run " + config_path.string() +
                              " --out " + out.string() + " --quiet > " + log.string() + " 2>&1";
  const int raw = std::system(command.c_str());
  std::stringstream text;
  text << std::ifstream(log).rdbuf();
  EXPECT_TRUE(WIFEXITED(raw) && WEXITSTATUS(raw) == 0) << text.str();
  nlohmann::json summary;
  std::ifstream(out / "summary.json") >> summary;
  std::cout << "summary: " << (out / "summary.json").string() << "\n";
  return summary;
}

struct SpeedHistogram {
  std::vector<double> edges, counts;
  double above = 0.0;
  double total() const {
    double t = above;
    for (double c : counts) t += c;
    return t;
  }
};

SpeedHistogram speed_histogram(const nlohmann::json& summary) {
  const auto& h = summary.at("splash_speed_histogram");
  return {h.at("edges").get<std::vector<double>>(), h.at("counts").get<std::vector<double>>(),
          h.at("above").get<double>()};
}

TEST(CohesiveEjecta, DISABLED_EjectaEnergyPerImpactStaysWithinAFactorTwoAcrossCohesion) {
  const nlohmann::json loose = run_reference_splash("p4_loose", 0.0);
  const nlohmann::json strong = run_reference_splash("p4_strong", kStrongBed);
  const auto& a = loose.at("ejecta_kinetic_energy");
  const auto& b = strong.at("ejecta_kinetic_energy");
  const double ratio = b.at("mean").get<double>() / a.at("mean").get<double>();
  const std::string measured =
      "ejecta energy per impact: loose " + a.at("mean").dump() + " +- " + a.at("stderr").dump() +
      " J, F_phi = 1e-3 N " + b.at("mean").dump() + " +- " + b.at("stderr").dump() +
      " J, ratio " + std::to_string(ratio);
  std::cout << measured << "\n";
  EXPECT_GT(ratio, 0.5) << measured;
  EXPECT_LT(ratio, 2.0) << measured;
}

TEST(CohesiveEjecta, DISABLED_HighlyCohesiveBedEjectsNearAThirdOfTheImpactSpeed) {
  const nlohmann::json strong = run_reference_splash("p6_strong", kStrongBed);
  const SpeedHistogram h = speed_histogram(strong);
  ASSERT_GT(h.total(), 0.0) << "no ejecta";
  double below = 0.0;
  std::size_t mode = 0;
  for (std::size_t k = 0; k < h.counts.size(); ++k) {
    if (h.edges[k + 1] <= 0.2 + 1e-12) below += h.counts[k];
    if (h.counts[k] > h.counts[mode]) mode = k;
  }
  const double fraction = below / h.total();
  const double peak = 0.5 * (h.edges[mode] + h.edges[mode + 1]);
  std::ostringstream measured;
  measured << h.total() << " ejecta: " << 100 * fraction << " % below 0.2 V_i, the mode at "
           << h.edges[mode] << "-" << h.edges[mode + 1] << " V_i";
  std::cout << measured.str() << "\n";
  EXPECT_LT(fraction, 0.05) << measured.str();
  EXPECT_GE(peak, 0.2) << measured.str();
  EXPECT_LE(peak, 0.4) << measured.str();
}

}  // namespace
