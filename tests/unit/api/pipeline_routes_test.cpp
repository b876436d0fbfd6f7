// The models / patrols / detections / simulation routes over a fake pipeline: how bodies
// are read and refused, who may call what, and what comes back.
#include <gtest/gtest.h>

#include <numbers>

#include "api_fixture.hpp"

namespace patrol::api {
namespace {

using patrol::testing::ApiFixture;
using patrol::testing::body_of;
using storage::Role;

class FakePipeline : public PipelineService {
 public:
  nlohmann::json create_model(const std::string& name, const nlohmann::json&,
                              const Principal&) override {
    return {{"id", 7}, {"name", name}, {"status", "recording"}};
  }
  storage::Page<nlohmann::json> list_models(int, std::optional<std::int64_t>) override {
    return {};
  }
  std::optional<nlohmann::json> find_model(std::int64_t id) override {
    if (id != 7) return std::nullopt;
    return nlohmann::json{{"id", 7}};
  }
  bool delete_model(std::int64_t id, const Principal&) override { return id == 7; }
  std::int64_t acquire_reference_scan(std::int64_t, std::optional<PoseInput> pose,
                                      const Principal&) override {
    last_pose = pose;
    return 11;
  }
  std::int64_t build_model(std::int64_t, const Principal&) override { return 12; }
  std::int64_t teach_route(std::int64_t, const RouteInput& route, const Principal&) override {
    last_route = route;
    return 13;
  }
  std::optional<std::string> model_cloud_ply(std::int64_t, std::optional<double> voxel,
                                             std::optional<std::size_t> max_points) override {
    last_voxel = voxel;
    last_max_points = max_points;
    return std::string("ply\n");
  }
  std::optional<nlohmann::json> model_ndt(std::int64_t id, const Eigen::AlignedBox3d& bbox,
                                          std::size_t limit) override {
    if (id != 7) return std::nullopt;
    last_bbox = bbox;
    last_limit = limit;
    return nlohmann::json{{"items", nlohmann::json::array()}, {"matched", 0}, {"truncated", false}};
  }
  nlohmann::json start_patrol(std::int64_t model_id, const Principal&) override {
    return {{"id", 3}, {"model_id", model_id}};
  }
  std::optional<nlohmann::json> find_patrol(std::int64_t) override { return std::nullopt; }
  storage::Page<nlohmann::json> list_patrols(int limit, std::optional<std::int64_t> cursor,
                                             const std::optional<std::string>& state) override {
    patrols_limit = limit;
    last_cursor = cursor;
    last_state = state;
    storage::Page<nlohmann::json> page;
    page.items = {nlohmann::json{{"id", 9}, {"state", state.value_or("running")}}};
    page.next_cursor = 9;
    return page;
  }
  std::int64_t patrol_scan(std::int64_t, std::optional<PoseInput>, const Principal&) override {
    return 14;
  }
  std::int64_t finish_patrol(std::int64_t, const Principal&) override { return 15; }
  std::int64_t run_patrol(std::int64_t, const RouteInput& route, bool finish,
                          const Principal&) override {
    last_route = route;
    last_finish = finish;
    return 16;
  }
  // Detection 3 has no cloud (not localised, or let go by retention), 4 has one.
  std::optional<nlohmann::json> find_detection(std::int64_t id) override {
    if (id != 3 && id != 4) return std::nullopt;
    return nlohmann::json{{"id", id}};
  }
  std::optional<std::string> detection_cloud_ply(std::int64_t id) override {
    if (id != 4) return std::nullopt;
    return std::string("ply\n");
  }
  std::optional<nlohmann::json> detection_regions(std::int64_t) override { return std::nullopt; }
  std::optional<std::string> alarm_evidence_png(std::int64_t id, bool reference) override {
    if (id != 5) return std::nullopt;
    return std::string(reference ? "\x89PNG-ref" : "\x89PNG-cur");
  }
  std::optional<nlohmann::json> sim_world() override {
    return nlohmann::json{{"variant", variant}};
  }
  nlohmann::json set_sim_variant(const std::string& v, const Principal&) override {
    variant = v;
    return {{"variant", v}};
  }
  nlohmann::json set_sim_fault(const std::string&, const std::optional<std::string>&,
                               const Principal&) override {
    return {};
  }
  nlohmann::json status() override { return {}; }

