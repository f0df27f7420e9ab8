// Sweeps against a real daemon on 127.0.0.1 (docs/sweeps.md): the table of a grid of real
// collision jobs, refusal of a bad point before anything is queued, cancel, the CSV and
// JSON tables, Idempotency-Key, and the responses against api_spec/openapi.json.
#include "tests/server/test_support.hpp"

#include <sstream>

#include "server/sweep_table.hpp"
#include "solver/config/job_config.hpp"
#include "storage/sweep_store.hpp"

namespace saltus::testing {
namespace {

using server::aggregate_table;
using server::PointResults;

// The real `saltus run` as the worker.
void real_worker(server::DaemonOptions& o) {
  o.worker_command = {SALTUS_BINARY, "run"};
}

// nlohmann::json sorts keys, so its axes are in name order; post_ordered_sweep keeps the
// order written.
httplib::Result post_sweep(TestServer& s, const json& body, httplib::Headers headers = {}) {
  return s.client->Post("/v1/sweeps", headers, body.dump(), "application/json");
}
httplib::Result post_ordered_sweep(TestServer& s, const nlohmann::ordered_json& body) {
  return s.client->Post("/v1/sweeps", body.dump(), "application/json");
}

json sweep(TestServer& s, const std::string& id, int wait = 0) {
  auto res = s.client->Get(("/v1/sweeps/" + id + (wait ? "?wait=" + std::to_string(wait) : "")).c_str());
  if (!res || res->status != 200) return json::object();
  return json::parse(res->body);
}

bool settled(const json& sw) {
  const std::string state = sw.value("state", "");
  return state == "succeeded" || state == "failed" || state == "cancelled";
}

json wait_sweep(TestServer& s, const std::string& id, std::chrono::seconds timeout) {
  const auto deadline = std::chrono::steady_clock::now() + timeout;
  json sw = sweep(s, id);
  while (!settled(sw) && std::chrono::steady_clock::now() < deadline) sw = sweep(s, id, 2);
  return sw;
}

// One CSV line split on commas (the table's cells hold no quoted commas here).
std::vector<std::string> split(const std::string& line) {
  std::vector<std::string> out;
  std::stringstream in(line);
  std::string cell;
  while (std::getline(in, cell, ',')) out.push_back(cell);
  if (!line.empty() && line.back() == ',') out.push_back("");
  return out;
}

TEST(Sweep, CollisionGridTableReproducesEachPointsAnalyticRestitution) {
  TestServer s(real_worker);
  const nlohmann::ordered_json body = {
      {"name", "restitution grid"},
      {"base", {{"scene", "collision"}}},
      {"axes", {{"material.restitution", {0.5, 0.7, 0.9}}, {"collision.speed", {0.5, 1.0}}}}};
  auto res = post_ordered_sweep(s, body);
  ASSERT_TRUE(res);
  ASSERT_EQ(res->status, 202) << res->body;
  const json created = json::parse(res->body);
  EXPECT_MATCHES_OPENAPI("Sweep", created);
  const std::string id = created["id"];
  EXPECT_EQ(res->get_header_value("Location"), "/v1/sweeps/" + id);
  ASSERT_EQ(created["children"].size(), 6u);
  // The first axis varies slowest.
  EXPECT_EQ(created["points"][0], json({{"material.restitution", 0.5}, {"collision.speed", 0.5}}));
  EXPECT_EQ(created["points"][1], json({{"material.restitution", 0.5}, {"collision.speed", 1.0}}));

  const json done = wait_sweep(s, id, std::chrono::seconds(120));
  ASSERT_EQ(done.value("state", ""), "succeeded") << done.dump();
  EXPECT_EQ(done["progress"], 1.0);
  EXPECT_EQ(done["counts"]["succeeded"], 6);
  EXPECT_MATCHES_OPENAPI("Sweep", done);
  // Each child is an ordinary job with the point's values in its config.
  const json child = s.job(done["children"][5]["id"]);
  EXPECT_EQ(child["config"]["material"]["restitution"], 0.9);
  EXPECT_EQ(child["config"]["collision"]["speed"], 1.0);

  auto table_res = s.client->Get(("/v1/sweeps/" + id + "/table").c_str());
  ASSERT_TRUE(table_res);
  ASSERT_EQ(table_res->status, 200) << table_res->body;
  const json table = json::parse(table_res->body);
  EXPECT_MATCHES_OPENAPI("SweepTable", table);
  EXPECT_TRUE(table["complete"].get<bool>());
  ASSERT_EQ(table["rows"].size(), 6u);
  for (const json& row : table["rows"]) {
    const double e = row["axes"]["material.restitution"];
    const json& measured = row["values"]["restitution"];
    const json& expected = row["values"]["restitution_expected"];
    EXPECT_EQ(measured["count"], 1);
    EXPECT_TRUE(measured["stderr"].is_null());  // one replicate
    EXPECT_NEAR(measured["mean"].get<double>(), expected["mean"].get<double>(), 0.01) << row.dump();
    EXPECT_NEAR(expected["mean"].get<double>(), e, 1e-6) << row.dump();
  }
  // Three restitutions per speed: a trend per speed, rising with the restitution.
  bool found = false;
  for (const json& t : table["trends"])
    if (t["axis"] == "material.restitution" && t["key"] == "restitution") {
      found = true;
      EXPECT_EQ(t["n"], 3);
      EXPECT_DOUBLE_EQ(t["spearman_rho"].get<double>(), 1.0);
      EXPECT_GT(t["power_law"]["r_squared"].get<double>(), 0.95);
    }
  EXPECT_TRUE(found) << table["trends"].dump();
}

TEST(Sweep, BadPointIsRefusedBeforeAnythingIsQueued) {
  TestServer s;
  const json body = {{"base", {{"scene", "collision"}}},
                     {"axes", {{"material.restitution", {0.5, 1.5}}, {"collision.speed", {0.5, 1.0}}}}};
  auto res = post_sweep(s, body);
  ASSERT_TRUE(res);
  ASSERT_EQ(res->status, 422) << res->body;
  EXPECT_EQ(res->get_header_value("Content-Type"), "application/problem+json");
  const json problem = json::parse(res->body);
  EXPECT_MATCHES_OPENAPI("Problem", problem);
  ASSERT_FALSE(problem["errors"].empty());
  const json& e = problem["errors"][0];
  EXPECT_EQ(e["path"], "/axes/material.restitution/1");
  EXPECT_EQ(e["config_path"], "/material/restitution");
  EXPECT_EQ(e["point"], 1);  // axes in name order: (collision.speed 0.5, restitution 1.5)
  EXPECT_EQ(e["values"]["material.restitution"], 1.5);
  // A field of the base is named under /base.
  auto base_res = post_sweep(s, {{"base", {{"scene", "collision"}, {"gravty", 9.8}}},
                                 {"axes", {{"collision.speed", {0.5}}}}});
  ASSERT_TRUE(base_res);
  ASSERT_EQ(base_res->status, 422);
  EXPECT_EQ(json::parse(base_res->body)["errors"][0]["path"].get<std::string>().rfind("/base", 0), 0u)
      << base_res->body;
  // A malformed axis and a wrong seeds count.
  auto axis_res = post_sweep(s, {{"base", {{"scene", "collision"}}}, {"axes", {{"collision.speed", json::array()}}}});
  ASSERT_TRUE(axis_res);
  EXPECT_EQ(axis_res->status, 422);
  EXPECT_EQ(json::parse(axis_res->body)["errors"][0]["path"], "/axes/collision.speed");
  auto seeds_res = post_sweep(s, {{"base", {{"scene", "collision"}}}, {"axes", {{"collision.speed", {1.0}}}}, {"seeds", 0}});
  ASSERT_TRUE(seeds_res);
  EXPECT_EQ(seeds_res->status, 422);
  // Nothing was queued, no sweep stored.
  EXPECT_EQ(json::parse(s.client->Get("/v1/jobs")->body)["jobs"].size(), 0u);
  const json sweeps = json::parse(s.client->Get("/v1/sweeps")->body);
  EXPECT_MATCHES_OPENAPI("SweepList", sweeps);
  EXPECT_EQ(sweeps["sweeps"].size(), 0u);
}

TEST(Sweep, OverThePointCapIsRefused) {
  TestServer s([](server::DaemonOptions& o) { o.limits.max_sweep_points = 4; });
  auto res = post_sweep(s, {{"base", {{"scene", "collision"}}},
                            {"axes", {{"collision.speed", {0.5, 1.0, 1.5}}, {"material.restitution", {0.5, 0.9}}}}});
  ASSERT_TRUE(res);
  ASSERT_EQ(res->status, 422);
  const json problem = json::parse(res->body);
  EXPECT_EQ(problem["limit"]["name"], "max_sweep_points");
  EXPECT_EQ(json::parse(s.client->Get("/v1/jobs")->body)["jobs"].size(), 0u);
}

TEST(Sweep, ZipPairsTheAxesAndSeedsReplicateEachPoint) {
  TestServer s;
  auto res = post_sweep(s, {{"base", {{"scene", "collision"}, {"seed", 7}}},
                            {"axes", {{"collision.speed", {0.5, 1.0}}, {"material.restitution", {0.5, 0.9}}}},
                            {"zip", true},
                            {"seeds", 2}});
  ASSERT_TRUE(res);
  ASSERT_EQ(res->status, 202) << res->body;
  const json sw = json::parse(res->body);
  ASSERT_EQ(sw["points"].size(), 2u);
  ASSERT_EQ(sw["children"].size(), 4u);
  EXPECT_EQ(sw["points"][1], json({{"collision.speed", 1.0}, {"material.restitution", 0.9}}));
  const json c0 = s.job(sw["children"][0]["id"]);
  const json c1 = s.job(sw["children"][1]["id"]);
  EXPECT_EQ(c0["config"]["seed"], 7);
  EXPECT_EQ(c1["config"]["seed"], 8);
  // Unequal lengths cannot be zipped.
  auto bad = post_sweep(s, {{"base", {{"scene", "collision"}}},
                            {"axes", {{"collision.speed", {0.5, 1.0}}, {"material.restitution", {0.5}}}},
                            {"zip", true}});
  ASSERT_TRUE(bad);
  EXPECT_EQ(bad->status, 422);
}

TEST(Sweep, CancelEndsEveryChildAndDeleteRemovesThem) {
  TestServer s;
  auto res = post_sweep(s, {{"base", {{"scene", "collision"}, {"name", "slow"}}},
                            {"axes", {{"collision.speed", {0.5, 1.0, 1.5, 2.0}}}}});
  ASSERT_TRUE(res);
  ASSERT_EQ(res->status, 202) << res->body;
  const std::string id = json::parse(res->body)["id"];
  ASSERT_TRUE(eventually([&] { return sweep(s, id).value("state", "") == "running"; },
                         std::chrono::seconds(20)));
  // Not finished: DELETE refuses.
  auto early = s.client->Delete(("/v1/sweeps/" + id).c_str());
  ASSERT_TRUE(early);
  EXPECT_EQ(early->status, 409);
  auto cancel = s.client->Post(("/v1/sweeps/" + id + "/cancel").c_str(), "", "application/json");
  ASSERT_TRUE(cancel);
  ASSERT_EQ(cancel->status, 202);
  EXPECT_MATCHES_OPENAPI("Sweep", json::parse(cancel->body));
  const json done = wait_sweep(s, id, std::chrono::seconds(30));
  EXPECT_EQ(done.value("state", ""), "cancelled") << done.dump();
  EXPECT_EQ(done["counts"]["cancelled"], 4) << done.dump();
  for (const json& c : done["children"]) EXPECT_EQ(s.job(c["id"])["state"], "cancelled");
  // A partial table says so.
  const json table = json::parse(s.client->Get(("/v1/sweeps/" + id + "/table").c_str())->body);
  EXPECT_FALSE(table["complete"].get<bool>());
  EXPECT_TRUE(table.contains("note"));
  auto del = s.client->Delete(("/v1/sweeps/" + id).c_str());
  ASSERT_TRUE(del);
  EXPECT_EQ(del->status, 204);
  EXPECT_EQ(s.client->Get(("/v1/sweeps/" + id).c_str())->status, 404);
  EXPECT_EQ(json::parse(s.client->Get("/v1/jobs")->body)["jobs"].size(), 0u);
}

TEST(Sweep, CsvAndJsonTablesAgree) {
  TestServer s;
  auto res = post_sweep(s, {{"base", {{"scene", "collision"}}},
                            {"axes", {{"collision.speed", {0.5, 1.0, 2.0}}}},
                            {"seeds", 2}});
  ASSERT_TRUE(res);
  ASSERT_EQ(res->status, 202) << res->body;
  const std::string id = json::parse(res->body)["id"];
  ASSERT_EQ(wait_sweep(s, id, std::chrono::seconds(30)).value("state", ""), "succeeded");
  const json table = json::parse(s.client->Get(("/v1/sweeps/" + id + "/table").c_str())->body);
  auto csv = s.client->Get(("/v1/sweeps/" + id + "/table").c_str(), {{"Accept", "text/csv"}});
  ASSERT_TRUE(csv);
  ASSERT_EQ(csv->status, 200);
  EXPECT_EQ(csv->get_header_value("Content-Type").rfind("text/csv", 0), 0u);
  std::vector<std::vector<std::string>> lines;
  std::stringstream in(csv->body);
  std::string line;
  while (std::getline(in, line)) {
    if (!line.empty() && line.back() == '\r') line.pop_back();
    lines.push_back(split(line));
  }
  ASSERT_EQ(lines.size(), 1 + table["rows"].size());
  const auto& header = lines[0];
  ASSERT_EQ(header.size(), 4 + 3 * table["keys"].size());
  EXPECT_EQ(header[1], "collision.speed");
  for (std::size_t r = 0; r < table["rows"].size(); ++r) {
    const json& row = table["rows"][r];
    const auto& cells = lines[r + 1];
    ASSERT_EQ(cells.size(), header.size());
    EXPECT_EQ(std::stoi(cells[0]), row["point"].get<int>());
    EXPECT_DOUBLE_EQ(std::stod(cells[1]), row["axes"]["collision.speed"].get<double>());
    EXPECT_EQ(std::stoi(cells[2]), row["succeeded"].get<int>());
    for (std::size_t k = 0; k < table["keys"].size(); ++k) {
      const json& cell = row["values"][table["keys"][k].get<std::string>()];
      const std::string& mean = cells[4 + 3 * k];
      const std::string& se = cells[5 + 3 * k];
      EXPECT_EQ(header[4 + 3 * k], table["keys"][k].get<std::string>() + ".mean");
      if (cell["mean"].is_null()) EXPECT_EQ(mean, "");
      else EXPECT_DOUBLE_EQ(std::stod(mean), cell["mean"].get<double>());
      if (cell["stderr"].is_null()) EXPECT_EQ(se, "");
      else EXPECT_DOUBLE_EQ(std::stod(se), cell["stderr"].get<double>());
      EXPECT_EQ(std::stoi(cells[6 + 3 * k]), cell["count"].get<int>());
    }
  }
  EXPECT_EQ(table["rows"][0]["values"]["restitution"]["count"], 2);
}

// A point whose wind.schedule overrides its wind.shear_velocity (docs/model.md, "The wind
// schedule") shows the schedule in that axis's cell, JSON and CSV, and says which value it
// overrode; a point without a schedule shows its u*.
TEST(Sweep, AWindScheduleShowsInTheTableInPlaceOfTheShearVelocityItOverrides) {
  TestServer s;
  const json schedule = {{{"time", 0.5}, {"shear_velocity", 0.35}}};
  auto res = post_sweep(
      s, {{"base", {{"scene", "saltation"}, {"bed_model", "splash_function"}}},
          {"axes", {{"wind.shear_velocity", {0.3, 0.4}}, {"wind.schedule", {nullptr, schedule}}}},
          {"zip", true}});
  ASSERT_TRUE(res);
  ASSERT_EQ(res->status, 202) << res->body;
  const std::string id = json::parse(res->body)["id"];
  ASSERT_EQ(wait_sweep(s, id, std::chrono::seconds(30)).value("state", ""), "succeeded");
  auto got = s.client->Get(("/v1/sweeps/" + id + "/table").c_str());
  ASSERT_TRUE(got);
  const json table = json::parse(got->body);
  EXPECT_MATCHES_OPENAPI("SweepTable", table);
  const json& rows = table["rows"];
  ASSERT_EQ(rows.size(), 2u);
  EXPECT_EQ(rows[0]["axes"]["wind.shear_velocity"], 0.3);
  EXPECT_FALSE(rows[0].contains("overridden")) << rows[0].dump();
  EXPECT_EQ(rows[1]["axes"]["wind.shear_velocity"], schedule);
  EXPECT_EQ(rows[1]["overridden"],
            json({{"wind.shear_velocity", {{"value", 0.4}, {"by", "wind.schedule"}}}}));
  auto csv = s.client->Get(("/v1/sweeps/" + id + "/table").c_str(), {{"Accept", "text/csv"}});
  ASSERT_TRUE(csv);
  EXPECT_NE(csv->body.find("\r\n1,\"[{\"\"shear_velocity\"\":0.35,\"\"time\"\":0.5}]\","),
            std::string::npos)
      << csv->body;
}

// A trend over wind.shear_velocity leaves out the points whose schedule overrides it.
TEST(SweepTable, NoTrendUsesAShearVelocityThatAScheduleOverrides) {
  std::vector<PointResults> points;
  for (double u : {0.3, 0.4, 0.5}) {
    PointResults p;
    p.axes = {{"wind.shear_velocity", u}};
    p.expected = 1;
    p.summaries.push_back({{"y", u * u}});
    p.config = {{"wind", {{"shear_velocity", u}, {"schedule", nullptr}}}};
    points.push_back(p);
  }
  EXPECT_EQ(aggregate_table({"wind.shear_velocity"}, points)["trends"].size(), 1u);
  points[2].config["wind"]["schedule"] = {{{"time", 0.0}, {"shear_velocity", 0.2}}};
  const json t = aggregate_table({"wind.shear_velocity"}, points);
  EXPECT_TRUE(t["trends"].empty()) << t["trends"].dump();
  EXPECT_EQ(t["rows"][2]["axes"]["wind.shear_velocity"], points[2].config["wind"]["schedule"]);
  EXPECT_EQ(t["rows"][2]["overridden"]["wind.shear_velocity"]["value"], 0.5);
}

TEST(Sweep, IdempotencyKeyReplaysTheSweepAndRefusesAnotherBody) {
  TestServer s;
  const json body = {{"base", {{"scene", "collision"}}}, {"axes", {{"collision.speed", {0.5, 1.0}}}}};
  const httplib::Headers key = {{"Idempotency-Key", "\"sweep-key-1\""}};
  auto first = post_sweep(s, body, key);
  auto second = post_sweep(s, body, key);
  ASSERT_TRUE(first && second);
  ASSERT_EQ(first->status, 202);
  ASSERT_EQ(second->status, 202) << second->body;
  EXPECT_EQ(second->get_header_value("Idempotent-Replayed"), "true");
  EXPECT_EQ(json::parse(first->body)["id"], json::parse(second->body)["id"]);
  EXPECT_EQ(json::parse(s.client->Get("/v1/jobs")->body)["jobs"].size(), 2u);
  json other = body;
  other["axes"]["collision.speed"] = {0.5};
  auto third = post_sweep(s, other, key);
  ASSERT_TRUE(third);
  EXPECT_EQ(third->status, 422);
}

// A daemon that died after storing a sweep but before queuing its children: the next one
// queues each missing child once, under the id the sweep gave it.
TEST(Sweep, ADaemonThatDiedBeforeQueuingChildrenQueuesThemOnRestart) {
  TestServer s;
  s.stop();
  storage::SweepRecord record;
  record.id = "s_00000000000000aa";
  record.name = "interrupted";
  record.scene = "collision";
  record.created_at = storage::JobStore::now();
  record.request_json = json({{"base", {{"scene", "collision"}}}, {"axes", {{"collision.speed", {0.5, 1.0}}}}}).dump();
  record.points_json = json::array({{{"collision.speed", 0.5}}, {{"collision.speed", 1.0}}}).dump();
  for (int p = 0; p < 2; ++p) {
    json config = solver::to_json(solver::default_job_config(solver::Scene::kCollision));
    config["collision"]["speed"] = p == 0 ? 0.5 : 1.0;
    record.children.push_back({p, 0, "j_00000000000000b" + std::to_string(p), config.dump()});
  }
  {
    storage::SweepStore store(s.options.data_dir / "sweeps.sqlite");
    store.create(record);
  }
  s.start();
  const json done = wait_sweep(s, record.id, std::chrono::seconds(30));
  EXPECT_EQ(done.value("state", ""), "succeeded") << done.dump();
  const json jobs = json::parse(s.client->Get("/v1/jobs")->body);
  EXPECT_EQ(jobs["jobs"].size(), 2u);
  EXPECT_EQ(s.job("j_00000000000000b1")["config"]["collision"]["speed"], 1.0);
}

// base.splash_function.calibration_sweep: each child gets the calibration sweep's succeeded
// children of its own cohesion as calibration_jobs, resolved as for POST /v1/jobs (here
// the stand-in's children have no table, which that resolution reports per child).
TEST(Sweep, ACalibrationSweepIsMatchedByCohesion) {
  TestServer s;
  const json saltation = {{"scene", "saltation"}, {"bed_model", "splash_function"},
                          {"splash_function", {{"calibration_sweep", "s_00000000000000ff"}}}};
  auto unknown = post_sweep(s, {{"base", saltation}, {"axes", {{"material.cohesion", {0.0}}}}});
  ASSERT_TRUE(unknown);
  ASSERT_EQ(unknown->status, 422) << unknown->body;
  EXPECT_EQ(json::parse(unknown->body)["errors"][0]["path"], "/base/splash_function/calibration_sweep");

  auto cal = post_sweep(s, {{"base", {{"scene", "collision"}}}, {"axes", {{"material.cohesion", {0.0}}}}});
  ASSERT_TRUE(cal);
  const std::string cal_id = json::parse(cal->body)["id"];
  ASSERT_EQ(wait_sweep(s, cal_id, std::chrono::seconds(30)).value("state", ""), "succeeded");
  json base = saltation;
  base["splash_function"]["calibration_sweep"] = cal_id;
  auto res = post_sweep(s, {{"base", base}, {"axes", {{"material.cohesion", {0.0, 1e-6}}}}});
  ASSERT_TRUE(res);
  ASSERT_EQ(res->status, 422) << res->body;
  const json errors = json::parse(res->body)["errors"];
  // Point 0 (cohesion 0) found the calibration child, which has no table; point 1 found none.
  EXPECT_EQ(errors[0]["point"], 0);
  EXPECT_EQ(errors[0]["path"], "/base/splash_function/calibration_jobs/0");
  EXPECT_NE(errors[0]["message"].get<std::string>().find("without a calibration table"), std::string::npos)
      << errors.dump();
  EXPECT_EQ(errors[1]["point"], 1);
  EXPECT_EQ(errors[1]["path"], "/base/splash_function/calibration_sweep");
  EXPECT_EQ(json::parse(s.client->Get("/v1/jobs")->body)["jobs"].size(), 1u);  // the calibration's
}

TEST(Sweep, EveryRouteIsInTheOpenApiDocument) {
  const json openapi = json::parse(server::openapi_text());
  const std::vector<std::pair<const char*, const char*>> routes = {
      {"/v1/sweeps", "post"},          {"/v1/sweeps", "get"},
      {"/v1/sweeps/{id}", "get"},      {"/v1/sweeps/{id}", "delete"},
      {"/v1/sweeps/{id}/cancel", "post"}, {"/v1/sweeps/{id}/table", "get"}};
  for (const auto& [path, method] : routes)
    EXPECT_TRUE(openapi["paths"].contains(path) && openapi["paths"][path].contains(method))
        << method << " " << path;
  EXPECT_TRUE(openapi["paths"]["/v1/sweeps/{id}/table"]["get"]["responses"]["200"]["content"]
                  .contains("text/csv"));
}

TEST(SweepTable, MeansStandardErrorsAndTrendsOverEachAxis) {
  // y = 2 x^1.5 at three x for each of two values of a second axis; two replicates each.
  std::vector<PointResults> points;
  for (double g : {1.0, 2.0})
    for (double x : {1.0, 2.0, 4.0}) {
      PointResults p;
      p.axes = {{"x", x}, {"g", g}};
      p.expected = 2;
      for (double noise : {-0.01, 0.01})
        p.summaries.push_back({{"y", 2 * g * std::pow(x, 1.5) * (1 + noise)},
                               {"nested", {{"mean", x}}},
                               {"label", "text"},
                               {"job_id", "j_x"}});
      points.push_back(p);
    }
  points.back().summaries.pop_back();  // one replicate missing: partial
  const json t = aggregate_table({"x", "g"}, points);
  EXPECT_FALSE(t["complete"].get<bool>());
  EXPECT_EQ(t["keys"], json({"nested.mean", "y"}));
  const json& y0 = t["rows"][0]["values"]["y"];
  EXPECT_NEAR(y0["mean"].get<double>(), 2.0, 1e-12);
  EXPECT_NEAR(y0["stderr"].get<double>(), 0.02, 1e-12);  // s = 0.02 sqrt(2), n = 2
  EXPECT_EQ(y0["count"], 2);
  EXPECT_EQ(t["rows"][5]["values"]["y"]["count"], 1);
  EXPECT_TRUE(t["rows"][5]["values"]["y"]["stderr"].is_null());
  int found = 0;
  for (const json& trend : t["trends"]) {
    if (trend["axis"] != "x" || trend["key"] != "y") continue;
    ++found;
    EXPECT_DOUBLE_EQ(trend["spearman_rho"].get<double>(), 1.0);
    EXPECT_NEAR(trend["spearman_p"].get<double>(), 2.0 / 6.0, 1e-12);  // exact, n = 3
    EXPECT_NEAR(trend["power_law"]["exponent"].get<double>(), 1.5, 0.02);
    EXPECT_GT(trend["power_law"]["r_squared"].get<double>(), 0.999);
  }
  EXPECT_EQ(found, 2);  // one series per value of g
  EXPECT_NEAR(server::spearman_p_value(1.0, 5), 2.0 / 120.0, 1e-12);
  EXPECT_LT(server::spearman_p_value(0.9, 20), 0.001);
}

}  // namespace
}  // namespace saltus::testing
