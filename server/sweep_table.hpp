// The aggregate of a sweep (GET /v1/sweeps/{id}/table, docs/sweeps.md "Table"): pure
// functions of the children's summaries, independent of the backend that ran them.
//
// - One row per point: the axis values, then for every numeric leaf of the scene's summary
//   (docs/api.md "Summary"; nested keys joined with '.', e.g. `splashed_count.mean`,
//   `threshold_ratio.shao_lu`) the mean, the standard error (s/sqrt(n), null for n < 2) and
//   the count n over the point's succeeded replicates (solver/fits/statistics.hpp).
// - Trends over each axis with numeric values, within each group of points that share the
//   other axes' values (docs/validation.md, claims P1-P5 compare one series at a time): Spearman's
//   ρ of the point means against the axis, its two-sided p-value (exact by enumerating the
//   permutations for n <= 6, else the normal approximation z = ρ sqrt(n - 1)), and a
//   least-squares fit of log y against log x over the points with x, y > 0 (exponent,
//   prefactor, R²; claim P12 asks for R² > 0.9).
// - An axis value that the point's config overrides (shown_axes) shows what overrides it,
//   and the row lists it under `overridden`; such a value is not numeric, so no trend uses it.
// - `complete` is false while some child has not succeeded; rows then aggregate the
//   replicates that have.
#pragma once

#include <string>
#include <vector>

#include <nlohmann/json.hpp>

namespace saltus::server {

struct PointResults {
  nlohmann::json axes = nlohmann::json::object();  // axis name -> value
  std::vector<nlohmann::json> summaries;           // of the succeeded replicates
  int expected = 0;                                // replicates asked for
  nlohmann::json series = nlohmann::json::object();  // per-point series for figures
  nlohmann::json config;  // a child's validated config (null: unknown), for shown_axes
};

// A point's axes as its row shows them. An axis whose config key another key of the point's
// config overrides shows that key's value instead, and `overridden` (an object, filled in)
// gets {"value": the axis value asked for, "by": the overriding key}: wind.shear_velocity
// under a wind.schedule, which the run follows instead (docs/model.md, "The wind schedule").
nlohmann::json shown_axes(const PointResults& point, nlohmann::json& overridden);

// Numeric leaves of a summary document, flattened to "a.b" keys (arrays, strings,
// booleans, nulls and job_id skipped).
std::vector<std::pair<std::string, double>> numeric_leaves(const nlohmann::json& summary);

// Two-sided p-value of Spearman's rho for n pairs of distinct ranks (see the file comment).
double spearman_p_value(double rho, std::size_t n);

// The table document: {"axes", "keys", "rows", "trends", "complete"} (docs/sweeps.md).
nlohmann::json aggregate_table(const std::vector<std::string>& axis_names,
                               const std::vector<PointResults>& points);

// The rows of a table as CSV (RFC 4180): point, the axes, succeeded, expected, then
// <key>.mean, <key>.stderr, <key>.count for every key; empty cells for null.
std::string table_csv(const nlohmann::json& table);

}  // namespace saltus::server
