#include <nlohmann/json.hpp>
#include <spdlog/spdlog.h>

#include <filesystem>
#include <fstream>
#include <iostream>

#include "cli/commands.hpp"

namespace saltus::cli {

int run_command(const RunOptions& options) {
  std::ifstream in(options.config_path);
  if (!in) {
    std::cerr << "saltus run: cannot read " << options.config_path << "\n";
    return 2;
  }
  nlohmann::json config;
  try {
    config = nlohmann::json::parse(in);
  } catch (const nlohmann::json::parse_error& e) {
    std::cerr << "saltus run: " << options.config_path << " is not JSON: " << e.what() << "\n";
    return 2;
  }
  if (!config.is_object() || !config.contains("scene") || !config["scene"].is_string()) {
    std::cerr << "saltus run: /scene: required string\n";
    return 2;
  }
  std::cerr << "saltus run: scene " << config["scene"].get<std::string>()
            << " is not available in this build yet\n";
  return 1;
}

}  // namespace saltus::cli
