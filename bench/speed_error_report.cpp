// speed_error_report: what each shortcut costs in accuracy and what it saves in time
// (docs/performance.md, "Speed against error"). For every shortcut it runs the splash scene (N_s,
// V_s/V_i, rebound e) and the saltation scene (Q_s, L_s, u_tau,it) with the most faithful setting
// and with each cheaper one, on the same seeds and boxes, and writes
//   OUT/speed_error.json  every row, with values, standard errors and relative errors
//   OUT/speed_error.md    the table
//   OUT/speed_error.svg   speed-up (log x) against the largest relative error (y)
// Shortcuts whose key this build does not know (e.g. numerics.multirate before it exists)
// or that the solver refuses for a reason other than the pre-flight overlap check are
// listed as skipped with the reason. A setting the pre-flight check refuses (material
// youngs_modulus too soft for the impact) is run anyway with validation bypassed, and the
// row says so: the report is where that error is measured.
//
//   speed_error_report [--quick] [--out DIR] [--cases a,b] [--scenes splash,saltation]
//                      [--realizations N] [--reps N] [--threads N]
//                      [--splash-duration S] [--saltation-duration S]
//                      [--splash-box LxWxH] [--saltation-box LxWxH]   (boxes in <d>)
//                      [--saturated FILE]
// --saturated adds rows measured elsewhere, as bench/splash_function_vs_dem.py
// --speed-error-rows writes them: the splash-function bed against the DEM bed at saturation
// (100x20x12 <d>, 0.4 s), which no run of this report's size reaches (a DEM seed there takes
// about 20 min). Their status is "measured" and their reason names the measurement.
//
// The verdict of a row (docs/performance.md, "Speed against error"): "within" when every
// compared metric's relative error, widened by twice its standard error, stays within 10 %;
// "outside" when one metric's error lies beyond 10 % by more than twice its standard error;
// otherwise "undetermined": the error bar is too wide to tell, a metric has no standard
// error, or no fit converged. `--from FILE` re-derives the verdicts, table and figure of an
// earlier speed_error.json without running anything.
#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <iostream>
#include <map>
#include <set>
#include <sstream>
#include <string>
#include <vector>

#include <CLI/CLI.hpp>
#include <nlohmann/json.hpp>
#include <spdlog/spdlog.h>

#include "solver/core/errors.hpp"
#include "solver/config/job_config.hpp"
#include "solver/scenes/scene_runner.hpp"
#include "solver/core/version.hpp"

