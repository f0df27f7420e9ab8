// parse_job_config: the one reader of a job config (solver/config/job_config.hpp), schema
// first, then the scene's defaults from the registry, then the semantic rules.
#include "solver/config/job_config.hpp"

#include <cmath>
#include <functional>
#include <limits>
#include <set>
#include <string>

#include <gtest/gtest.h>
#include <nlohmann/json.hpp>

#include "solver/config/job_config_schema.hpp"
#include "solver/config/scene_registry.hpp"
#include "solver/config/time_step.hpp"

namespace saltus::solver {
namespace {

using nlohmann::json;

const FieldError* problem_at(const JobConfigParse& parsed, const std::string& path) {
  for (const auto& p : parsed.problems)
    if (p.path == path) return &p;
  return nullptr;
}

// Calls `visit(pointer, node)` for every property of the schema, depth first.
void for_each_property(const json& node, const std::string& pointer,
                       const std::function<void(const std::string&, const json&)>& visit) {
  if (!node.contains("properties")) return;
  for (const auto& [key, child] : node["properties"].items()) {
    visit(pointer + "/" + key, child);
    for_each_property(child, pointer + "/" + key, visit);
  }
}

TEST(SceneRegistry, EveryRowIsFoundByItsNameAndItsScene) {
  std::set<std::string> names;
  for (const SceneRow& row : scene_registry()) {
    EXPECT_TRUE(names.insert(row.name).second) << row.name << " twice";
    EXPECT_EQ(find_scene(row.name), &row);
    EXPECT_EQ(&scene_row(row.scene), &row);
    EXPECT_STREQ(scene_name(row.scene), row.name);
    EXPECT_TRUE(row.set_defaults && row.fastest_impact && row.time_step && row.estimate && row.run);
  }
  EXPECT_EQ(find_scene("sandstorm"), nullptr);
}

TEST(SceneRegistry, TheSchemaListsExactlyTheRegisteredScenes) {
  std::set<std::string> schema, registry;
  for (const auto& name : job_config_schema()["properties"]["scene"]["enum"])
    schema.insert(name.get<std::string>());
  for (const SceneRow& row : scene_registry()) registry.insert(row.name);
  EXPECT_EQ(schema, registry);
}

TEST(JobConfigParser, SchemaDefaultsAreTheSolversDefaults) {
  // Wherever the schema states a default, every scene's C++ default is that value.
  for (const SceneRow& row : scene_registry()) {
    const json defaults = to_json(default_job_config(row.scene));
    int checked = 0;
    for_each_property(job_config_schema(), "", [&](const std::string& pointer, const json& node) {
      if (!node.contains("default")) return;
      const json::json_pointer at(pointer);
      // A key inside an embedded table that the defaults leave null has no C++ default.
      if (!defaults.contains(at.parent_pointer()) || defaults[at.parent_pointer()].is_null())
        return;
      ASSERT_TRUE(defaults.contains(at)) << row.name << " " << pointer;
      EXPECT_EQ(defaults[at], node["default"]) << row.name << " " << pointer;
      ++checked;
    });
    EXPECT_GT(checked, 5) << row.name;
  }
}

TEST(JobConfigParser, SchemaBoundsAreTheSolversBounds) {
  const json& numerics = job_config_schema()["properties"]["numerics"]["properties"];
  EXPECT_EQ(numerics["contact_steps"]["minimum"].get<int>(), kMinContactSteps);
  // Every numeric bound of the schema is where the parser draws the line: the bound itself
  // (inclusive) passes the schema, the next number past it is refused at its pointer with
  // the schema's bound in the message.
  int checked = 0;
  for_each_property(job_config_schema(), "", [&](const std::string& pointer, const json& node) {
    if (node.value("type", json()) != "number") return;
    // The embedded calibration table has a reader of its own (splash_function.hpp).
    if (pointer.rfind("/splash_function/calibration/", 0) == 0) return;
    for (const char* bound : {"minimum", "maximum", "exclusiveMinimum"}) {
      if (!node.contains(bound)) continue;
      const double b = node[bound].get<double>();
      const double outside = std::string(bound) == "maximum"
                                 ? std::nextafter(b, std::numeric_limits<double>::infinity())
                             : std::string(bound) == "minimum"
                                 ? std::nextafter(b, -std::numeric_limits<double>::infinity())
                                 : b;
      json doc = {{"scene", "splash"}};
      doc[json::json_pointer(pointer)] = outside;
      const auto problems = job_config_schema_problems(doc);
      ASSERT_EQ(problems.size(), 1u) << pointer << " " << bound;
      EXPECT_EQ(problems[0].path, pointer);
      const std::string& message = problems[0].message;
      const auto number_at = message.find_last_of(' ');
      ASSERT_EQ(message.rfind("must be ", 0), 0u) << pointer << ": " << message;
      EXPECT_NEAR(std::stod(message.substr(number_at + 1)), b, 1e-5 * std::abs(b))
          << pointer << ": " << message;
      ++checked;
    }
  });
  EXPECT_GT(checked, 30);
}

TEST(JobConfigParser, EveryKeyWrittenBackIsReadAgain) {
  // to_json writes every key the schema knows (with the scene's defaults); reading it back
  // gives the same document, so the reader reads every key and loses none.
  for (const SceneRow& row : scene_registry()) {
    const json document = to_json(default_job_config(row.scene));
    const JobConfigParse parsed = parse_job_config(document);
    ASSERT_TRUE(parsed.problems.empty())
        << row.name << ": " << parsed.problems[0].path << " " << parsed.problems[0].message;
    EXPECT_EQ(to_json(*parsed.config), document) << row.name;
  }
}

TEST(JobConfigParser, UnknownKeyIsRefusedWithTheNearestKnownOne) {
  const auto parsed = parse_job_config({{"scene", "splash"}, {"numerics", {{"duraton", 0.1}}}});
  const FieldError* p = problem_at(parsed, "/numerics/duraton");
  ASSERT_NE(p, nullptr);
  EXPECT_EQ(p->message, "is not a known key (did you mean `duration`?)");
  EXPECT_FALSE(parsed.config);
  const auto far = parse_job_config({{"scene", "splash"}, {"colour", "red"}});
  ASSERT_NE(problem_at(far, "/colour"), nullptr);
  EXPECT_EQ(problem_at(far, "/colour")->message, "is not a known key");
}

TEST(JobConfigParser, EveryProblemComesBackAtOnceWithItsPointer) {
  const auto parsed = parse_job_config({{"scene", "splash"},
                                        {"material", {{"cohesion", -1.0}, {"friction", "high"}}},
                                        {"bed", {{"bottom", "sand"}}}});
  ASSERT_EQ(parsed.problems.size(), 3u);
  EXPECT_EQ(problem_at(parsed, "/material/cohesion")->message, "must be >= 0");
  EXPECT_EQ(problem_at(parsed, "/material/friction")->message, "must be a number");
  EXPECT_EQ(problem_at(parsed, "/bed/bottom")->message, "must be one of fixed_layer, wall");
}

TEST(JobConfigParser, BedSurfaceIsDepositedOrLevelled) {
  const auto levelled = parse_job_config({{"scene", "splash"}, {"bed", {{"surface", "levelled"}}}});
  ASSERT_TRUE(levelled.config);
  EXPECT_EQ(levelled.config->bed.surface, BedTop::kLevelled);
  EXPECT_EQ(to_json(*levelled.config)["bed"]["surface"], "levelled");
  const auto plain = parse_job_config({{"scene", "splash"}});
  ASSERT_TRUE(plain.config);
  EXPECT_EQ(plain.config->bed.surface, BedTop::kDeposited);
  const auto wrong = parse_job_config({{"scene", "splash"}, {"bed", {{"surface", "flat"}}}});
  ASSERT_NE(problem_at(wrong, "/bed/surface"), nullptr);
  EXPECT_EQ(problem_at(wrong, "/bed/surface")->message, "must be one of deposited, levelled");
}

TEST(JobConfigParser, SceneIsRequiredAndNamesTheScenes) {
  const auto parsed = parse_job_config({{"name", "no scene"}});
  const FieldError* p = problem_at(parsed, "/scene");
  ASSERT_NE(p, nullptr);
  EXPECT_NE(p->message.find("is required"), std::string::npos) << p->message;
  EXPECT_NE(p->message.find(scene_names()), std::string::npos) << p->message;
}

TEST(JobConfigParser, NonFiniteNumberIsRefusedAtItsPointer) {
  // JSON has no infinity, but a parser may read 1e999 as one.
  const json doc = {{"scene", "splash"},
                    {"material", {{"cohesion", std::numeric_limits<double>::infinity()}}}};
  const auto parsed = parse_job_config(doc);
  ASSERT_EQ(parsed.problems.size(), 1u);
  EXPECT_EQ(parsed.problems[0].path, "/material/cohesion");
  EXPECT_EQ(parsed.problems[0].message, "must be a finite number");
}

TEST(JobConfigParser, SemanticRulesRunOnlyAfterTheSchemaPasses) {
  // The box is too small for the grains (a semantic rule) and the density is negative (a
  // schema rule): only the schema's problem is reported, the box is checked once it passes.
  const json doc = {{"scene", "splash"},
                    {"material", {{"density", -5.0}}},
                    {"bed", {{"length", 1e-4}}}};
  const auto parsed = parse_job_config(doc);
  ASSERT_EQ(parsed.problems.size(), 1u);
  EXPECT_EQ(parsed.problems[0].path, "/material/density");
  json fixed = doc;
  fixed["material"].erase("density");
  const auto semantic = parse_job_config(fixed);
  ASSERT_NE(problem_at(semantic, "/bed/length"), nullptr);
}

TEST(JobConfigParser, ConfigsThatCouldNotRunAreRefused) {
  // Grains of vanishing density or a vanishing tangential spring would fail at the first
  // step, and a time step longer than the run takes no step at all.
  EXPECT_NE(problem_at(parse_job_config({{"scene", "splash"}, {"material", {{"density", 1e-320}}}}),
                       "/material/density"),
            nullptr);
  EXPECT_NE(problem_at(parse_job_config(
                           {{"scene", "splash"}, {"material", {{"stiffness_ratio", 1e-320}}}}),
                       "/material/stiffness_ratio"),
            nullptr);
  const auto no_step =
      parse_job_config({{"scene", "settling"}, {"numerics", {{"time_step", 1e308}}}});
  const FieldError* p = problem_at(no_step, "/numerics/time_step");
  ASSERT_NE(p, nullptr);
  EXPECT_NE(p->message.find("no step"), std::string::npos) << p->message;
}

TEST(JobConfigParser, ThrowingFormListsTheSameProblems) {
  const json doc = {{"scene", "splash"}, {"realizations", 0}};
  try {
    job_config_from_json(doc);
    FAIL() << "accepted realizations 0";
  } catch (const ConfigError& e) {
    ASSERT_EQ(e.errors().size(), 1u);
    EXPECT_EQ(e.errors()[0].path, "/realizations");
    EXPECT_EQ(e.errors()[0].message, "must be >= 1");
  }
}

TEST(NearestKey, FindsOneTypoAndIgnoresStrangers) {
  const std::vector<std::string> keys = {"duration", "time_step", "threads"};
  EXPECT_EQ(nearest_key("duraton", keys), "duration");
  EXPECT_EQ(nearest_key("durtaion", keys), "duration");  // two letters swapped
  EXPECT_EQ(nearest_key("thread", keys), "threads");
  EXPECT_EQ(nearest_key("colour", keys), "");
  EXPECT_EQ(nearest_key("x", {}), "");
}

}  // namespace
}  // namespace saltus::solver
