// Validation (label `validation`), the cheap version of the cohesive-saltation claims
// (docs/validation.md, "P13, hysteresis"): the splash-function bed on a 100 x 20 <d> box,
// with the reduced DEM calibration tables of three beds (F_φ = 0, 10⁻⁴ N, the weakest
// decade whose bed stands under its own weight, docs/validation-splash.md, and 10⁻³ N: 6 speeds
// x 2 angles x 8 impacts over 4 beds worn by 10 impacts, tests/validation/data/: the
// `calibration` of splash_calibration jobs with bench/hysteresis.py's calibration config,
// seed 1, bed recipe 3), 3 seeds a bed, through real `saltus run`
// processes: u* = 0.25 m/s for 4 s, then ramped to 0 over 20 s by a wind.schedule.
//   P9   u_tau,it rises with cohesion: loose against 10⁻⁴ N and 10⁻⁴ against 10⁻³ N, each
//        beyond two standard errors;
//   P12  L_s grows as η_f falls: the same pairs;
//   P13  transport sustains itself below the cohesionless u*_ft (Shao & Lu) on the 10⁻⁴ N
//        bed: its lowest sustained u* plus two standard errors;
//   P11  Q_s grows as η_f falls: the same pairs.
// The tables are data: they do not follow later changes to the DEM splash; regenerate them
// with bench/hysteresis.py (its calibration_job ids) when the splash changes.
#include <cmath>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <iostream>
#include <map>
#include <utility>
#include <sstream>
#include <string>
#include <vector>

#include <gtest/gtest.h>
#include <nlohmann/json.hpp>
#include <sys/wait.h>

#include "solver/fits/statistics.hpp"