namespace {

using nlohmann::json;
using saltus::solver::ConfigError;
using saltus::solver::JobConfig;

constexpr double kD = 2.0e-4;  // <d> of the defaults (m)

struct Options {
  bool quick = false;
  std::filesystem::path out = "bench/results";
  std::set<std::string> cases = {"contact_steps", "youngs_modulus", "active_set", "multirate",
                                 "bed_model"};
  std::set<std::string> scenes = {"splash", "saltation"};
  int realizations = 4;
  int reps = 1;
  int threads = 2;
  double splash_duration = 0.05;
  double saltation_duration = 0.02;
  std::vector<double> splash_box;     // L, W, H in <d>; empty = the contract's 20 x 10 x 12
  std::vector<double> saltation_box;  // L, W, H in <d>
  std::filesystem::path saturated;    // rows measured elsewhere (--saturated); empty = none
  std::filesystem::path from;         // an earlier speed_error.json to re-derive (--from)
};

struct Setting {
  std::string label;  // e.g. "25"
  json patch;         // merged into the scene's base document
};

struct Shortcut {
  std::string name;               // e.g. "contact_steps"
  std::string key;                // the config key it sets
  std::vector<Setting> settings;  // settings[0] is the faithful one
  std::set<std::string> scenes;   // scenes it applies to
};

std::vector<Shortcut> shortcuts() {
  auto numerics = [](const char* key, json value) { return json{{"numerics", {{key, value}}}}; };
  auto material = [](const char* key, json value) { return json{{"material", {{key, value}}}}; };
  return {
      {"contact_steps",
       "numerics.contact_steps",
       {{"50", numerics("contact_steps", 50)},
        {"25", numerics("contact_steps", 25)},
        {"20", numerics("contact_steps", 20)}},
       {"splash", "saltation"}},
      {"youngs_modulus",
       "material.youngs_modulus",
       {{"1e8", material("youngs_modulus", 1e8)},
        {"1e7", material("youngs_modulus", 1e7)},
        {"1e6", material("youngs_modulus", 1e6)}},
       {"splash", "saltation"}},
      {"active_set",
       "numerics.active_set",
       {{"off", numerics("active_set", false)}, {"on", numerics("active_set", true)}},
       {"splash", "saltation"}},
      {"multirate",
       "numerics.multirate",
       {{"off", numerics("multirate", false)}, {"on", numerics("multirate", true)}},
       {"splash", "saltation"}},
      {"bed_model",
       "bed_model",
       {{"dem", json{{"bed_model", "dem"}}},
        {"splash_function", json{{"bed_model", "splash_function"}}},
        {"splash_function, no collisions in the air",
         json{{"bed_model", "splash_function"},
              {"splash_function", {{"airborne_collisions", false}}}}}},
       {"saltation"}},
  };
}

// The scenes' base documents: the contract defaults in a box that fits the mode.
json base_document(const std::string& scene, const Options& o) {
  json doc = {{"scene", scene}, {"seed", 1}, {"output", {{"snapshots", false}}}};
  auto box = [](const std::vector<double>& b) {
    return json{{"length", b[0] * kD}, {"width", b[1] * kD}, {"height", b[2] * kD}};
  };
  if (scene == "splash") {
    doc["realizations"] = o.realizations;
    doc["numerics"] = {{"duration", o.splash_duration}};
    if (!o.splash_box.empty()) doc["bed"] = box(o.splash_box);
  } else {
    doc["numerics"] = {{"duration", o.saltation_duration}, {"output_interval", 2.5e-4}};
    doc["bed"] = box(o.saltation_box);
  }
  return doc;
}

struct Metric {
  std::string name;
  double value = NAN;
  double stderr_ = NAN;  // NAN where the scene gives none (or from one sample)
  bool valid = true;     // false: the scene says the value is not a measurement (fit failed)
};

std::vector<Metric> metrics_of(const std::string& scene, const json& s) {
  auto number = [](const json& j) { return j.is_number() ? j.get<double>() : NAN; };
  if (scene == "splash") {
    auto stat = [&](const char* key) {
      const json& j = s.at(key);
      // One sample has no standard error, whatever the summary writes for it.
      const bool spread = j.value("count", 0) >= 2;
      return Metric{key, number(j.at("mean")), spread ? number(j.at("stderr")) : NAN,
                    j.value("count", 0) >= 1};
    };
    return {stat("splashed_count"), stat("splash_speed_ratio"), stat("rebound_restitution")};
  }
  const json fit = s.value("fit", json::object());
  const bool converged = fit.value("converged", false);
  return {{"saturated_mass_flux", number(s.at("saturated_mass_flux")),
           number(fit.value("saturated_mass_flux_error", json())), converged},
          {"saturation_length", number(s.at("saturation_length")),
           number(fit.value("saturation_length_error", json())), converged},
          {"impact_threshold", number(s.at("impact_threshold")), NAN,
           s.value("impact_threshold_valid", false)}};
}

struct Run {
  std::string status;  // "ok", "forced", "skipped", "failed", "measured" (--saturated)
  std::string reason;
  double wall_seconds = NAN;  // median over reps
  std::vector<Metric> metrics;
};

double median(std::vector<double> v) {
  std::sort(v.begin(), v.end());
  const std::size_t n = v.size();
  return n == 0 ? NAN : (n % 2 ? v[n / 2] : 0.5 * (v[n / 2 - 1] + v[n / 2]));
}

bool unknown_key(const ConfigError& e) {
  for (const auto& f : e.errors())
    if (f.message.find("not a known key") != std::string::npos) return true;
  return false;
}

std::string describe(const ConfigError& e) {
  std::string text;
  for (const auto& f : e.errors()) text += (text.empty() ? "" : "; ") + f.path + " " + f.message;
  return text;
}

// Runs one document `reps` times (the same config and seed, so only the wall time varies).
Run run_document(const json& doc, const Options& o) {
  Run run;
  JobConfig config;
  try {
    config = saltus::solver::job_config_from_json(doc);
    run.status = "ok";
  } catch (const ConfigError& e) {
    run.reason = describe(e);
    // Only the pre-flight overlap refusal of a soft material is run anyway: its error is
    // what this report measures. Unknown keys and other refusals are skipped.
    const bool preflight =
        !unknown_key(e) && std::all_of(e.errors().begin(), e.errors().end(), [](const auto& f) {
          return f.message.find("overlaps") != std::string::npos;
        });
    const json* material = doc.contains("material") ? &doc.at("material") : nullptr;
    if (!preflight || !material || !material->contains("youngs_modulus")) {
      run.status = "skipped";
      return run;
    }
    json base = doc;
    const double modulus = base["material"]["youngs_modulus"].get<double>();
    base["material"].erase("youngs_modulus");
    config = saltus::solver::job_config_from_json(base);
    config.material.youngs_modulus = modulus;  // validation bypassed on purpose
    run.status = "forced";
  }
  std::vector<double> walls;
  for (int rep = 0; rep < o.reps; ++rep) {
    saltus::solver::RunContext context;
    context.threads = o.threads;
    const auto start = std::chrono::steady_clock::now();
    try {
      const json summary = saltus::solver::run_scene(config, context);
      walls.push_back(
          std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count());
      run.metrics = metrics_of(doc.at("scene").get<std::string>(), summary);
    } catch (const std::exception& e) {
      run.status = "failed";
      run.reason += (run.reason.empty() ? "" : "; ") + std::string(e.what());
      return run;
    }
  }
  run.wall_seconds = median(walls);
  return run;
}

struct Row {
  std::string shortcut, key, setting, scene;
  bool faithful = false;
  Run run;
  double speedup = NAN;
  std::vector<double> relative_error, relative_noise;
  bool within_10_percent = false;  // verdict == "within"
  // "reference" (the faithful row), "within", "outside" or "undetermined" (file comment).
  std::string verdict = "undetermined";
  std::string why;           // for "undetermined": what leaves it open
  double worst_error = NAN;  // largest |relative error| over the metrics
};

std::string number_text(double x, const char* pattern = "%.3g") {
  if (!std::isfinite(x)) return "-";
  char buffer[64];
  std::snprintf(buffer, sizeof buffer, pattern, x);
  return buffer;
}

json finite_or_null(double x) {
  return std::isfinite(x) ? json(x) : json(nullptr);
}

void write_json(const std::vector<Row>& rows, const Options& o, const std::string& command) {
  json out = {{"program", "speed_error_report"},
              {"saltus_version", saltus::solver::saltus_version()},
              {"command", command},
              {"mode", o.quick ? "quick" : "full"},
              {"realizations", o.realizations},
              {"reps", o.reps},
              {"threads", o.threads},
              {"rows", json::array()}};
  for (const Row& r : rows) {
    json metrics = json::array();
    for (std::size_t k = 0; k < r.run.metrics.size(); ++k) {
      const Metric& m = r.run.metrics[k];
      metrics.push_back({{"name", m.name},
                         {"value", finite_or_null(m.value)},
                         {"stderr", finite_or_null(m.stderr_)},
                         {"valid", m.valid},
                         {"relative_error", finite_or_null(r.relative_error[k])},
                         {"relative_noise", finite_or_null(r.relative_noise[k])}});
    }
    out["rows"].push_back({{"shortcut", r.shortcut},
                           {"key", r.key},
                           {"setting", r.setting},
                           {"scene", r.scene},
                           {"faithful", r.faithful},
                           {"status", r.run.status},
                           {"reason", r.run.reason},
                           {"wall_seconds", finite_or_null(r.run.wall_seconds)},
                           {"speedup", finite_or_null(r.speedup)},
                           {"metrics", metrics},
                           {"within_10_percent", r.within_10_percent},
                           {"verdict", r.verdict},
                           {"verdict_reason", r.why}});
  }
  std::ofstream(o.out / "speed_error.json") << out.dump(2) << "\n";
}

void write_markdown(const std::vector<Row>& rows, const Options& o, const std::string& command) {
  std::ostringstream md;
  md << "# Speed against error\n\n`" << command << "` (" << (o.quick ? "quick" : "full")
     << " mode, " << o.realizations << " splash realizations, " << o.threads
     << " threads). Relative error against the faithful setting of the same shortcut, same "
        "seed and box; +- is the combined standard error of the two runs where the scene "
        "gives one. Within 10 %: yes when every metric's error, widened by twice its "
        "standard error, stays within 10 %; no when one lies beyond 10 % by more than that; "
        "otherwise undetermined.\n\n";
  if (!o.from.empty())
    md << "Verdicts derived by `speed_error_report --from " << o.from.string()
       << "` from the runs of that file.\n\n";
  md << "| shortcut | setting | scene | wall s | speed-up | metric 1 | metric 2 | metric 3 | "
        "within 10 % |\n|---|---|---|---|---|---|---|---|---|\n";
  for (const Row& r : rows) {
    md << "| " << r.key << " | " << r.setting << (r.faithful ? " (faithful)" : "") << " | "
       << r.scene << " | ";
    if (r.run.status == "skipped" || r.run.status == "failed") {
      md << "- | - | " << r.run.status << ": " << r.run.reason << " | | | - |\n";
      continue;
    }
    md << number_text(r.run.wall_seconds) << " | " << number_text(r.speedup, "%.2f") << " | ";
    for (std::size_t k = 0; k < 3; ++k) {
      if (k < r.run.metrics.size()) {
        const Metric& m = r.run.metrics[k];
        md << m.name << " " << number_text(m.value) << (m.valid ? "" : " (no fit)");
        if (std::isfinite(m.stderr_)) md << " +- " << number_text(m.stderr_, "%.2g");
        if (!r.faithful && std::isfinite(r.relative_error[k]))
          md << " (" << number_text(100.0 * r.relative_error[k], "%+.1f") << " % +- "
             << number_text(100.0 * r.relative_noise[k], "%.1f") << ")";
      }
      md << " | ";
    }
    md << (r.verdict == "within" ? "yes" : r.verdict == "outside" ? "no" : r.verdict)
       << (r.why.empty() ? "" : " (" + r.why + ")") << (r.run.status == "forced" ? " (refused by pre-flight; run with validation bypassed)" : "")
       << (r.run.status == "measured" ? " (measured, below)" : "") << " |\n";
  }
  std::set<std::string> sources;
  for (const Row& r : rows)
    if (r.run.status == "measured" && sources.insert(r.run.reason).second)
      md << "\nMeasured rows (" << r.scene << "): " << r.run.reason << ".\n";
  std::ofstream(o.out / "speed_error.md") << md.str();
}

void write_svg(const std::vector<Row>& rows, const Options& o) {
  const double width = 720, height = 440, left = 70, right = 190, top = 30, bottom = 60;
  const double plot_w = width - left - right, plot_h = height - top - bottom;
  double x_min = 0.5, x_max = 2.0, y_max = 0.2;
  for (const Row& r : rows) {
    if (r.faithful || !std::isfinite(r.speedup) || !std::isfinite(r.worst_error)) continue;
    x_min = std::min(x_min, r.speedup / 1.5);
    x_max = std::max(x_max, r.speedup * 1.5);
    y_max = std::max(y_max, std::min(r.worst_error * 1.15, 5.0));
  }
  const double lx_min = std::log10(x_min), lx_max = std::log10(x_max);
  auto px = [&](double x) { return left + (std::log10(x) - lx_min) / (lx_max - lx_min) * plot_w; };
  auto py = [&](double y) { return top + plot_h - std::min(y, y_max) / y_max * plot_h; };
  const std::map<std::string, std::string> colors = {{"contact_steps", "#1f77b4"},
                                                     {"youngs_modulus", "#d62728"},
                                                     {"active_set", "#2ca02c"},
                                                     {"multirate", "#9467bd"},
                                                     {"bed_model", "#ff7f0e"}};
  std::ostringstream svg;
  svg << "<svg xmlns=\"http://www.w3.org/2000/svg\" width=\"" << width << "\" height=\"" << height
      << "\" font-family=\"sans-serif\" font-size=\"12\">\n"
      << "<rect width=\"100%\" height=\"100%\" fill=\"white\"/>\n"
      << "<rect x=\"" << left << "\" y=\"" << top << "\" width=\"" << plot_w << "\" height=\""
      << plot_h << "\" fill=\"none\" stroke=\"black\"/>\n";
  // Decade and 1-2-5 ticks on the log axis.
  for (int e = static_cast<int>(std::floor(lx_min)); e <= static_cast<int>(std::ceil(lx_max));
       ++e) {
    for (double m : {1.0, 2.0, 5.0}) {
      const double x = m * std::pow(10.0, e);
      if (x < x_min || x > x_max) continue;
      svg << "<line x1=\"" << px(x) << "\" y1=\"" << top << "\" x2=\"" << px(x) << "\" y2=\""
          << top + plot_h << "\" stroke=\"#ddd\"/>\n"
          << "<text x=\"" << px(x) << "\" y=\"" << top + plot_h + 16 << "\" text-anchor=\"middle\">"
          << number_text(x, "%g") << "</text>\n";
    }
  }
  for (int k = 0; k <= 4; ++k) {
    const double y = y_max * k / 4.0;
    svg << "<text x=\"" << left - 6 << "\" y=\"" << py(y) + 4 << "\" text-anchor=\"end\">"
        << number_text(100 * y, "%.0f") << " %</text>\n";
  }
  svg << "<line x1=\"" << left << "\" y1=\"" << py(0.1) << "\" x2=\"" << left + plot_w << "\" y2=\""
      << py(0.1) << "\" stroke=\"#888\" stroke-dasharray=\"4 3\"/>\n"
      << "<text x=\"" << left + plot_w - 4 << "\" y=\"" << py(0.1) - 4
      << "\" text-anchor=\"end\" fill=\"#888\">10 %</text>\n"
      << "<text x=\"" << left + plot_w / 2 << "\" y=\"" << height - 18
      << "\" text-anchor=\"middle\">speed-up against the faithful setting (log)</text>\n"
      << "<text transform=\"translate(18," << top + plot_h / 2
      << ") rotate(-90)\" text-anchor=\"middle\">largest relative error of the scene's "
         "metrics</text>\n";
  for (const Row& r : rows) {
    if (r.faithful || !std::isfinite(r.speedup) || !std::isfinite(r.worst_error)) continue;
    const std::string color = colors.count(r.shortcut) ? colors.at(r.shortcut) : "black";
    const double x = px(r.speedup), y = py(r.worst_error);
    if (r.scene == "splash")
      svg << "<circle cx=\"" << x << "\" cy=\"" << y << "\" r=\"5\" fill=\"" << color
          << "\"><title>";
    else
      svg << "<rect x=\"" << x - 5 << "\" y=\"" << y - 5 << "\" width=\"10\" height=\"10\" fill=\""
          << color << "\"><title>";
    svg << r.key << " = " << r.setting << " (" << r.scene << ")</title>"
        << (r.scene == "splash" ? "</circle>" : "</rect>") << "\n"
        << "<text x=\"" << x + 7 << "\" y=\"" << y - 6 << "\" font-size=\"10\">" << r.setting
        << "</text>\n";
  }
  double legend_y = top + 10;
  for (const auto& [name, color] : colors) {
    svg << "<rect x=\"" << left + plot_w + 15 << "\" y=\"" << legend_y - 9
        << "\" width=\"10\" height=\"10\" fill=\"" << color << "\"/><text x=\""
        << left + plot_w + 30 << "\" y=\"" << legend_y << "\">" << name << "</text>\n";
    legend_y += 18;
  }
  svg << "<text x=\"" << left + plot_w + 15 << "\" y=\"" << legend_y + 8
      << "\">circle: splash</text>\n<text x=\"" << left + plot_w + 15 << "\" y=\"" << legend_y + 26
      << "\">square: saltation</text>\n</svg>\n";
  std::ofstream(o.out / "speed_error.svg") << svg.str();
}

std::set<std::string> split(const std::string& list) {
  std::set<std::string> items;
  std::stringstream stream(list);
  std::string item;
  while (std::getline(stream, item, ','))
    if (!item.empty()) items.insert(item);
  return items;
}

// "20x10x12" -> {20, 10, 12} (<d>).
std::vector<double> parse_box(const std::string& text) {
  std::vector<double> box;
  std::stringstream stream(text);
  std::string item;
  while (std::getline(stream, item, 'x')) box.push_back(std::stod(item));
  if (box.size() != 3 || *std::min_element(box.begin(), box.end()) <= 0)
    throw std::invalid_argument("a box is LxWxH in mean diameters, e.g. 20x10x4");
  return box;
}

// Speed-up and relative error of every row of a group against its first (faithful) row.
void compare_with_the_faithful_row(std::vector<Row>& group) {
  const Row& ref = group.front();
  const bool ref_ok = (ref.run.status == "ok" || ref.run.status == "measured") &&
                      std::isfinite(ref.run.wall_seconds);
  for (Row& row : group) {
    const std::size_t n = row.run.metrics.size();
    row.relative_error.assign(n, NAN);
    row.relative_noise.assign(n, NAN);
    row.verdict = row.faithful ? "reference" : "undetermined";
    row.why = row.faithful ? "" : "no faithful run to compare with";
    if (!ref_ok || row.run.metrics.size() != ref.run.metrics.size()) continue;
    row.speedup = ref.run.wall_seconds / row.run.wall_seconds;
    int compared = 0, within = 0, outside = 0;
    bool no_error_bar = false;
    double widest = 0.0;  // largest 2 sigma among the undecided metrics
    row.worst_error = 0.0;
    for (std::size_t m = 0; m < n; ++m) {
      const double a = row.run.metrics[m].value, b = ref.run.metrics[m].value;
      const bool valid = row.run.metrics[m].valid && ref.run.metrics[m].valid;
      const double err = valid && b != 0.0 ? (a - b) / std::abs(b) : NAN;
      const double sa = row.run.metrics[m].stderr_, sb = ref.run.metrics[m].stderr_;
      row.relative_error[m] = err;
      row.relative_noise[m] = b != 0.0 ? std::hypot(sa, sb) / std::abs(b) : NAN;
      // Metrics that are no measurement in either run (a fit that did not converge)
      // are shown but do not decide.
      if (!std::isfinite(err)) continue;
      ++compared;
      row.worst_error = std::max(row.worst_error, std::abs(err));
      const double two_sigma = 2.0 * row.relative_noise[m];
      if (!std::isfinite(two_sigma)) {
        no_error_bar = true;
      } else if (std::abs(err) + two_sigma <= 0.1) {
        ++within;
      } else if (std::abs(err) - two_sigma > 0.1) {
        ++outside;
      } else {
        widest = std::max(widest, two_sigma);
      }
    }
    if (compared == 0) row.worst_error = NAN;
    if (row.faithful) continue;
    row.why.clear();
    if (outside > 0) {
      row.verdict = "outside";
    } else if (compared > 0 && within == compared) {
      row.verdict = "within";
    } else {
      row.verdict = "undetermined";
      if (compared == 0)
        row.why = "no fit converged";
      else if (no_error_bar)
        row.why = "a metric without a standard error";
      else
        row.why = "2 sigma up to " + number_text(100.0 * widest, "%.0f") + " %";
    }
    row.within_10_percent = row.verdict == "within";
  }
}

// The rows of a --saturated file: its reference first (the faithful row), then its rows.
std::vector<Row> measured_rows(const std::filesystem::path& file) {
  std::ifstream in(file);
  if (!in) throw std::invalid_argument("cannot read --saturated " + file.string());
  const json doc = json::parse(in);
  auto number = [](const json& j) { return j.is_number() ? j.get<double>() : NAN; };
  auto row_of = [&](const json& r, bool faithful) {
    Row row;
    row.shortcut = "bed_model";
    row.key = "bed_model";
    row.setting = r.at("setting").get<std::string>();
    row.scene = doc.at("scene").get<std::string>();
    row.faithful = faithful;
    row.run.status = "measured";
    row.run.reason = doc.at("source").get<std::string>();
    row.run.wall_seconds = number(r.at("wall_seconds"));
    for (const json& m : r.at("metrics"))
      row.run.metrics.push_back(
          {m.at("name").get<std::string>(), number(m.at("value")), number(m.at("stderr")), true});
    return row;
  };
  std::vector<Row> group = {row_of(doc.at("reference"), true)};
  for (const json& r : doc.at("rows")) group.push_back(row_of(r, false));
  compare_with_the_faithful_row(group);
  return group;
}

// The rows of an earlier report (--from), in its order, compared anew group by group (a
// group is a faithful row and the rows after it). Its command, mode and sizes become o's.
std::vector<Row> rows_of_report(const std::filesystem::path& file, Options& o,
                                std::string& command) {
  std::ifstream in(file);
  if (!in) throw std::invalid_argument("cannot read --from " + file.string());
  const json doc = json::parse(in);
  auto number = [](const json& j) { return j.is_number() ? j.get<double>() : NAN; };
  command = doc.at("command").get<std::string>();
  o.quick = doc.at("mode").get<std::string>() == "quick";
  o.realizations = doc.at("realizations").get<int>();
  o.threads = doc.at("threads").get<int>();
  std::vector<Row> rows, group;
  auto close_group = [&] {
    if (group.empty()) return;
    compare_with_the_faithful_row(group);
    for (Row& row : group) rows.push_back(std::move(row));
    group.clear();
  };
  for (const json& r : doc.at("rows")) {
    Row row;
    row.shortcut = r.at("shortcut").get<std::string>();
    row.key = r.at("key").get<std::string>();
    row.setting = r.at("setting").get<std::string>();
    row.scene = r.at("scene").get<std::string>();
    row.faithful = r.at("faithful").get<bool>();
    row.run.status = r.at("status").get<std::string>();
    row.run.reason = r.value("reason", "");
    row.run.wall_seconds = number(r.at("wall_seconds"));
    for (const json& m : r.at("metrics"))
      row.run.metrics.push_back({m.at("name").get<std::string>(), number(m.at("value")),
                                 number(m.at("stderr")), m.at("valid").get<bool>()});
    if (row.faithful) close_group();
    group.push_back(std::move(row));
  }
  close_group();
  return rows;
}

int usage(const char* message) {
  std::cerr << "speed_error_report: " << message << "\nRun with --help for the options.\n";
  return 2;
}

}  // namespace

