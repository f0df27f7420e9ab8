#include "server/sweep_service.hpp"

#include <algorithm>
#include <chrono>
#include <cstdio>
#include <ctime>
#include <mutex>
#include <random>
#include <regex>

#include <spdlog/spdlog.h>

#include "solver/config/job_config.hpp"
#include "server/sweep_table.hpp"
#include "solver/config/job_config.hpp"
#include "solver/scenes/job_estimate.hpp"
#include "solver/fits/saturation_fit.hpp"
#include "storage/hdf5_result_reader.hpp"

namespace saltus::server {

using nlohmann::json;
using nlohmann::ordered_json;
using storage::JobState;
using storage::SweepRecord;

namespace {

std::string random_id(const char* prefix) {
  static std::mutex mutex;
  static std::random_device device;  // getrandom(2)
  std::lock_guard lock(mutex);
  std::uniform_int_distribution<unsigned> hex(0, 15);
  std::string id = prefix;
  for (int i = 0; i < 16; ++i) id += "0123456789abcdef"[hex(device)];
  return id;
}

std::string fmt_number(double x) {
  char buf[32];
  std::snprintf(buf, sizeof buf, "%g", x);
  return buf;
}

SweepProblem invalid(const std::string& detail, const json& errors) {
  return {422, "invalid-sweep", "Invalid sweep", detail, {{"errors", errors}}};
}

SweepProblem invalid_at(const std::string& path, const std::string& message) {
  return invalid(message, json::array({{{"path", path}, {"message", message}}}));
}

// "material.cohesion" -> "/material/cohesion".
std::string axis_pointer(const std::string& axis) {
  std::string p = "/" + axis;
  std::replace(p.begin(), p.end(), '.', '/');
  return p;
}

bool path_within(const std::string& path, const std::string& prefix) {
  return path == prefix || (path.size() > prefix.size() && path.compare(0, prefix.size(), prefix) == 0 &&
                            path[prefix.size()] == '/');
}

// Seconds since the epoch of an RFC 3339 UTC time of JobStore::now(); nullopt if empty.
std::optional<double> epoch_seconds(const std::string& t) {
  std::tm tm{};
  int ms = 0;
  if (t.size() < 19 ||
      std::sscanf(t.c_str(), "%4d-%2d-%2dT%2d:%2d:%2d.%3d", &tm.tm_year, &tm.tm_mon, &tm.tm_mday,
                  &tm.tm_hour, &tm.tm_min, &tm.tm_sec, &ms) < 6)
    return std::nullopt;
  tm.tm_year -= 1900;
  tm.tm_mon -= 1;
  return static_cast<double>(timegm(&tm)) + ms / 1000.0;
}

double now_seconds() {
  return std::chrono::duration<double>(std::chrono::system_clock::now().time_since_epoch()).count();
}

// At most `limit` samples of a series, every k-th and the last.
json downsample(const std::vector<double>& v, std::size_t limit = 200) {
  json out = json::array();
  if (v.empty()) return out;
  const std::size_t stride = std::max<std::size_t>(1, (v.size() + limit - 1) / limit);
  for (std::size_t i = 0; i < v.size(); i += stride) out.push_back(v[i]);
  if ((v.size() - 1) % stride != 0) out.push_back(v.back());
  return out;
}

// u_tau,0(t), Q(t), X(t) and the eq. (6) fit of one saltation child (docs/api.md
// /observables; solver/fits/saturation_fit.hpp).
json saltation_series(const std::filesystem::path& file, const json& summary, const json& config) {
  json s = json::object();
  try {
    storage::Hdf5ResultReader reader(file);
    const auto shear = reader.observable("surface_shear_velocity");
    const auto flux = reader.observable("mass_flux");
    s["time"] = downsample(flux.time);
    s["surface_shear_velocity"] = downsample(shear.value);
    s["mass_flux"] = downsample(flux.value);
    s["shear_velocity"] = config.value("/wind/shear_velocity"_json_pointer, 0.0);
    const auto names = reader.observable_names();
    if (std::find(names.begin(), names.end(), "cloud_velocity") != names.end()) {
      const auto vp = reader.observable("cloud_velocity");
      if (vp.size() == flux.size()) {
        const auto x = solver::transport_distance(flux.time, vp.value);
        s["transport_distance"] = downsample(x);
        const double qs = summary.value("saturated_mass_flux", 0.0);
        const double ls = summary.value("saturation_length", 0.0);
        const double x0 = summary.value("/fit/x0"_json_pointer, 0.0);
        if (ls > 0) {
          std::vector<double> fitted;
          for (double xi : x) fitted.push_back(solver::saturation_relaxation(xi, qs, x0, ls));
          s["fit_mass_flux"] = downsample(fitted);
        }
        s["fit"] = {{"saturated_mass_flux", qs}, {"saturation_length", ls}, {"x0", x0}};
      }
    }
  } catch (const std::exception& e) {
    s["error"] = std::string("result.h5 unreadable: ") + e.what();
  }
  return s;
}

}  // namespace

std::vector<solver::FieldError> validate_child_config(const json& doc) {
  return solver::parse_job_config(doc).problems;
}

bool valid_sweep_id(const std::string& id) {
  if (id.size() != 18 || id.compare(0, 2, "s_") != 0) return false;
  return std::all_of(id.begin() + 2, id.end(),
                     [](char c) { return (c >= '0' && c <= '9') || (c >= 'a' && c <= 'f'); });
}

SweepService::SweepService(storage::SweepStore& store, Backend& backend, SweepLimits limits,
                           ChildValidator validator)
    : store_(store), backend_(backend), limits_(limits), validator_(std::move(validator)) {}

std::variant<SweepPlan, SweepProblem> SweepService::plan(const std::string& body,
                                                         const std::string& owner) {
  ordered_json request;
  try {
    request = ordered_json::parse(body);
  } catch (const ordered_json::parse_error& e) {
    return SweepProblem{400, "invalid-json", "Bad Request",
                        std::string("the body is not JSON: ") + e.what(), json::object()};
  }
  if (!request.is_object()) return invalid_at("", "a sweep is an object with base and axes");
  for (const auto& [key, value] : request.items())
    if (key != "base" && key != "axes" && key != "zip" && key != "seeds" && key != "name")
      return invalid_at("/" + key, "unknown key " + key + " (base, axes, zip, seeds, name)");
  if (!request.contains("base") || !request["base"].is_object())
    return invalid_at("/base", "base must be a job config object");
  if (request.contains("name") && !request["name"].is_string())
    return invalid_at("/name", "must be a string");
  const bool zip = request.value("zip", false);
  if (request.contains("zip") && !request["zip"].is_boolean())
    return invalid_at("/zip", "must be true or false");
  std::int64_t seeds = 1;
  if (request.contains("seeds")) {
    if (!request["seeds"].is_number_integer() || request["seeds"].get<std::int64_t>() < 1 ||
        request["seeds"].get<std::int64_t>() > 1000)
      return invalid_at("/seeds", "must be an integer from 1 to 1000");
    seeds = request["seeds"].get<std::int64_t>();
  }
  if (!request.contains("axes") || !request["axes"].is_object() || request["axes"].empty())
    return invalid_at("/axes", "axes must be an object of one or more dotted config paths");

  static const std::regex axis_name(R"(^[A-Za-z_][A-Za-z0-9_]*(\.[A-Za-z_][A-Za-z0-9_]*)*$)");
  std::vector<std::string> names;
  std::vector<std::vector<json>> values;
  std::size_t points = zip ? 0 : 1;
  for (const auto& [name, list] : request["axes"].items()) {
    const std::string at = "/axes/" + name;
    if (!std::regex_match(name, axis_name))
      return invalid_at(at, "an axis is a dotted path into the job config, e.g. material.cohesion");
    if (name == "scene") return invalid_at(at, "a sweep runs one scene: scene is not an axis");
    if (!list.is_array() || list.empty())
      return invalid_at(at, "must be a non-empty array of values");
    names.push_back(name);
    values.emplace_back();
    for (const auto& v : list) values.back().push_back(json::parse(v.dump()));
    const std::size_t n = list.size();
    if (zip) {
      if (points != 0 && n != points)
        return invalid_at(at, "zip pairs the axes: every axis needs the same number of values (" +
                                  std::to_string(points) + ")");
      points = n;
    } else {
      if (n > static_cast<std::size_t>(limits_.max_points) ||
          points > static_cast<std::size_t>(limits_.max_points) / n + 1)
        points = static_cast<std::size_t>(limits_.max_points) + 1;
      else
        points *= n;
    }
  }
  auto limit_problem = [](const std::string& name, double value, double requested,
                          const std::string& path, const std::string& message) {
    return SweepProblem{422,
                        "limit-exceeded",
                        "Sweep over a limit",
                        message,
                        {{"limit", {{"name", name}, {"value", value}, {"requested", requested}}},
                         {"errors", json::array({{{"path", path}, {"message", message}}})}}};
  };
  if (points > static_cast<std::size_t>(limits_.max_points))
    return limit_problem("max_sweep_points", limits_.max_points, static_cast<double>(points), "/axes",
                         "the axes make more than max_sweep_points = " +
                             std::to_string(limits_.max_points) + " points");
  const double children = static_cast<double>(points) * static_cast<double>(seeds);
  if (children > static_cast<double>(limits_.max_children))
    return limit_problem("max_sweep_children", static_cast<double>(limits_.max_children), children,
                         "/seeds",
                         std::to_string(points) + " points x " + std::to_string(seeds) +
                             " seeds make " + fmt_number(children) +
                             " jobs, over max_sweep_children = " +
                             std::to_string(limits_.max_children));

  const json base = json::parse(request["base"].dump());
  // A calibration sweep named by the base: its succeeded children, by cohesion.
  std::string calibration_sweep;
  std::vector<std::pair<double, std::string>> calibrations;
  if (const auto p = "/splash_function/calibration_sweep"_json_pointer; base.contains(p)) {
    const json& ref = base[p];
    const std::string at = "/base/splash_function/calibration_sweep";
    if (!ref.is_string() || !valid_sweep_id(ref.get<std::string>()))
      return invalid_at(at, "must be a sweep id: s_ followed by 16 lowercase hex digits");
    calibration_sweep = ref.get<std::string>();
    const auto cal = store_.get(calibration_sweep);
    if (!cal) return invalid_at(at, "no sweep with id " + calibration_sweep);
    for (const auto& child : cal->children) {
      const auto status = backend_.poll(child.job_id);
      if (!status || status->state != JobState::kSucceeded) continue;
      const json config = json::parse(child.config_json);
      calibrations.emplace_back(config.value("/material/cohesion"_json_pointer, 0.0), child.job_id);
    }
    if (calibrations.empty())
      return invalid_at(at, calibration_sweep + " has no succeeded child yet");
  }

  SweepPlan plan;
  SweepRecord& record = plan.record;
  record.id = random_id("s_");
  record.owner = owner;
  record.created_at = storage::JobStore::now();
  record.request_json = request.dump();
  record.name = request.value("name", base.value("name", std::string("sweep")));
  json point_list = json::array();
  json errors = json::array();
  std::string scene;
  for (std::size_t p = 0; p < points && errors.size() < 20; ++p) {
    // Indices of this point's value on each axis (the first axis varies slowest).
    std::vector<std::size_t> index(names.size());
    std::size_t rest = p;
    for (std::size_t a = names.size(); a-- > 0;) {
      index[a] = zip ? p : rest % values[a].size();
      if (!zip) rest /= values[a].size();
    }
    json point = json::object();
    json doc = base;
    bool placed = true;
    for (std::size_t a = 0; a < names.size(); ++a) {
      const json& v = values[a][index[a]];
      point[names[a]] = v;
      try {
        doc[json::json_pointer(axis_pointer(names[a]))] = v;
      } catch (const json::exception&) {
        errors.push_back({{"path", "/axes/" + names[a]},
                          {"point", p},
                          {"message", "the path does not lead into an object of the config"}});
        placed = false;
      }
    }
    point_list.push_back(point);
    if (!placed) continue;
    const std::int64_t seed0 = doc.contains("seed") && doc["seed"].is_number_integer()
                                   ? doc["seed"].get<std::int64_t>()
                                   : 1;
    if (!calibration_sweep.empty()) {
      const double cohesion = doc.value("/material/cohesion"_json_pointer, 0.0);
      json ids = json::array();
      for (const auto& [c, id] : calibrations)
        if (c == cohesion) ids.push_back(id);
      doc["splash_function"].erase("calibration_sweep");
      if (ids.empty()) {
        errors.push_back({{"path", "/base/splash_function/calibration_sweep"},
                          {"point", p},
                          {"values", point},
                          {"message", calibration_sweep + " has no succeeded child with cohesion " +
                                          fmt_number(cohesion)}});
        continue;
      }
      doc["splash_function"]["calibration_jobs"] = ids;
    }
    for (std::int64_t r = 0; r < seeds; ++r) {
      json child = doc;
      if (seeds > 1 || child.contains("seed")) child["seed"] = seed0 + r;
      std::vector<solver::FieldError> problems = validator_ ? validator_(child) : validate_child_config(child);
      if (!problems.empty()) {
        for (const auto& fe : problems) {
          std::string path = "/base" + fe.path;
          for (std::size_t a = 0; a < names.size(); ++a)
            if (path_within(fe.path, axis_pointer(names[a])))
              path = "/axes/" + names[a] + "/" + std::to_string(index[a]);
          errors.push_back({{"path", path},
                            {"config_path", fe.path},
                            {"point", p},
                            {"values", point},
                            {"message", fe.message}});
        }
        break;  // the other replicates differ only by seed
      }
      const solver::JobConfig config = solver::job_config_from_json(child);
      const solver::JobEstimate estimate = solver::estimate_job(config);
      if (estimate.particles > limits_.max_job_particles ||
          estimate.particle_steps > limits_.max_job_particle_steps) {
        const bool particles = estimate.particles > limits_.max_job_particles;
        errors.push_back(
            {{"path", particles ? "/base/bed" : "/base/numerics/duration"},
             {"point", p},
             {"values", point},
             {"message", particles ? "needs about " + std::to_string(estimate.particles) +
                                         " particles, over max_particles = " +
                                         std::to_string(limits_.max_job_particles)
                                   : "needs about " + fmt_number(estimate.particle_steps) +
                                         " particle-steps, over max_particle_steps = " +
                                         fmt_number(limits_.max_job_particle_steps)}});
        break;
      }
      ChildJob job;
      job.id = random_id("j_");
      job.owner = owner;
      job.config = solver::to_json(config);
      job.particles = estimate.particles;
      job.particle_steps = estimate.particle_steps;
      if (scene.empty()) scene = job.config.value("scene", "");
      plan.particle_steps += estimate.particle_steps;
      record.children.push_back({static_cast<int>(p), static_cast<int>(r), job.id,
                                 job.config.dump()});
      plan.children.push_back(std::move(job));
    }
  }
  if (!errors.empty())
    return invalid(std::to_string(errors.size()) +
                       " problem(s) in the sweep's points; nothing was queued",
                   errors);
  if (plan.particle_steps > limits_.max_particle_steps)
    return limit_problem("max_sweep_particle_steps", limits_.max_particle_steps,
                         plan.particle_steps, "/axes",
                         "the sweep needs about " + fmt_number(plan.particle_steps) +
                             " particle-steps, over max_sweep_particle_steps = " +
                             fmt_number(limits_.max_particle_steps));
  record.scene = scene;
  record.points_json = point_list.dump();
  return plan;
}

SweepRecord SweepService::create(SweepPlan plan, const std::string& idempotency_scope) {
  plan.record.idempotency_scope = idempotency_scope;
  store_.create(plan.record);
  for (const ChildJob& child : plan.children) backend_.submit(child);
  store_.mark_children_queued(plan.record.id);
  spdlog::info("sweep {}: {} children queued on the {} backend", plan.record.id,
               plan.children.size(), backend_.name());
  return *store_.get(plan.record.id);
}

void SweepService::reconcile() {
  backend_.reconcile();
  for (const SweepRecord& sweep : store_.unqueued()) {
    int queued = 0;
    for (const auto& c : sweep.children) {
      if (backend_.poll(c.job_id)) continue;
      ChildJob job;
      job.id = c.job_id;
      job.owner = sweep.owner;
      job.config = json::parse(c.config_json);
      const solver::JobEstimate estimate =
          solver::estimate_job(solver::job_config_from_json(job.config));
      job.particles = estimate.particles;
      job.particle_steps = estimate.particle_steps;
      if (backend_.submit(job)) ++queued;
      if (sweep.cancel_requested) backend_.cancel(job.id);
    }
    store_.mark_children_queued(sweep.id);
    spdlog::info("sweep {}: reconciled after a restart, {} child(ren) queued now", sweep.id, queued);
  }
}

json SweepService::to_json(const SweepRecord& sweep) const {
  std::map<std::string, std::int64_t> counts;
  for (JobState s : storage::kAllJobStates) counts[storage::job_state_name(s)] = 0;
  counts["missing"] = 0;
  json children = json::array();
  double progress = 0.0;
  std::optional<double> first_start;
  bool all_terminal = true, any_started = false;
  for (const auto& c : sweep.children) {
    const auto status = backend_.poll(c.job_id);
    std::string state;
    if (status) {
      state = storage::job_state_name(status->state);
      progress += status->progress;
      all_terminal = all_terminal && storage::is_terminal(status->state);
      any_started = any_started || status->state != JobState::kQueued;
      if (const auto t = epoch_seconds(status->started_at))
        first_start = first_start ? std::min(*first_start, *t) : *t;
    } else if (sweep.children_queued) {
      state = "missing";  // deleted through DELETE /v1/jobs/{id}
      progress += 1.0;
    } else {
      state = "queued";
      all_terminal = false;
    }
    ++counts[state];
    children.push_back(
        {{"point", c.point}, {"replicate", c.replicate}, {"id", c.job_id}, {"state", state}});
  }
  const double n = static_cast<double>(std::max<std::size_t>(1, sweep.children.size()));
  progress /= n;
  std::string state;
  if (!all_terminal)
    state = sweep.cancel_requested ? "cancelling" : any_started ? "running" : "queued";
  else if (sweep.cancel_requested)
    state = "cancelled";
  else if (counts["failed"] > 0 || counts["missing"] > 0)
    state = "failed";
  else if (counts["cancelled"] > 0)
    state = "cancelled";
  else
    state = "succeeded";
  // ETA: the elapsed time since the first child started, scaled by what is left.
  json eta = nullptr;
  if (all_terminal) {
    eta = 0.0;
  } else if (first_start && progress > 0.0) {
    const double elapsed = std::max(0.0, now_seconds() - *first_start);
    eta = elapsed * (1.0 - progress) / progress;
  }
  const std::string self = "/v1/sweeps/" + sweep.id;
  const json request = json::parse(sweep.request_json);
  return {{"id", sweep.id},
          {"name", sweep.name},
          {"scene", sweep.scene},
          {"state", state},
          {"progress", progress},
          {"eta_seconds", eta},
          {"created_at", sweep.created_at},
          {"backend", backend_.name()},
          {"axes", request.value("axes", json::object())},
          {"zip", request.value("zip", false)},
          {"seeds", request.value("seeds", 1)},
          {"points", json::parse(sweep.points_json)},
          {"counts", counts},
          {"children", children},
          {"links", {{"self", self}, {"table", self + "/table"}, {"cancel", self + "/cancel"}}}};
}

json SweepService::table(const SweepRecord& sweep) const {
  const json request = json::parse(sweep.request_json);
  const json points = json::parse(sweep.points_json);
  // The axes in the order given: request_json was written from an ordered_json, while
  // json sorts keys.
  const ordered_json ordered = ordered_json::parse(sweep.request_json);
  std::vector<std::string> axis_names;
  for (const auto& [name, list] : ordered["axes"].items()) axis_names.push_back(name);
  const std::int64_t seeds = request.value("seeds", 1);
  std::vector<PointResults> results(points.size());
  for (std::size_t p = 0; p < points.size(); ++p) {
    results[p].axes = points[p];
    results[p].expected = static_cast<int>(seeds);
  }
  std::vector<json> histogram(points.size());
  for (const auto& c : sweep.children) {
    if (c.point < 0 || static_cast<std::size_t>(c.point) >= points.size()) continue;
    PointResults& point = results[static_cast<std::size_t>(c.point)];
    if (point.config.is_null()) point.config = json::parse(c.config_json, nullptr, false);
    auto summary = backend_.summary(c.job_id);
    if (!summary) continue;
    point.summaries.push_back(*summary);
    // Splash: the V_s/V_i histogram summed over replicates (Fig. 3).
    if (const auto h = summary->find("splash_speed_histogram");
        h != summary->end() && h->is_object() && h->contains("edges") && h->contains("counts")) {
      json& sum = histogram[static_cast<std::size_t>(c.point)];
      if (sum.is_null()) {
        sum = *h;
      } else if (sum["edges"] == (*h)["edges"] && sum["counts"].size() == (*h)["counts"].size()) {
        for (std::size_t i = 0; i < sum["counts"].size(); ++i)
          sum["counts"][i] = sum["counts"][i].get<double>() + (*h)["counts"][i].get<double>();
      }
    }
    // Saltation: u_tau,0(t), Q(t) and the eq. (6) fit of each replicate (Figs. 4a, 5a).
    if (summary->value("scene", "") == "saltation") {
      const auto file = backend_.result_file(c.job_id);
      if (!file.empty()) {
        json s = saltation_series(file, *summary, json::parse(c.config_json));
        s["replicate"] = c.replicate;
        s["job_id"] = c.job_id;
        if (!point.series.contains("saltation")) point.series["saltation"] = json::array();
        point.series["saltation"].push_back(s);
      }
    }
  }
  for (std::size_t p = 0; p < points.size(); ++p)
    if (!histogram[p].is_null()) results[p].series["splash_speed_histogram"] = histogram[p];
  json table = aggregate_table(axis_names, results);
  const json status = to_json(sweep);
  table["sweep_id"] = sweep.id;
  table["scene"] = sweep.scene;
  table["state"] = status["state"];
  table["counts"] = status["counts"];
  if (!table["complete"].get<bool>())
    table["note"] = "partial: rows aggregate the replicates that have succeeded so far";
  return table;
}

bool SweepService::cancel(const SweepRecord& sweep) {
  std::vector<std::string> open;
  for (const auto& c : sweep.children) {
    const auto status = backend_.poll(c.job_id);
    if (!status ? !sweep.children_queued : !storage::is_terminal(status->state))
      open.push_back(c.job_id);
  }
  if (open.empty()) return false;  // every child had ended: nothing changes
  store_.request_cancel(sweep.id);
  for (const auto& id : open) backend_.cancel(id);
  return true;
}

bool SweepService::remove(const SweepRecord& sweep) {
  for (const auto& c : sweep.children) {
    const auto status = backend_.poll(c.job_id);
    if (status && !storage::is_terminal(status->state)) return false;
  }
  for (const auto& c : sweep.children) backend_.remove(c.job_id);
  store_.remove(sweep.id);
  return true;
}

}  // namespace saltus::server