namespace {

namespace fs = std::filesystem;
using nlohmann::json;
using saltus::solver::MeanAndError;

constexpr int kSeeds = 3;
constexpr double kDiameter = 2.0e-4;

struct Bed {
  MeanAndError impact_threshold, saturated_mass_flux, saturation_length, lowest_sustained;
  double fluid_threshold_shao_lu = 0.0;
};

json run_job(const json& config, const std::string& name) {
  const fs::path out = fs::temp_directory_path() / "saltus_validation" / name;
  fs::remove_all(out);
  fs::create_directories(out.parent_path());
  const fs::path config_path = out.string() + ".json";
  std::ofstream(config_path) << config.dump();
  const fs::path log = out.string() + ".log";
  const std::string command = std::string(SALTUS_BINARY) + " run " + config_path.string() +
                              " --out " + out.string() + " --quiet > " + log.string() + " 2>&1";
  const int raw = std::system(command.c_str());
  std::stringstream text;
  text << std::ifstream(log).rdbuf();
  EXPECT_TRUE(WIFEXITED(raw) && WEXITSTATUS(raw) == 0) << text.str();
  json summary;
  std::ifstream(out / "summary.json") >> summary;
  return summary;
}

// The three seeds of one bed; every fit must converge and every ramp must end transport.
Bed run_bed(const std::string& table, double cohesion, double length_d = 100.0,
            double width_d = 20.0) {
  json calibration;
  std::ifstream(std::string(SALTUS_SOURCE_DIR) + "/tests/validation/data/calibration_" + table +
                ".json") >>
      calibration;
  std::vector<double> it, q, l, low;
  Bed bed;
  for (int seed = 1; seed <= kSeeds; ++seed) {
    const json config = {
        {"scene", "saltation"},
        {"seed", seed},
        {"bed_model", "splash_function"},
        {"material", {{"cohesion", cohesion}}},
        {"bed", {{"length", length_d * kDiameter}, {"width", width_d * kDiameter}}},
        {"wind",
         {{"schedule", json::array({{{"time", 4.0}, {"shear_velocity", 0.25}},
                                    {{"time", 24.0}, {"shear_velocity", 0.0}}})}}},
        {"splash_function", {{"calibration", calibration}}},
        {"numerics", {{"duration", 24.5}, {"output_interval", 2e-3}, {"threads", 2}}},
        {"output", {{"snapshots", false}}}};
    const json s = run_job(config, "cohesive_saltation_" + table + "_" +
                                       std::to_string(static_cast<int>(length_d)) + "_" +
                                       std::to_string(seed));
    EXPECT_TRUE(s.at("fit").at("converged").get<bool>()) << table << " " << s.at("fit").dump();
    EXPECT_TRUE(s.at("impact_threshold_valid").get<bool>()) << table;
    const json& sustained = s.at("wind_schedule").at("lowest_sustained");
    EXPECT_TRUE(sustained.value("ceased", false)) << table << " " << sustained.dump();
    if (!s.at("saturated_mass_flux").is_number() || !s.at("impact_threshold").is_number() ||
        !sustained.at("lowest_shear_velocity").is_number())
      continue;
    it.push_back(s.at("impact_threshold").get<double>());
    q.push_back(s.at("saturated_mass_flux").get<double>());
    l.push_back(s.at("saturation_length").get<double>());
    low.push_back(sustained.at("lowest_shear_velocity").get<double>());
    bed.fluid_threshold_shao_lu = s.at("fluid_threshold").at("shao_lu").get<double>();
  }
  bed.impact_threshold = saltus::solver::mean_and_standard_error(it);
  bed.saturated_mass_flux = saltus::solver::mean_and_standard_error(q);
  bed.saturation_length = saltus::solver::mean_and_standard_error(l);
  bed.lowest_sustained = saltus::solver::mean_and_standard_error(low);
  std::cout << table << " (" << length_d << " x " << width_d << " <d>): u_tau,it " << bed.impact_threshold.mean << " +- "
            << bed.impact_threshold.standard_error << ", Q_s " << bed.saturated_mass_flux.mean
            << " +- " << bed.saturated_mass_flux.standard_error << ", L_s "
            << bed.saturation_length.mean << " +- " << bed.saturation_length.standard_error
            << ", lowest sustained u* " << bed.lowest_sustained.mean << " +- "
            << bed.lowest_sustained.standard_error << "\n";
  return bed;
}

// a − b beyond two standard errors of the difference (independent seeds).
bool above_by_two_errors(const MeanAndError& a, const MeanAndError& b) {
  const double e = std::hypot(a.standard_error, b.standard_error);
  return a.mean - b.mean > 2.0 * e;
}

TEST(CohesiveSaltation, ThresholdFluxAndSaturationLengthRiseAndTransportOutlivesTheFluidThreshold) {
  const Bed loose = run_bed("loose", 0.0);
  const Bed cohesive = run_bed("1e-4", 1e-4);
  const Bed strong = run_bed("1e-3", 1e-3);
  ASSERT_EQ(loose.impact_threshold.count, static_cast<std::size_t>(kSeeds));
  ASSERT_EQ(cohesive.impact_threshold.count, static_cast<std::size_t>(kSeeds));
  ASSERT_EQ(strong.impact_threshold.count, static_cast<std::size_t>(kSeeds));
  for (const auto& [more, less] : {std::pair{&cohesive, &loose}, std::pair{&strong, &cohesive}}) {
    // P9: u_tau,it rises with cohesion.
    EXPECT_TRUE(above_by_two_errors(more->impact_threshold, less->impact_threshold))
        << more->impact_threshold.mean << " against " << less->impact_threshold.mean;
    // P11: Q_s is larger on the more cohesive bed.
    EXPECT_TRUE(above_by_two_errors(more->saturated_mass_flux, less->saturated_mass_flux))
        << more->saturated_mass_flux.mean << " against " << less->saturated_mass_flux.mean;
    // P12: L_s is longer on the more cohesive bed (smaller η_f).
    EXPECT_TRUE(above_by_two_errors(more->saturation_length, less->saturation_length))
        << more->saturation_length.mean << " against " << less->saturation_length.mean;
  }
  // P13: on the cohesive bed transport sustains itself below the loose bed's fluid threshold.
  // On this table the 100 x 20 and 200 x 40 <d> boxes agree (0.0899 ± 0.0006 and
  // 0.0902 ± 0.0010 m/s), so the smaller one serves.
  ASSERT_EQ(cohesive.lowest_sustained.count, static_cast<std::size_t>(kSeeds));
  EXPECT_LT(cohesive.lowest_sustained.mean + 2.0 * cohesive.lowest_sustained.standard_error,
            loose.fluid_threshold_shao_lu);
}

}  // namespace