int main(int argc, char** argv) {
  Options o;
  o.saltation_box = {40, 10, 6};
  std::string command = "speed_error_report";
  for (int i = 1; i < argc; ++i) command += std::string(" ") + argv[i];

  CLI::App app{"What each shortcut costs in accuracy and saves in time", "speed_error_report"};
  std::string cases, scenes, splash_box, saltation_box;
  app.add_flag("--quick", o.quick, "a small run: 1 realization, short runs, small boxes");
  app.add_option("--out", o.out, "folder for speed_error.{json,md,svg}")->capture_default_str();
  app.add_option("--cases", cases, "shortcuts to run, comma-separated (default all)");
  app.add_option("--scenes", scenes, "scenes to run: splash,saltation (default both)");
  auto* realizations = app.add_option("--realizations", o.realizations, "seeds per setting")
                           ->check(CLI::Range(1, 100000));
  app.add_option("--reps", o.reps, "timed repetitions of each run")->check(CLI::Range(1, 1000));
  app.add_option("--threads", o.threads, "OpenMP threads per run")->check(CLI::Range(1, 1024));
  auto* splash_duration =
      app.add_option("--splash-duration", o.splash_duration, "simulated seconds (splash)");
  auto* saltation_duration =
      app.add_option("--saltation-duration", o.saltation_duration, "simulated seconds (saltation)");
  auto* splash_box_option = app.add_option("--splash-box", splash_box, "LxWxH in <d>");
  auto* saltation_box_option = app.add_option("--saltation-box", saltation_box, "LxWxH in <d>");
  app.add_option("--saturated", o.saturated, "rows measured elsewhere (JSON)");
  app.add_option("--from", o.from, "re-derive the verdicts of this speed_error.json; runs nothing")
      ->check(CLI::ExistingFile);
  CLI11_PARSE(app, argc, argv);
  if (!o.from.empty()) {
    try {
      std::string original;
      const std::vector<Row> rows = rows_of_report(o.from, o, original);
      std::filesystem::create_directories(o.out);
      write_json(rows, o, original);
      write_markdown(rows, o, original);
      write_svg(rows, o);
    } catch (const std::exception& e) {
      return usage(e.what());
    }
    std::cout << "wrote " << (o.out / "speed_error.json").string() << ", .md, .svg\n";
    return 0;
  }
  try {
    // --quick sets the small run; options given beside it win.
    if (o.quick) {
      if (!realizations->count()) o.realizations = 1;
      if (!splash_duration->count()) o.splash_duration = 0.005;
      if (!saltation_duration->count()) o.saltation_duration = 0.002;
      if (!splash_box_option->count()) o.splash_box = {10, 10, 4};
      if (!saltation_box_option->count()) o.saltation_box = {12, 10, 4};
    }
    if (!cases.empty()) o.cases = split(cases);
    if (!scenes.empty()) o.scenes = split(scenes);
    if (!splash_box.empty()) o.splash_box = parse_box(splash_box);
    if (!saltation_box.empty()) o.saltation_box = parse_box(saltation_box);
  } catch (const std::exception& e) {
    return usage(e.what());
  }
  spdlog::set_level(spdlog::level::warn);
  std::filesystem::create_directories(o.out);

  std::map<std::string, Run> done;
  std::vector<Row> rows;
  for (const Shortcut& shortcut : shortcuts()) {
    if (!o.cases.count(shortcut.name)) continue;
    for (const std::string& scene : {std::string("splash"), std::string("saltation")}) {
      if (!o.scenes.count(scene) || !shortcut.scenes.count(scene)) continue;
      std::vector<Row> group;
      for (std::size_t k = 0; k < shortcut.settings.size(); ++k) {
        json doc = base_document(scene, o);
        doc.merge_patch(shortcut.settings[k].patch);
        // Identical jobs (a default shared by two shortcuts) are the same filled-in config.
        std::string id = doc.dump();
        try {
          id = saltus::solver::to_json(saltus::solver::job_config_from_json(doc)).dump();
        } catch (const ConfigError&) {
        }
        if (!done.count(id)) {
          std::cerr << shortcut.key << " = " << shortcut.settings[k].label << " (" << scene
                    << ") ..." << std::flush;
          done[id] = run_document(doc, o);
          std::cerr << " " << done[id].status << " " << number_text(done[id].wall_seconds)
                    << " s\n";
        }
        Row row;
        row.shortcut = shortcut.name;
        row.key = shortcut.key;
        row.setting = shortcut.settings[k].label;
        row.scene = scene;
        row.faithful = k == 0;
        row.run = done[id];
        group.push_back(row);
      }
      compare_with_the_faithful_row(group);
      for (Row& row : group) rows.push_back(std::move(row));
    }
  }
  if (!o.saturated.empty()) {
    try {
      for (Row& row : measured_rows(o.saturated)) rows.push_back(std::move(row));
    } catch (const std::exception& e) {
      return usage(e.what());
    }
  }
  write_json(rows, o, command);
  write_markdown(rows, o, command);
  write_svg(rows, o);
  std::cout << "wrote " << (o.out / "speed_error.json").string() << ", .md, .svg\n";
  return 0;
}
