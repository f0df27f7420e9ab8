#include "solver/config/job_config.hpp"

#include <algorithm>
#include <cmath>
#include <set>

#include <nlohmann/json.hpp>

#include "solver/core/errors.hpp"
#include "solver/config/job_config_schema.hpp"
#include "solver/config/preflight.hpp"
#include "solver/config/scene_registry.hpp"
#include "solver/splash/splash_function.hpp"
#include "solver/config/time_step.hpp"

namespace saltus::solver {

using nlohmann::json;

const char* scene_name(Scene scene) { return scene_row(scene).name; }

namespace {

const char* closure_name(WindClosure c) {
  return c == WindClosure::kLinear ? "linear" : "mixing_length";
}
const char* bed_model_name(BedModel m) {
  return m == BedModel::kDem ? "dem" : "splash_function";
}
const char* target_name(CollisionTarget t) {
  return t == CollisionTarget::kParticle ? "particle" : "wall";
}
const char* bottom_name(BedBottom b) {
  return b == BedBottom::kFixedLayer ? "fixed_layer" : "wall";
}
const char* surface_name(BedTop s) {
  return s == BedTop::kDeposited ? "deposited" : "levelled";
}

// Reads the fields of one JSON object into typed values. It runs after the schema has
// passed (types and ranges are the schema's), so it only converts; a key that the schema
// allows but nobody here reads is reported, since the schema and the reader then disagree.
class ObjectReader {
 public:
  ObjectReader(const json& object, std::string path, FieldErrors& errors)
      : object_(object), path_(std::move(path)), errors_(errors) {}
  ~ObjectReader() {
    for (const auto& [key, value] : object_.items()) {
      if (!known_.count(key))
        errors_.add(path_ + "/" + key, "is in the schema but not read by this build's solver");
    }
  }
  ObjectReader(const ObjectReader&) = delete;
  ObjectReader& operator=(const ObjectReader&) = delete;

  const json* find(const std::string& key) {
    known_.insert(key);
    auto it = object_.find(key);
    return it == object_.end() ? nullptr : &*it;
  }
  std::string path(const std::string& key) const { return path_ + "/" + key; }

  void number(const std::string& key, double& out) {
    if (const json* v = find(key)) out = v->get<double>();
  }
  void integer(const std::string& key, int& out) {
    if (const json* v = find(key)) out = v->get<int>();
  }
  void boolean(const std::string& key, bool& out) {
    if (const json* v = find(key)) out = v->get<bool>();
  }
  void numbers(const std::string& key, std::vector<double>& out) {
    if (const json* v = find(key)) out = v->get<std::vector<double>>();
  }
  template <class Enum, std::size_t N>
  void choice(const std::string& key, Enum& out, const std::pair<const char*, Enum> (&options)[N]) {
    const json* v = find(key);
    if (!v) return;
    for (const auto& [name, value] : options) {
      if (v->get<std::string>() == name) {
        out = value;
        return;
      }
    }
    errors_.add(path(key), "is in the schema's enum but not read by this build's solver");
  }

  static std::string fmt(double x) {
    char buf[32];
    std::snprintf(buf, sizeof buf, "%g", x);
    return buf;
  }

