// /observables/bond_breaks in result.h5 (docs/results.md "Broken bonds"): a real `saltus run`
// of a small cohesive splash writes one row per broken bond, readable by the C++ reader, and
// the rows add up to the summary's bonds_broken counts.
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <string>

#include <gtest/gtest.h>
#include <nlohmann/json.hpp>

#include "storage/hdf5_result_reader.hpp"

namespace saltus::storage {
namespace {

namespace fs = std::filesystem;

TEST(BondBreakFile, ResultHoldsOneRowPerBrokenBondMatchingTheSummary) {
  const fs::path folder = fs::temp_directory_path() / "saltus_bond_break_file_test";
  fs::remove_all(folder);
  fs::create_directories(folder);
  const double d = 2e-4;
  const nlohmann::json config = {
      {"scene", "splash"},
      {"realizations", 2},
      {"material", {{"cohesion", 1e-4}}},
      {"bed", {{"length", 10 * d}, {"width", 10 * d}, {"height", 5 * d}}},
      {"numerics", {{"threads", 2}, {"duration", 0.004}}},
      {"output", {{"snapshots", false}}}};
  std::ofstream(folder / "config.json") << config.dump();
  const std::string command = std::string(SALTUS_BINARY) + " run " +
                              (folder / "config.json").string() + " --out " +
                              (folder / "out").string() + " --quiet > " +
                              (folder / "log").string() + " 2>&1";
  ASSERT_EQ(std::system(command.c_str()), 0) << "see " << (folder / "log");

  nlohmann::json summary;
  std::ifstream(folder / "out" / "summary.json") >> summary;
  const Hdf5ResultReader reader(folder / "out" / "result.h5");
  const auto rows = reader.bond_breaks();
  const auto diameter = reader.diameter();
  double tension = 0, shear = 0;
  for (const auto& r : rows) {
    EXPECT_TRUE(r.mode == 1 || r.mode == 2);
    EXPECT_TRUE(r.realization == 0 || r.realization == 1);
    EXPECT_LT(r.first, r.second);
    EXPECT_LT(r.second, diameter.size());
    EXPECT_GT(r.time, 0.0);
    EXPECT_GT(r.position.z, 0.0);
    tension += r.mode == 1;
    shear += r.mode == 2;
  }
  ASSERT_GT(rows.size(), 0u) << "no bond broke: nothing checked";
  const auto& broken = summary.at("bonds_broken");  // per impact
  EXPECT_DOUBLE_EQ(tension / 2.0, broken.at("tension").get<double>());
  EXPECT_DOUBLE_EQ(shear / 2.0, broken.at("shear").get<double>());
  // Rows come realization by realization, in the order they broke.
  for (std::size_t k = 1; k < rows.size(); ++k) {
    ASSERT_GE(rows[k].realization, rows[k - 1].realization);
    if (rows[k].realization == rows[k - 1].realization) {
      EXPECT_GE(rows[k].time, rows[k - 1].time);
    }
  }
  fs::remove_all(folder);
}

}  // namespace
}  // namespace saltus::storage
