#include "server/sweep_table.hpp"

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <map>
#include <mutex>
#include <numeric>

#include "solver/fits/statistics.hpp"

namespace saltus::server {

using nlohmann::json;

namespace {

void flatten(const json& node, const std::string& prefix,
             std::vector<std::pair<std::string, double>>& out) {
  if (node.is_object()) {
    for (const auto& [k, v] : node.items()) {
      if (prefix.empty() && k == "job_id") continue;
      flatten(v, prefix.empty() ? k : prefix + "." + k, out);
    }
  } else if (node.is_number()) {
    const double x = node.get<double>();
    if (std::isfinite(x)) out.emplace_back(prefix, x);
  }
}

// Spearman's rho of every permutation of n distinct ranks (n <= 6), computed once per n.
const std::vector<double>& permutation_rhos(std::size_t n) {
  static std::mutex mutex;
  static std::map<std::size_t, std::vector<double>> cache;
  std::lock_guard lock(mutex);
  auto& rhos = cache[n];
  if (rhos.empty()) {
    std::vector<double> x(n), y(n);
    std::iota(x.begin(), x.end(), 1.0);
    std::iota(y.begin(), y.end(), 1.0);
    do {
      rhos.push_back(solver::spearman_rank_correlation(x, y).value_or(0.0));
    } while (std::next_permutation(y.begin(), y.end()));
  }
  return rhos;
}

// Least squares of log y on log x: {exponent, prefactor, r_squared, n}, or null.
json power_law_fit(const std::vector<double>& x, const std::vector<double>& y) {
  std::vector<double> lx, ly;
  for (std::size_t i = 0; i < x.size(); ++i)
    if (x[i] > 0 && y[i] > 0) {
      lx.push_back(std::log(x[i]));
      ly.push_back(std::log(y[i]));
    }
  const std::size_t n = lx.size();
  if (n < 3) return nullptr;
  const double mx = std::accumulate(lx.begin(), lx.end(), 0.0) / static_cast<double>(n);
  const double my = std::accumulate(ly.begin(), ly.end(), 0.0) / static_cast<double>(n);
  double sxx = 0, sxy = 0, syy = 0;
  for (std::size_t i = 0; i < n; ++i) {
    sxx += (lx[i] - mx) * (lx[i] - mx);
    sxy += (lx[i] - mx) * (ly[i] - my);
    syy += (ly[i] - my) * (ly[i] - my);
  }
  if (sxx <= 0) return nullptr;
  const double b = sxy / sxx;
  const double a = my - b * mx;
  const double r2 = syy > 0 ? (sxy * sxy) / (sxx * syy) : 1.0;
  return {{"exponent", b}, {"prefactor", std::exp(a)}, {"r_squared", r2}, {"n", n}};
}

std::string csv_number(const json& v) {
  if (v.is_null()) return "";
  if (v.is_number_integer()) return std::to_string(v.get<long long>());
  if (v.is_number()) {
    char buf[40];
    std::snprintf(buf, sizeof buf, "%.17g", v.get<double>());
    return buf;
  }
  if (v.is_boolean()) return v.get<bool>() ? "true" : "false";
  std::string text = v.is_string() ? v.get<std::string>() : v.dump();
  if (text.find_first_of(",\"\r\n") == std::string::npos) return text;
  std::string quoted(1, '"');
  for (char c : text) {
    quoted += c;
    if (c == '"') quoted += c;
  }
  quoted += '"';
  return quoted;
}

// Config keys (dotted, as axes name them) that make another one moot when set (not null).
struct AxisOverride {
  const char* axis;
  const char* by;
};
constexpr AxisOverride kAxisOverrides[] = {{"wind.shear_velocity", "wind.schedule"}};

json::json_pointer config_pointer(const std::string& dotted) {
  std::string pointer = "/" + dotted;
  std::replace(pointer.begin(), pointer.end(), '.', '/');
  return json::json_pointer(pointer);
}

}  // namespace

json shown_axes(const PointResults& point, json& overridden) {
  json shown = point.axes;
  if (!point.config.is_object()) return shown;
  for (const AxisOverride& o : kAxisOverrides) {
    if (!shown.contains(o.axis)) continue;
    const json::json_pointer by = config_pointer(o.by);
    if (!point.config.contains(by) || point.config.at(by).is_null()) continue;
    overridden[o.axis] = {{"value", shown[o.axis]}, {"by", o.by}};
    shown[o.axis] = point.config.at(by);
  }
  return shown;
}

std::vector<std::pair<std::string, double>> numeric_leaves(const json& summary) {
  std::vector<std::pair<std::string, double>> out;
  flatten(summary, "", out);
  return out;
}

double spearman_p_value(double rho, std::size_t n) {
  if (n < 3) return 1.0;
  if (n <= 6) {
    const auto& rhos = permutation_rhos(n);
    const double bar = std::abs(rho) - 1e-12;
    const auto hits = std::count_if(rhos.begin(), rhos.end(),
                                    [&](double r) { return std::abs(r) >= bar; });
    return static_cast<double>(hits) / static_cast<double>(rhos.size());
  }
  const double z = std::abs(rho) * std::sqrt(static_cast<double>(n) - 1.0);
  return std::erfc(z / std::sqrt(2.0));
}

json aggregate_table(const std::vector<std::string>& axis_names,
                     const std::vector<PointResults>& points) {
  std::vector<std::string> keys;  // first-seen order across points
  std::vector<std::map<std::string, std::vector<double>>> values(points.size());
  for (std::size_t p = 0; p < points.size(); ++p)
    for (const json& summary : points[p].summaries)
      for (const auto& [key, x] : numeric_leaves(summary)) {
        if (std::find(keys.begin(), keys.end(), key) == keys.end()) keys.push_back(key);
        values[p][key].push_back(x);
      }

  bool complete = true;
  json rows = json::array();
  std::vector<std::map<std::string, double>> means(points.size());
  std::vector<json> axes(points.size());
  for (std::size_t p = 0; p < points.size(); ++p) {
    const PointResults& point = points[p];
    json overridden = json::object();
    axes[p] = shown_axes(point, overridden);
    const int succeeded = static_cast<int>(point.summaries.size());
    complete = complete && succeeded >= point.expected;
    json cells = json::object();
    for (const std::string& key : keys) {
      const auto it = values[p].find(key);
      if (it == values[p].end()) {
        cells[key] = {{"mean", nullptr}, {"stderr", nullptr}, {"count", 0}};
        continue;
      }
      const auto m = solver::mean_and_standard_error(it->second);
      means[p][key] = m.mean;
      cells[key] = {{"mean", m.mean},
                    {"stderr", m.count >= 2 ? json(m.standard_error) : json(nullptr)},
                    {"count", m.count}};
    }
    rows.push_back({{"point", p},
                    {"axes", axes[p]},
                    {"succeeded", succeeded},
                    {"expected", point.expected},
                    {"values", cells},
                    {"series", point.series}});
    if (!overridden.empty()) rows.back()["overridden"] = overridden;
  }

  json trends = json::array();
  for (const std::string& axis : axis_names) {
    // Groups of points sharing the other axes' values, in first-seen order.
    std::vector<std::pair<json, std::vector<std::size_t>>> groups;
    for (std::size_t p = 0; p < points.size(); ++p) {
      const json& ax = axes[p];
      if (!ax.contains(axis) || !ax[axis].is_number()) continue;
      json fixed = ax;
      fixed.erase(axis);
      auto g = std::find_if(groups.begin(), groups.end(),
                            [&](const auto& e) { return e.first == fixed; });
      if (g == groups.end()) groups.push_back({fixed, {p}});
      else g->second.push_back(p);
    }
    for (const auto& [fixed, members] : groups) {
      if (members.size() < 3) continue;
      for (const std::string& key : keys) {
        std::vector<double> x, y;
        for (std::size_t p : members) {
          const auto it = means[p].find(key);
          if (it == means[p].end()) continue;
          x.push_back(axes[p][axis].get<double>());
          y.push_back(it->second);
        }
        if (x.size() < 3) continue;
        const auto rho = solver::spearman_rank_correlation(x, y);
        const json fit = power_law_fit(x, y);
        if (!rho && fit.is_null()) continue;
        trends.push_back({{"axis", axis},
                          {"key", key},
                          {"fixed", fixed},
                          {"n", x.size()},
                          {"spearman_rho", rho ? json(*rho) : json(nullptr)},
                          {"spearman_p", rho ? json(spearman_p_value(*rho, x.size())) : json(nullptr)},
                          {"power_law", fit}});
      }
    }
  }
  return {{"axes", axis_names}, {"keys", keys}, {"complete", complete},
          {"rows", rows},       {"trends", trends}};
}

std::string table_csv(const json& table) {
  std::string out;
  bool first = true;
  const auto cell = [&](const json& v) {
    if (!first) out += ',';
    first = false;
    out += csv_number(v);
  };
  const auto end_line = [&] {
    out += "\r\n";
    first = true;
  };
  cell("point");
  for (const auto& axis : table.at("axes")) cell(axis);
  cell("succeeded");
  cell("expected");
  for (const auto& key : table.at("keys")) {
    const std::string k = key.get<std::string>();
    for (const char* part : {".mean", ".stderr", ".count"}) cell(k + part);
  }
  end_line();
  for (const auto& row : table.at("rows")) {
    cell(row.at("point"));
    for (const auto& axis : table.at("axes"))
      cell(row.at("axes").value(axis.get<std::string>(), json(nullptr)));
    cell(row.at("succeeded"));
    cell(row.at("expected"));
    for (const auto& key : table.at("keys")) {
      const json& c = row.at("values").at(key.get<std::string>());
      cell(c.at("mean"));
      cell(c.at("stderr"));
      cell(c.at("count"));
    }
    end_line();
  }
  return out;
}

}  // namespace saltus::server