  std::optional<PoseInput> last_pose;
  int patrols_limit = 0;
  std::optional<std::int64_t> last_cursor;
  std::optional<std::string> last_state;
  RouteInput last_route;
  bool last_finish = false;
  std::optional<double> last_voxel;
  std::optional<std::size_t> last_max_points;
  std::optional<Eigen::AlignedBox3d> last_bbox;
  std::size_t last_limit = 0;
  std::string variant = "reference";
};

struct Fixture {
  Fixture() {
    f.deps.pipeline = &fake;
    op = f.token(Role::kOperator, "op");
    viewer = f.token(Role::kViewer, "viewer");
  }
  ApiFixture f;
  FakePipeline fake;
  std::string op, viewer;
};

void expect_field(const Response& res, const std::string& field) {
  EXPECT_EQ(res.result(), http::status::unprocessable_entity) << res.body();
  EXPECT_EQ(body_of(res)["field"], field) << res.body();
}

TEST(PipelineRoutes, WithoutAPipelineTheyAre503) {
  ApiFixture f;
  const std::string op = f.token(Role::kOperator, "op");
  const auto res = f.request(http::verb::post, "/api/v1/models/1/build", op);
  EXPECT_EQ(res.result(), http::status::service_unavailable) << res.body();
  EXPECT_FALSE(res[http::field::retry_after].empty());
}

TEST(PipelineRoutes, RoutePosesAreReadAndCheckedByName) {
  Fixture x;
  auto& f = x.f;
  const auto ok = f.request(http::verb::post, "/api/v1/models/7/run", x.op,
                            R"({"poses": [{"x_m": 1.5, "y_m": -2, "yaw_deg": 90}]})");
  ASSERT_EQ(ok.result(), http::status::accepted) << ok.body();
  EXPECT_EQ(ok[http::field::location], "/api/v1/jobs/13");
  ASSERT_EQ(x.fake.last_route.poses.size(), 1U);
  EXPECT_DOUBLE_EQ(x.fake.last_route.poses[0].x_m, 1.5);
  EXPECT_DOUBLE_EQ(x.fake.last_route.poses[0].y_m, -2.0);
  EXPECT_NEAR(x.fake.last_route.poses[0].yaw_rad, std::numbers::pi / 2, 1e-12);
  EXPECT_FALSE(x.fake.last_route.name);

  expect_field(f.request(http::verb::post, "/api/v1/models/7/run", x.op,
                         R"({"poses": [{"x_m": 1, "y_m": 2}, {"x_m": 1, "y_m": "2"}]})"),
               "poses[1].y_m");
  expect_field(f.request(http::verb::post, "/api/v1/models/7/run", x.op,
                         R"({"poses": [{"x_m": 1, "y_m": 2, "z_m": 0}]})"),
               "poses[0].z_m");
  expect_field(f.request(http::verb::post, "/api/v1/models/7/run", x.op, R"({})"), "route");
  expect_field(f.request(http::verb::post, "/api/v1/models/7/run", x.op,
                         R"({"route": "patrol", "speed": 2})"),
               "speed");
  expect_field(f.request(http::verb::post, "/api/v1/models/7/run", x.op,
                         R"({"poses": [{"x_m": 1e300, "y_m": 0}]})"),
               "poses[0].x_m");

  const auto run = f.request(http::verb::post, "/api/v1/patrols/3/run", x.op,
                             R"({"route": "patrol", "finish": false})");
  ASSERT_EQ(run.result(), http::status::accepted) << run.body();
  EXPECT_EQ(x.fake.last_route.name, "patrol");
  EXPECT_FALSE(x.fake.last_finish);
}

TEST(PipelineRoutes, OneStopTakesAnOptionalPose) {
  Fixture x;
  auto& f = x.f;
  ASSERT_EQ(f.request(http::verb::post, "/api/v1/models/7/scans", x.op).result(),
            http::status::accepted);
  EXPECT_FALSE(x.fake.last_pose);
  ASSERT_EQ(f.request(http::verb::post, "/api/v1/models/7/scans", x.op,
                      R"({"pose": {"x_m": 3, "y_m": 4, "yaw_rad": 0.5}})")
                .result(),
            http::status::accepted);
  ASSERT_TRUE(x.fake.last_pose);
  EXPECT_DOUBLE_EQ(x.fake.last_pose->yaw_rad, 0.5);
  expect_field(f.request(http::verb::post, "/api/v1/models/7/scans", x.op, R"({"pose": [3, 4]})"),
               "pose");
}

TEST(PipelineRoutes, PatrolsAreListedPageByPage) {
  Fixture x;
  auto& f = x.f;
  const auto all = f.request(http::verb::get, "/api/v1/patrols", x.viewer);
  ASSERT_EQ(all.result(), http::status::ok) << all.body();
  EXPECT_EQ(body_of(all)["items"].size(), 1U);
  EXPECT_EQ(body_of(all)["items"][0]["id"], 9);
  EXPECT_EQ(body_of(all)["next_cursor"], "9");  // opaque to clients, a string
  EXPECT_EQ(x.fake.patrols_limit, 50);          // api.default_page_size
  EXPECT_FALSE(x.fake.last_cursor);
  EXPECT_FALSE(x.fake.last_state);

  ASSERT_EQ(f.request(http::verb::get, "/api/v1/patrols?limit=2&cursor=9&state=finished", x.viewer)
                .result(),
            http::status::ok);
  EXPECT_EQ(x.fake.patrols_limit, 2);
  EXPECT_EQ(x.fake.last_cursor, 9);
  EXPECT_EQ(x.fake.last_state, "finished");

  const auto bad = f.request(http::verb::get, "/api/v1/patrols?state=paused", x.viewer);
  EXPECT_EQ(bad.result(), http::status::bad_request) << bad.body();
  EXPECT_EQ(body_of(bad)["parameter"], "state");
  EXPECT_EQ(f.request(http::verb::get, "/api/v1/patrols?limit=0", x.viewer).result(),
            http::status::bad_request);
  EXPECT_EQ(f.request(http::verb::get, "/api/v1/patrols").result(), http::status::unauthorized);
}

TEST(PipelineRoutes, RolesAndIds) {
  Fixture x;
  auto& f = x.f;
  EXPECT_EQ(f.request(http::verb::post, "/api/v1/patrols", x.viewer, R"({"model_id": 7})").result(),
            http::status::forbidden);
  const auto started = f.request(http::verb::post, "/api/v1/patrols", x.op, R"({"model_id": 7})");
  ASSERT_EQ(started.result(), http::status::created) << started.body();
  EXPECT_EQ(started[http::field::location], "/api/v1/patrols/3");
  expect_field(f.request(http::verb::post, "/api/v1/patrols", x.op, R"({"model_id": "7"})"),
               "model_id");
  EXPECT_EQ(f.request(http::verb::get, "/api/v1/models/8", x.viewer).result(),
            http::status::not_found);
  EXPECT_EQ(f.request(http::verb::delete_, "/api/v1/models/7", x.op).result(),
            http::status::no_content);
  // Switching the simulated world is for operators; injecting faults for admins.
  EXPECT_EQ(f.request(http::verb::put, "/api/v1/sim/world", x.viewer, R"({"variant": "changed"})")
                .result(),
            http::status::forbidden);
  ASSERT_EQ(
      f.request(http::verb::put, "/api/v1/sim/world", x.op, R"({"variant": "changed"})").result(),
      http::status::ok);
  EXPECT_EQ(x.fake.variant, "changed");
  EXPECT_EQ(
      f.request(http::verb::put, "/api/v1/sim/faults", x.op, R"({"device": "laser"})").result(),
      http::status::forbidden);
}

TEST(PipelineRoutes, EvidenceAndClouds) {
  Fixture x;
  auto& f = x.f;
  const auto cur = f.request(http::verb::get, "/api/v1/alarms/5/evidence/current", x.viewer);
  ASSERT_EQ(cur.result(), http::status::ok);
  EXPECT_EQ(cur[http::field::content_type], "image/png");
  EXPECT_EQ(cur.body(), "\x89PNG-cur");
  EXPECT_EQ(f.request(http::verb::get, "/api/v1/alarms/5/evidence/reference", x.viewer).body(),
            "\x89PNG-ref");
  EXPECT_EQ(f.request(http::verb::get, "/api/v1/alarms/5/evidence/thermal", x.viewer).result(),
            http::status::not_found);
  EXPECT_EQ(f.request(http::verb::get, "/api/v1/alarms/6/evidence/current", x.viewer).result(),
            http::status::not_found);
  const auto ply = f.request(http::verb::get, "/api/v1/models/7/cloud?voxel_m=0.05", x.viewer);
  ASSERT_EQ(ply.result(), http::status::ok);
  EXPECT_EQ(ply[http::field::content_type], "application/vnd.ply");
  EXPECT_DOUBLE_EQ(x.fake.last_voxel.value_or(0), 0.05);
  for (const char* bad : {"0", "-1", "x", "1e9"}) {
    EXPECT_EQ(
        f.request(http::verb::get, std::string("/api/v1/models/7/cloud?voxel_m=") + bad, x.viewer)
            .result(),
        http::status::bad_request)
        << bad;
  }
  ASSERT_EQ(
      f.request(http::verb::get, "/api/v1/models/7/cloud?max_points=200000", x.viewer).result(),
      http::status::ok);
  EXPECT_EQ(x.fake.last_max_points.value_or(0), 200000U);
  for (const char* bad : {"0", "-5", "x", "9000000000"}) {
    EXPECT_EQ(f.request(http::verb::get, std::string("/api/v1/models/7/cloud?max_points=") + bad,
                        x.viewer)
                  .result(),
              http::status::bad_request)
        << bad;
  }
  const auto diff = f.request(http::verb::get, "/api/v1/detections/4/cloud", x.viewer);
  ASSERT_EQ(diff.result(), http::status::ok);
  EXPECT_EQ(diff[http::field::content_type], "application/vnd.ply");
  // A detection without a cloud, and no detection at all, are told apart.
  const auto none = f.request(http::verb::get, "/api/v1/detections/3/cloud", x.viewer);
  EXPECT_EQ(none.result(), http::status::not_found);
  EXPECT_NE(body_of(none)["detail"].get<std::string>().find("detection 3 has no difference cloud"),
            std::string::npos)
      << none.body();
  const auto missing = f.request(http::verb::get, "/api/v1/detections/99/cloud", x.viewer);
  EXPECT_EQ(missing.result(), http::status::not_found);
  EXPECT_EQ(body_of(missing)["detail"], "detection 99 does not exist");
}

TEST(PipelineRoutes, NdtQueryTakesABoundingBoxAndABoundedLimit) {
  Fixture x;
  auto& f = x.f;
  const auto ok = f.request(http::verb::get,
                            "/api/v1/models/7/ndt?bbox=-1,-2.5,0,1,2.5,1.5&limit=40", x.viewer);
  ASSERT_EQ(ok.result(), http::status::ok) << ok.body();
  ASSERT_TRUE(x.fake.last_bbox.has_value());
  EXPECT_TRUE(x.fake.last_bbox->min().isApprox(Eigen::Vector3d(-1, -2.5, 0)));
  EXPECT_TRUE(x.fake.last_bbox->max().isApprox(Eigen::Vector3d(1, 2.5, 1.5)));
  EXPECT_EQ(x.fake.last_limit, 40U);
  ASSERT_EQ(f.request(http::verb::get, "/api/v1/models/7/ndt?bbox=0,0,0,0,0,0", x.viewer).result(),
            http::status::ok);
  EXPECT_EQ(x.fake.last_limit, 500U);  // the default
  EXPECT_EQ(f.request(http::verb::get, "/api/v1/models/8/ndt?bbox=0,0,0,1,1,1", x.viewer).result(),
            http::status::not_found);
  // Each bad box is a 400 naming the parameter.
  for (const char* bad :
       {"", "bbox=1,2,3", "bbox=0,0,0,1,1,1,1", "bbox=0,0,0,1,1,x", "bbox=1,0,0,0,1,1",
        "bbox=0,0,0,1,1,inf", "bbox=0,0,0,1e9,1,1", "bbox=0;0;0;1;1;1", "bbox=0,0,0,1,1,1&limit=0",
        "bbox=0,0,0,1,1,1&limit=5001"}) {
    const auto r = f.request(http::verb::get, std::string("/api/v1/models/7/ndt?") + bad, x.viewer);
    EXPECT_EQ(r.result(), http::status::bad_request) << bad;
    const std::string parameter = body_of(r).value("parameter", "");
    EXPECT_TRUE(parameter == "bbox" || parameter == "limit") << bad << ": " << r.body();
  }
}

}  // namespace
}  // namespace patrol::api