 private:
  const json& object_;
  std::string path_;
  FieldErrors& errors_;
  std::set<std::string> known_;
};

void read_material(ObjectReader& r, MaterialConfig& m) {
  r.number("density", m.density);
  r.number("diameter_mean", m.diameter_mean);
  r.number("diameter_std", m.diameter_std);
  r.number("youngs_modulus", m.youngs_modulus);
  r.number("stiffness_ratio", m.stiffness_ratio);
  r.number("friction", m.friction);
  r.number("restitution", m.restitution);
  r.number("cohesion", m.cohesion);
  r.number("bond_radius_ratio", m.bond_radius_ratio);
}

}  // namespace

JobConfig default_job_config(Scene scene) {
  JobConfig c;
  c.scene = scene;
  const SceneRow& row = scene_row(scene);
  row.set_defaults(c);
  if (row.bed_box.length > 0.0) {
    const double d = c.material.diameter_mean;
    c.bed.length = row.bed_box.length * d;
    c.bed.width = row.bed_box.width * d;
    c.bed.height = row.bed_box.height * d;
  }
  return c;
}

namespace {

// The document's values over the scene's defaults. The schema has passed.
JobConfig read_document(const json& document, FieldErrors& errors) {
  const SceneRow* scene = find_scene(document["scene"].get<std::string>());
  if (!scene) {
    errors.add("/scene", "must be one of " + scene_names());
    return {};
  }
  JobConfig c = default_job_config(scene->scene);
  ObjectReader r(document, "", errors);
  r.find("scene");
  if (const json* v = r.find("name")) c.name = v->get<std::string>();
  if (const json* v = r.find("seed")) c.seed = v->get<std::uint64_t>();
  r.number("gravity", c.gravity);
  r.integer("realizations", c.realizations);
  r.choice("bed_model", c.bed_model,
           {std::pair{"dem", BedModel::kDem},
            std::pair{"splash_function", BedModel::kSplashFunction}});

  // Without an explicit calibration.beds a calibration of fewer impacts a point than the
  // default beds uses one bed per impact.
  const json* calibration = r.find("calibration");
  if (!(calibration && calibration->contains("beds")))
    c.calibration.beds = std::min(c.calibration.beds, std::max(1, c.realizations));
  if (calibration) {
    ObjectReader k(*calibration, "/calibration", errors);
    k.numbers("speeds", c.calibration.speeds);
    k.numbers("angles_deg", c.calibration.angles_deg);
    k.number("liftoff_height", c.calibration.liftoff_height);
    k.integer("beds", c.calibration.beds);
    k.choice("impact_points", c.calibration.impact_points,
             {std::pair{"common", ImpactPoints::kCommon},
              std::pair{"independent", ImpactPoints::kIndependent}});
    k.integer("wear_impacts", c.calibration.wear_impacts);
    k.number("wear_speed", c.calibration.wear_speed);
    k.number("wear_angle_deg", c.calibration.wear_angle_deg);
  }
  if (const json* v = r.find("splash_function")) {
    ObjectReader f(*v, "/splash_function", errors);
    if (const json* t = f.find("calibration"); t && !t->is_null()) {
      try {
        c.splash_function.calibration = std::make_shared<const SplashCalibration>(
            splash_calibration_from_json(*t, "/splash_function/calibration"));
      } catch (const ConfigError& e) {
        for (const auto& fe : e.errors()) errors.add(fe.path, fe.message);
      }
    }
    // The daemon replaces calibration_jobs by the table itself (server/http_api.cpp); a
    // config that still names them is run without a daemon.
    if (f.find("calibration_jobs"))
      errors.add("/splash_function/calibration_jobs",
                 "names jobs of a daemon, which embeds their table when it takes the job; "
                 "without a daemon embed the table as splash_function.calibration (saltus "
                 "merge-calibrations pools the summaries of several)");
    f.boolean("airborne_collisions", c.splash_function.airborne_collisions);
    f.integer("uncertainty_tables", c.splash_function.uncertainty_tables);
  }
  if (const json* v = r.find("material")) {
    ObjectReader m(*v, "/material", errors);
    read_material(m, c.material);
  }
  if (const json* v = r.find("bed")) {
    ObjectReader b(*v, "/bed", errors);
    b.number("length", c.bed.length);
    b.number("width", c.bed.width);
    b.number("height", c.bed.height);
    b.number("porosity", c.bed.porosity);
    b.choice("bottom", c.bed.bottom,
             {std::pair{"fixed_layer", BedBottom::kFixedLayer}, std::pair{"wall", BedBottom::kWall}});
    b.choice("surface", c.bed.surface,
             {std::pair{"deposited", BedTop::kDeposited},
              std::pair{"levelled", BedTop::kLevelled}});
  }
  if (const json* v = r.find("impactor")) {
    ObjectReader i(*v, "/impactor", errors);
    i.number("speed", c.impactor.speed);
    i.number("angle_deg", c.impactor.angle_deg);
    i.number("diameter", c.impactor.diameter);
    i.number("spin_ratio", c.impactor.spin_ratio);
  }
  if (const json* v = r.find("collision")) {
    ObjectReader i(*v, "/collision", errors);
    i.number("speed", c.collision.speed);
    i.number("angle_deg", c.collision.angle_deg);
    i.choice("target", c.collision.target,
             {std::pair{"particle", CollisionTarget::kParticle},
              std::pair{"wall", CollisionTarget::kWall}});
  }
  if (const json* v = r.find("wind")) {
    ObjectReader w(*v, "/wind", errors);
    w.number("shear_velocity", c.wind.shear_velocity);
    w.number("air_density", c.wind.air_density);
    w.number("air_viscosity", c.wind.air_viscosity);
    w.boolean("turbulence", c.wind.turbulence);
    w.choice("closure", c.wind.closure,
             {std::pair{"linear", WindClosure::kLinear},
              std::pair{"mixing_length", WindClosure::kMixingLength}});
    if (const json* k = w.find("schedule"); k && !k->is_null()) {
      c.wind.schedule.clear();
      for (const json& knot : *k)
        c.wind.schedule.push_back(
            {knot.at("time").get<double>(), knot.at("shear_velocity").get<double>()});
    }
  }
  if (const json* v = r.find("numerics")) {
    ObjectReader n(*v, "/numerics", errors);
    if (const json* t = n.find("time_step")) {
      if (t->is_null())
        c.numerics.time_step.reset();
      else
        c.numerics.time_step = t->get<double>();
    }
    n.integer("contact_steps", c.numerics.contact_steps);
    n.number("duration", c.numerics.duration);
    n.number("output_interval", c.numerics.output_interval);
    n.number("wind_interval", c.numerics.wind_interval);
    n.number("checkpoint_interval", c.numerics.checkpoint_interval);
    n.integer("threads", c.numerics.threads);
    n.boolean("active_set", c.numerics.active_set);
    n.boolean("multirate", c.numerics.multirate);
    n.integer("multirate_max_ratio", c.numerics.multirate_max_ratio);
  }
  if (const json* v = r.find("output")) {
    ObjectReader o(*v, "/output", errors);
    o.boolean("snapshots", c.output.snapshots);
    o.number("snapshot_interval", c.output.snapshot_interval);
    o.boolean("splash_table", c.output.splash_table);
  }
  // The default box follows the user's grains: every length the document does not give is
  // the scene's multiple of material.diameter_mean (PAPER §3, §4 state the boxes in <d>).
  if (scene->bed_box.length > 0.0) {
    const json* bed = document.contains("bed") ? &document["bed"] : nullptr;
    const auto given = [&](const char* key) { return bed && bed->contains(key); };
    const double d = c.material.diameter_mean;
    if (!given("length")) c.bed.length = scene->bed_box.length * d;
    if (!given("width")) c.bed.width = scene->bed_box.width * d;
    if (!given("height")) c.bed.height = scene->bed_box.height * d;
  }
  return c;
}

}  // namespace

JobConfigParse parse_job_config(const json& document) {
  JobConfigParse result;
  result.problems = job_config_schema_problems(document);
  if (!result.problems.empty()) return result;
  FieldErrors errors;
  JobConfig config = read_document(document, errors);
  try {
    errors.throw_if_any();
    validate(config);
  } catch (const ConfigError& e) {
    result.problems = e.errors();
    return result;
  }
  result.config = std::move(config);
  return result;
}

JobConfig job_config_from_json(const json& document) {
  JobConfigParse parsed = parse_job_config(document);
  if (!parsed.problems.empty()) throw ConfigError(std::move(parsed.problems));
  return std::move(*parsed.config);
}

void validate(const JobConfig& c) {
  FieldErrors errors;
  const auto& m = c.material;
  if (c.bed_model == BedModel::kSplashFunction && c.scene != Scene::kSaltation)
    errors.add("/bed_model", "splash_function applies to the saltation scene only; use dem");
  if (c.bed_model == BedModel::kSplashFunction && !c.splash_function.calibration &&
      m.cohesion > 0.0)
    errors.add("/splash_function/calibration",
               "is required for a cohesive bed (material.cohesion > 0): the Kok & Renno (2009) "
               "fallback describes loose beds only; embed the calibration of a "
               "splash_calibration job on this material");
  if (c.output.splash_table && (c.scene != Scene::kSaltation || c.bed_model != BedModel::kDem))
    errors.add("/output/splash_table",
               "records the DEM bed's impacts: only for the saltation scene with bed_model dem");
  if (c.splash_function.uncertainty_tables > 0 && c.bed_model != BedModel::kSplashFunction)
    errors.add("/splash_function/uncertainty_tables",
               "is only used with bed_model splash_function; set it to 0 or set the bed model");
  else if (c.splash_function.uncertainty_tables > 0 && !c.splash_function.calibration)
    errors.add("/splash_function/uncertainty_tables",
               "needs splash_function.calibration: the runs resample its table (the Kok & Renno "
               "fallback has none); set it to 0 or embed a calibration");
  if (c.splash_function.calibration) {
    const SplashCalibration& table = *c.splash_function.calibration;
    if (table.impacts.empty())
      errors.add("/splash_function/calibration/impacts", "must contain at least one impact");
    if (c.bed_model != BedModel::kSplashFunction)
      errors.add("/splash_function/calibration",
                 "is only used with bed_model splash_function; remove it or set the bed model");
    if (std::abs(table.gravity - c.gravity) > 1e-6 * std::max(1.0, c.gravity))
      errors.add("/splash_function/calibration/gravity",
                 "must equal the job's gravity " + ObjectReader::fmt(c.gravity) +
                     " (the table was measured under " + ObjectReader::fmt(table.gravity) + ")");
    // The table must describe this bed: same grains, and cohesive exactly when the job is
    // (docs/model.md §10.4: calibrated at the same fragmentation number).
    for (std::size_t k = 0; k < table.impacts.size(); ++k) {
      const SplashImpactRecord& row = table.impacts[k];
      const std::string at = "/splash_function/calibration/impacts/" + std::to_string(k);
      if (std::abs(row.mean_diameter - m.diameter_mean) > 0.05 * m.diameter_mean) {
        errors.add(at + "/mean_diameter",
                   "must be within 5 % of material.diameter_mean (the table is for another bed)");
        break;
      }
      if (std::isfinite(row.fragmentation_number) != (m.cohesion > 0.0)) {
        errors.add(at + "/fragmentation_number",
                   m.cohesion > 0.0 ? "is null (a loose bed) but material.cohesion > 0"
                                    : "is finite (a cohesive bed) but material.cohesion is 0");
        break;
      }
    }
  }
  // wind.schedule: u*(t) is piecewise-linear between knots of strictly increasing time
  // (docs/model.md, "The wind schedule"); only the saltation scene has a wind that drives it.
  if (!c.wind.schedule.empty()) {
    if (c.scene != Scene::kSaltation)
      errors.add("/wind/schedule", std::string("is only used by scene saltation, not ") +
                                       scene_name(c.scene) + "; remove it or set it to null");
    for (std::size_t k = 1; k < c.wind.schedule.size(); ++k) {
      if (!(c.wind.schedule[k].time > c.wind.schedule[k - 1].time))
        errors.add("/wind/schedule/" + std::to_string(k) + "/time",
                   "must be greater than the previous knot's time " +
                       ObjectReader::fmt(c.wind.schedule[k - 1].time) +
                       " s: knot times strictly increase");
    }
    if (c.wind.schedule.front().time > c.numerics.duration)
      errors.add("/wind/schedule/0/time",
                 "is after the end of the run (numerics.duration " +
                     ObjectReader::fmt(c.numerics.duration) +
                     " s): the schedule would never change u*; shorten it or lengthen the run");
  }
  // The clamped dashpot reaches any e in (0, 1] (overdamped below e = 0.135,
  // contact_parameters.hpp), but its time step follows the dashpot's relaxation time
  // m_eff / c, which shrinks as 1 / zeta: below e = 0.01 (zeta > 5) a run would take more
  // than ten times the steps of e = 0.5 for a grain that barely bounces.
  constexpr double kMinRestitution = 0.01;
  if (m.restitution < kMinRestitution)
    errors.add("/material/restitution",
               "must be >= 0.01: lower values need an overdamped dashpot (damping ratio above "
               "5) whose relaxation time m_eff/c forces a time step more than ten times "
               "shorter; the contact law itself reaches any value > 0");
  if (m.diameter_std > m.diameter_mean)
    errors.add("/material/diameter_std", "must not exceed diameter_mean");
  if (c.numerics.time_step && *c.numerics.time_step > c.numerics.duration)
    errors.add("/numerics/time_step",
               "must not exceed numerics.duration (" + ObjectReader::fmt(c.numerics.duration) +
                   " s): the run would take no step");
  if (c.numerics.time_step && c.scene != Scene::kSettling) {
    const auto limits = time_step_limits(c);
    if (*c.numerics.time_step > limits.stability_limit) {
      errors.add("/numerics/time_step",
                 "is above the stability limit " + ObjectReader::fmt(limits.stability_limit) +
                     " s (t_c,min = " + ObjectReader::fmt(limits.min_contact_duration) +
                     " s over " + std::to_string(kMinContactSteps) +
                     " steps, or the dashpot's relaxation time m_eff/c over 2 when that is "
                     "shorter); use null for the automatic step or a smaller value");
    }
  }
  if (scene_row(c.scene).has_bed) {
    // Without gravity no bed settles (its grains rest on nothing) and no ejected grain
    // falls back: the run would spend its settling budget and report a meaningless splash.
    if (!(c.gravity > 0.0))
      errors.add("/gravity", std::string("must be > 0 for scene ") + scene_name(c.scene) +
                                 ": a bed needs gravity to settle; only the collision and "
                                 "settling scenes may run without it");
    // In mean diameters, with a relative tolerance of 1e-9: 3 <d> written in metres must
    // not be refused because 3 * 2e-4 rounds to 6.000000000000001e-4.
    const double d = m.diameter_mean;
    const auto at_least = [&](double length, double diameters) {
      return length / d >= diameters * (1.0 - 1e-9);
    };
    if (!at_least(c.bed.length, 10.0))
      errors.add("/bed/length", "must be at least 10 mean diameters");
    if (!at_least(c.bed.width, 10.0))
      errors.add("/bed/width", "must be at least 10 mean diameters");
    if (!at_least(c.bed.height, 3.0))
      errors.add("/bed/height", "must be at least 3 mean diameters");
  }
  if (c.scene == Scene::kSplashCalibration && c.calibration.beds > c.realizations)
    errors.add("/calibration/beds", "must not exceed realizations (the impacts of a point, " +
                                        std::to_string(c.realizations) + ", spread over the beds)");
  if ((c.scene == Scene::kSplash || c.scene == Scene::kSplashCalibration) &&
      c.impactor.diameter > 0.5 * std::min(c.bed.length, c.bed.width))
    errors.add("/impactor/diameter", "must be smaller than half the bed's length and width");
  if (c.scene != Scene::kSettling && c.output.snapshot_interval < job_time_step(c) &&
      c.output.snapshots)
    errors.add("/output/snapshot_interval", "must be at least one time step");
  if (c.scene != Scene::kSettling && c.numerics.output_interval < job_time_step(c))
    errors.add("/numerics/output_interval", "must be at least one time step");
  preflight_checks(c, errors);
  errors.throw_if_any();
}

json to_json(const JobConfig& c) {
  json j;
  j["scene"] = scene_name(c.scene);
  j["name"] = c.name;
  j["seed"] = c.seed;
  j["gravity"] = c.gravity;
  const auto& m = c.material;
  j["material"] = {{"density", m.density},
                   {"diameter_mean", m.diameter_mean},
                   {"diameter_std", m.diameter_std},
                   {"youngs_modulus", m.youngs_modulus},
                   {"stiffness_ratio", m.stiffness_ratio},
                   {"friction", m.friction},
                   {"restitution", m.restitution},
                   {"cohesion", m.cohesion},
                   {"bond_radius_ratio", m.bond_radius_ratio}};
  j["bed"] = {{"length", c.bed.length},
              {"width", c.bed.width},
              {"height", c.bed.height},
              {"porosity", c.bed.porosity},
              {"bottom", bottom_name(c.bed.bottom)},
              {"surface", surface_name(c.bed.surface)}};
  j["impactor"] = {{"speed", c.impactor.speed},
                   {"angle_deg", c.impactor.angle_deg},
                   {"diameter", c.impactor.diameter},
                   {"spin_ratio", c.impactor.spin_ratio}};
  j["collision"] = {{"speed", c.collision.speed},
                    {"angle_deg", c.collision.angle_deg},
                    {"target", target_name(c.collision.target)}};
  j["realizations"] = c.realizations;
  j["wind"] = {{"shear_velocity", c.wind.shear_velocity},
               {"air_density", c.wind.air_density},
               {"air_viscosity", c.wind.air_viscosity},
               {"turbulence", c.wind.turbulence},
               {"closure", closure_name(c.wind.closure)}};
  if (c.wind.schedule.empty()) {
    j["wind"]["schedule"] = nullptr;
  } else {
    json knots = json::array();
    for (const WindKnot& k : c.wind.schedule)
      knots.push_back({{"time", k.time}, {"shear_velocity", k.shear_velocity}});
    j["wind"]["schedule"] = knots;
  }
  j["bed_model"] = bed_model_name(c.bed_model);
  j["calibration"] = {{"speeds", c.calibration.speeds},
                      {"angles_deg", c.calibration.angles_deg},
                      {"liftoff_height", c.calibration.liftoff_height},
                      {"beds", c.calibration.beds},
                      {"impact_points", c.calibration.impact_points == ImpactPoints::kCommon
                                            ? "common"
                                            : "independent"},
                      {"wear_impacts", c.calibration.wear_impacts},
                      {"wear_speed", c.calibration.wear_speed},
                      {"wear_angle_deg", c.calibration.wear_angle_deg}};
  j["splash_function"] = {{"calibration", c.splash_function.calibration
                                              ? splash_calibration_to_json(*c.splash_function.calibration)
                                              : json(nullptr)},
                          {"airborne_collisions", c.splash_function.airborne_collisions},
                          {"uncertainty_tables", c.splash_function.uncertainty_tables}};
  const auto& n = c.numerics;
  j["numerics"] = {{"time_step", n.time_step ? json(*n.time_step) : json(nullptr)},
                   {"contact_steps", n.contact_steps},
                   {"duration", n.duration},
                   {"output_interval", n.output_interval},
                   {"wind_interval", n.wind_interval},
                   {"checkpoint_interval", n.checkpoint_interval},
                   {"threads", n.threads},
                   {"active_set", n.active_set},
                   {"multirate", n.multirate},
                   {"multirate_max_ratio", n.multirate_max_ratio}};
  j["output"] = {{"snapshots", c.output.snapshots},
                 {"snapshot_interval", c.output.snapshot_interval},
                 {"splash_table", c.output.splash_table}};
  return j;
}

}  // namespace saltus::solver
