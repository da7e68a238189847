// The event-camera simulator: SE(3) interpolation, mesh and scene files, the renderer, the
// contrast-threshold event model and the whole simulation against its own ground truth.
#include <algorithm>
#include <cmath>
#include <random>

#include <Eigen/Geometry>
#include <gtest/gtest.h>
#include <nlohmann/json.hpp>

#include "events/event_stack.h"
#include "geometry/camera.h"
#include "geometry/se3.h"
#include "io/text_file.h"
#include "objects/object_files.h"
#include "objects/triangle_mesh.h"
#include "sim/contrast_event_model.h"
#include "sim/default_scene.h"
#include "sim/event_simulator.h"
#include "sim/renderer.h"
#include "sim/scene_files.h"
#include "tests/shared_data.h"

namespace neuropose::sim {
namespace {

using objects::Bounds;
using objects::LoadLandmarks;
using objects::LoadMesh;
using objects::ParseCameraJson;
using objects::ParseLandmarksJson;
using objects::ParseObj;

using geometry::Pose;
using geometry::Vector6d;

double PoseDistance(const Pose& a, const Pose& b) {
  return std::max((a.R - b.R).cwiseAbs().maxCoeff(), (a.t - b.t).cwiseAbs().maxCoeff());
}

TEST(Se3, ExpAndLogAreInverseFromTinyAnglesToNearlyPi) {
  std::mt19937 rng(7);
  std::normal_distribution<double> normal;
  for (const double angle : {0.0, 1e-9, 1e-6, 1e-3, 0.5, 2.0, 3.0, M_PI - 1e-6}) {
    for (int trial = 0; trial < 20; ++trial) {
      Vector6d twist;
      for (int i = 0; i < 6; ++i) twist[i] = normal(rng);
      twist.head<3>() = twist.head<3>().normalized() * angle;
      const Vector6d back = geometry::Se3Log(geometry::Se3Exp(twist));
      EXPECT_LT((back - twist).cwiseAbs().maxCoeff(), 1e-6) << "angle " << angle;
    }
  }
}

TEST(Se3, InterpolationFollowsOneScrewMotion) {
  Vector6d twist;
  twist << 0.3, -0.8, 0.5, 1.0, 2.0, -0.5;
  Pose from;
  from.R = Eigen::AngleAxisd(0.7, Eigen::Vector3d(1, 2, 3).normalized()).toRotationMatrix();
  from.t = Eigen::Vector3d(0.1, -0.2, 4.0);
  const Pose to = geometry::Compose(from, geometry::Se3Exp(twist));
  EXPECT_LT(PoseDistance(geometry::InterpolatePose(from, to, 0), from), 1e-12);
  EXPECT_LT(PoseDistance(geometry::InterpolatePose(from, to, 1), to), 1e-9);
  for (const double s : {0.25, 0.5, 0.8}) {
    const Pose expected = geometry::Compose(from, geometry::Se3Exp(s * twist));
    EXPECT_LT(PoseDistance(geometry::InterpolatePose(from, to, s), expected), 1e-9) << s;
  }
}

TEST(PoseTrajectory, ChecksKeyframesAndInterpolatesBetweenThem) {
  PoseKeyframe a, b;
  a.t_us = 1000;
  b.t_us = 3000;
  b.pose.R = Eigen::AngleAxisd(1.0, Eigen::Vector3d::UnitZ()).toRotationMatrix();
  b.pose.t = Eigen::Vector3d(2, 0, 0);
  absl::StatusOr<PoseTrajectory> trajectory = PoseTrajectory::Create({a, b});
  ASSERT_TRUE(trajectory.ok()) << trajectory.status();
  EXPECT_LT(PoseDistance(trajectory->At(0), a.pose), 1e-12);     // held before
  EXPECT_LT(PoseDistance(trajectory->At(9000), b.pose), 1e-12);  // held after
  const Pose mid = trajectory->At(2000);
  EXPECT_NEAR(Eigen::AngleAxisd(mid.R).angle(), 0.5, 1e-9);

  EXPECT_FALSE(PoseTrajectory::Create({b, a}).ok());  // times go back
  EXPECT_FALSE(PoseTrajectory::Create({}).ok());
  PoseKeyframe skewed = b;
  skewed.pose.R(0, 0) += 0.01;
  const absl::Status status = PoseTrajectory::Create({a, skewed}).status();
  EXPECT_EQ(status.code(), absl::StatusCode::kInvalidArgument);
  EXPECT_NE(status.message().find("keyframe 1"), std::string::npos) << status;
}

TEST(SceneFiles, TrajectoryLinesParseAndErrorsNameTheLine) {
  const std::string good =
      "{\"t_us\": 0, \"R\": [[1,0,0],[0,1,0],[0,0,1]], \"t\": [0, 0, 5]}\n\n"
      "{\"t_us\": 10000, \"R\": [[1,0,0],[0,1,0],[0,0,1]], \"t\": [1, 0, 5]}\n";
  absl::StatusOr<PoseTrajectory> trajectory = ParseTrajectoryJsonl(good);
  ASSERT_TRUE(trajectory.ok()) << trajectory.status();
  EXPECT_EQ(trajectory->keyframes().size(), 2u);
  EXPECT_NEAR(trajectory->At(5000).t.x(), 0.5, 1e-12);
  // KeyframeToJson writes what ParseTrajectoryJsonl reads.
  absl::StatusOr<PoseTrajectory> again =
      ParseTrajectoryJsonl(KeyframeToJson(trajectory->keyframes()[0]).dump() + "\n" +
                           KeyframeToJson(trajectory->keyframes()[1]).dump());
  ASSERT_TRUE(again.ok());
  EXPECT_LT(PoseDistance(again->At(7000), trajectory->At(7000)), 1e-12);

  const std::string bad_t =
      good + "{\"t_us\": 20000, \"R\": [[1,0,0],[0,1,0],[0,0,1]], \"t\": [1]}";
  absl::Status status = ParseTrajectoryJsonl(bad_t).status();
  EXPECT_NE(status.message().find("line 4"), std::string::npos) << status;
  status = ParseTrajectoryJsonl("{\"t_us\": 1.5, \"R\": [], \"t\": [0,0,0]}").status();
  EXPECT_NE(status.message().find("t_us"), std::string::npos) << status;
  EXPECT_FALSE(ParseTrajectoryJsonl("not json").ok());
}

TEST(SceneFiles, CameraAndLandmarkShapes) {
  absl::StatusOr<objects::Camera> camera = ParseCameraJson(nlohmann::json::parse(
      R"({"width": 346, "height": 260, "K": [[292.5,0,172.6],[0,293.2,130.1],[0,0,1]],
          "dist": [-0.362, 0.115, 0.00096, 4.6e-6, 0.130]})"));
  ASSERT_TRUE(camera.ok()) << camera.status();
  EXPECT_EQ(camera->width, 346);
  EXPECT_EQ(camera->intrinsics.distortion.size(), 5u);
  EXPECT_FALSE(
      ParseCameraJson(
          nlohmann::json::parse(R"({"width": 0, "height": 260, "K": [[1,0,0],[0,1,0],[0,0,1]]})"))
          .ok());
  EXPECT_FALSE(
      ParseCameraJson(
          nlohmann::json::parse(R"({"width": 10, "height": 10, "K": [[-1,0,0],[0,1,0],[0,0,1]]})"))
          .ok());
  EXPECT_FALSE(ParseCameraJson(nlohmann::json::parse(
                                   R"({"width": 10, "height": 10, "K": [[1,0,0],[0,1,0],[0,0,1]],
                                       "dist": [1, 2, 3]})"))
                   .ok());
  absl::StatusOr<std::vector<Eigen::Vector3d>> points =
      ParseLandmarksJson(nlohmann::json::parse(R"({"points3d": [[1,2,3],[4,5,6]]})"));
  ASSERT_TRUE(points.ok());
  EXPECT_EQ(points->size(), 2u);
  EXPECT_FALSE(ParseLandmarksJson(nlohmann::json::parse(R"({"points3d": [[1,2]]})")).ok());
  EXPECT_FALSE(ParseLandmarksJson(nlohmann::json::parse(R"([1, 2, 3])")).ok());
}

TEST(TriangleMesh, ObjPolygonsIndexFormsAndErrors) {
  absl::StatusOr<objects::TriangleMesh> mesh = ParseObj(
      "# a unit square and a triangle\n"
      "o square\nv 0 0 0\nv 1 0 0\nv 1 1 0\nv 0 1 0\nvt 0 0\nvn 0 0 1\n"
      "f 1/1/1 2/1/1 3//1 4\n"
      "v 0 0 1\nf -1 1 2\n");
  ASSERT_TRUE(mesh.ok()) << mesh.status();
  EXPECT_EQ(mesh->vertices.size(), 5u);
  ASSERT_EQ(mesh->triangles.size(), 3u);
  EXPECT_EQ(mesh->triangles[2], (std::array<int, 3>{4, 0, 1}));

  absl::Status status = ParseObj("v 0 0 0\nv 1 0 0\nv 0 1 0\nf 1 2 7\n").status();
  EXPECT_NE(status.message().find("line 4"), std::string::npos) << status;
  EXPECT_FALSE(ParseObj("v 0 0 0\n").ok());             // no faces
  EXPECT_FALSE(ParseObj("v 0 nan 0\nf 1 1 1\n").ok());  // non-finite
  EXPECT_FALSE(ParseObj("v 0 0 0\nf 1 1\n").ok());      // too few corners
}

TEST(TriangleMesh, LoadsTheYcbMustardBottle) {
  const std::string path = test_support::SharedDataPath("meshes/mustard_bottle.obj");
  if (path.empty()) GTEST_SKIP() << "../shared/data/meshes/mustard_bottle.obj not present";
  absl::StatusOr<objects::TriangleMesh> mesh = LoadMesh(path);
  ASSERT_TRUE(mesh.ok()) << mesh.status();
  EXPECT_GT(mesh->triangles.size(), 10'000u);
  const auto [lo, hi] = Bounds(*mesh);
  // A bottle about 0.2 m tall (YCB meshes are in metres).
  EXPECT_GT((hi - lo).maxCoeff(), 0.1);
  EXPECT_LT((hi - lo).maxCoeff(), 0.4);
}

TEST(TriangleMesh, LoadsTheFreshWireframeAndLandmarks) {
  const std::string path = test_support::SharedDataPath("fresh/satty-4-far.json");
  if (path.empty()) GTEST_SKIP() << "../shared/data/fresh/satty-4-far.json not present";
  absl::StatusOr<objects::TriangleMesh> mesh = LoadMesh(path);
  ASSERT_TRUE(mesh.ok()) << mesh.status();
  EXPECT_EQ(mesh->vertices.size(), 508u);
  const nlohmann::json doc = nlohmann::json::parse(*io::ReadTextFile(path));
  size_t expected = 0;
  for (const auto& face : doc["wireframe_faces"]) expected += face.size() - 2;
  EXPECT_EQ(mesh->triangles.size(), expected);
  absl::StatusOr<std::vector<Eigen::Vector3d>> landmarks = LoadLandmarks(path);
  ASSERT_TRUE(landmarks.ok()) << landmarks.status();
  EXPECT_EQ(landmarks->size(), 18u);
}

// A square of side 2 at depth 10 facing the camera, which looks along +z.
objects::TriangleMesh Square() {
  return *ParseObj("v -1 -1 0\nv 1 -1 0\nv 1 1 0\nv -1 1 0\nf 1 2 3 4\n");
}

objects::Camera PinholeCamera(int width, int height, double f) {
  objects::Camera camera;
  camera.width = width;
  camera.height = height;
  camera.intrinsics.K << f, 0, (width - 1) / 2.0, 0, f, (height - 1) / 2.0, 0, 0, 1;
  return camera;
}

TEST(Renderer, ShadesFacesAndCoversTheProjectedArea) {
  const objects::Camera camera = PinholeCamera(64, 48, 100);
  ShadingOptions shading;
  shading.light_direction = Eigen::Vector3d(0, 0, -1);  // head-on
  shading.supersample = 4;
  absl::StatusOr<Renderer> renderer = Renderer::Create(camera, Square(), shading);
  ASSERT_TRUE(renderer.ok()) << renderer.status();
  Pose pose;
  pose.t = Eigen::Vector3d(0, 0, 10);
  std::vector<float> image;
  renderer->Render(pose, image);
  ASSERT_EQ(image.size(), 64u * 48u);
  EXPECT_EQ(renderer->triangles_drawn(), 2);
  // Centre: lit head-on, albedo · (ambient + (1 - ambient) · 1); corner: background.
  EXPECT_NEAR(image[24 * 64 + 32], shading.albedo, 1e-6);
  EXPECT_NEAR(image[0], shading.background, 1e-6);
  // The square projects to 20 x 20 pixels: the summed contrast over background equals it.
  double covered = 0;
  for (const float v : image)
    covered += (v - shading.background) / (shading.albedo - shading.background);
  EXPECT_NEAR(covered, 400.0, 1.0);
  // Turned by 60 degrees about y: dimmer (cos 60 of the direct part) and half as wide.
  pose.R = Eigen::AngleAxisd(M_PI / 3, Eigen::Vector3d::UnitY()).toRotationMatrix();
  renderer->Render(pose, image);
  EXPECT_NEAR(image[24 * 64 + 32], shading.albedo * (0.2 + 0.8 * 0.5), 1e-6);
}

TEST(Renderer, VisibilityFollowsDepthSensorAndCamera) {
  const objects::Camera camera = PinholeCamera(64, 48, 100);
  absl::StatusOr<Renderer> renderer = Renderer::Create(camera, Square(), ShadingOptions{});
  ASSERT_TRUE(renderer.ok());
  Pose pose;
  pose.t = Eigen::Vector3d(0, 0, 10);
  std::vector<float> image;
  renderer->Render(pose, image);
  const std::vector<Eigen::Vector3d> points = {
      {0.5, 0.5, 0},     // on the square
      {0.0, 0.0, 2.0},   // behind it (farther from the camera)
      {0.0, 0.0, -2.0},  // in front of it
      {30, 0, 0},        // outside the sensor
      {0, 0, -20},       // behind the camera
  };
  EXPECT_EQ(
      renderer->Visible(pose, points, geometry::ProjectToPixels(camera.intrinsics, pose, points)),
      (std::vector<uint8_t>{1, 0, 1, 0, 0}));
}

TEST(Renderer, DistortedImagesPutThingsWhereProjectPointsDoes) {
  objects::Camera camera;
  camera.width = 346;
  camera.height = 260;
  camera.intrinsics.K << 292.52, 0, 172.61, 0, 293.19, 130.125, 0, 0, 1;
  camera.intrinsics.distortion = {-0.362, 0.115, 0.00096, 4.6e-6, 0.130};  // E-POSE DAVIS346
  // A 0.2-wide square (about 6 px at depth 10): its centroid is its centre's image.
  objects::TriangleMesh square = Square();
  for (Eigen::Vector3d& v : square.vertices) v *= 0.1;
  // 8 x 8 samples a pixel: edges land within 1/16 px, so the centroid can be held to 0.1 px.
  ShadingOptions shading;
  shading.supersample = 8;
  absl::StatusOr<Renderer> renderer = Renderer::Create(camera, square, shading);
  ASSERT_TRUE(renderer.ok()) << renderer.status();
  // A small square seen off-centre, where the barrel distortion moves it by pixels.
  for (const Eigen::Vector3d& centre : {Eigen::Vector3d(4, 2.5, 10), Eigen::Vector3d(-3, -2, 9)}) {
    Pose pose;
    pose.t = centre;
    std::vector<float> image;
    renderer->Render(pose, image);
    double sum = 0, sx = 0, sy = 0;
    for (int y = 0; y < camera.height; ++y) {
      for (int x = 0; x < camera.width; ++x) {
        const double w = std::max(0.0, image[static_cast<size_t>(y) * camera.width + x] - 0.1);
        sum += w;
        sx += w * x;
        sy += w * y;
      }
    }
    ASSERT_GT(sum, 0);
    // The image's area centroid, from the projections of a fine grid on the square.
    constexpr int kGrid = 40;
    std::vector<Eigen::Vector3d> grid;
    for (int j = 0; j <= kGrid; ++j) {
      for (int i = 0; i <= kGrid; ++i)
        grid.emplace_back(0.2 * i / kGrid - 0.1, 0.2 * j / kGrid - 0.1, 0);
    }
    const std::vector<Eigen::Vector2d> p = geometry::ProjectToPixels(camera.intrinsics, pose, grid);
    Eigen::Vector2d weighted = Eigen::Vector2d::Zero();
    double area = 0;
    for (int j = 0; j < kGrid; ++j) {
      for (int i = 0; i < kGrid; ++i) {
        const auto at = [&](int a, int b) { return p[static_cast<size_t>(b * (kGrid + 1) + a)]; };
        const Eigen::Vector2d d1 = at(i + 1, j + 1) - at(i, j), d2 = at(i, j + 1) - at(i + 1, j);
        const double cell = 0.5 * std::abs(d1.x() * d2.y() - d1.y() * d2.x());
        weighted += cell * 0.25 * (at(i, j) + at(i + 1, j) + at(i, j + 1) + at(i + 1, j + 1));
        area += cell;
      }
    }
    const Eigen::Vector2d expected = weighted / area;
    const Eigen::Vector2d pinhole = (camera.intrinsics.K * centre).hnormalized();
    EXPECT_GT((expected - pinhole).norm(), 5.0);  // the distortion matters here
    EXPECT_LT((Eigen::Vector2d(sx / sum, sy / sum) - expected).norm(), 0.1)
        << sx / sum << "," << sy / sum << " vs " << expected.transpose();
  }
}

// A one-pixel sensor whose intensity follows exp(L(t)).
std::vector<events::CdEvent> RampEvents(ContrastModelOptions options,
                                        const std::vector<std::pair<int64_t, double>>& log_steps) {
  options.threshold_sigma = 0;
  options.leak_rate_hz = 0;
  absl::StatusOr<ContrastEventModel> model = ContrastEventModel::Create(1, 1, options);
  EXPECT_TRUE(model.ok());
  std::vector<events::CdEvent> out;
  for (const auto& [t, L] : log_steps) {
    const float intensity = static_cast<float>(std::exp(L));
    EXPECT_TRUE(model->AddFrame(std::span<const float>(&intensity, 1), t, out).ok());
  }
  return out;
}

TEST(ContrastEventModel, EventsAtInterpolatedThresholdCrossings) {
  ContrastModelOptions options;
  // L from ln(0.5) up by 1.1 over 1.1 ms: 5 ON crossings of 0.2, at 200 µs apart.
  const double L0 = std::log(0.5);
  std::vector<events::CdEvent> out = RampEvents(options, {{0, L0}, {1100, L0 + 1.1}});
  ASSERT_EQ(out.size(), 5u);
  for (size_t i = 0; i < out.size(); ++i) {
    EXPECT_EQ(out[i].t_us, static_cast<int64_t>(200 * (i + 1)));
    EXPECT_EQ(out[i].polarity, 1);
  }
  // Down by 0.5 over 500 µs: 2 OFF events (the third crossing would need 0.6).
  out = RampEvents(options, {{0, L0}, {500, L0 - 0.5}});
  ASSERT_EQ(out.size(), 2u);
  EXPECT_EQ(out[0].t_us, 200);
  EXPECT_EQ(out[1].t_us, 400);
  EXPECT_EQ(out[1].polarity, 0);
  // The remainder carries over: 0.1 more in the next frame completes the third.
  out = RampEvents(options, {{0, L0}, {500, L0 - 0.5}, {600, L0 - 0.6}});
  ASSERT_EQ(out.size(), 3u);
  EXPECT_EQ(out[2].t_us, 600);
}

TEST(ContrastEventModel, RefractoryPeriodDelaysCrossings) {
  ContrastModelOptions options;
  options.refractory_us = 300;
  const double L0 = std::log(0.5);
  // Crossings at 200, 400, 600, 800, 1000 µs; blind for 300 µs after each event, so the
  // held ones fire at 500, 800 and, at the frame's end, 1100.
  const std::vector<events::CdEvent> out = RampEvents(options, {{0, L0}, {1100, L0 + 1.1}});
  std::vector<int64_t> times;
  for (const auto& e : out) times.push_back(e.t_us);
  EXPECT_EQ(times, (std::vector<int64_t>{200, 500, 800, 1100}));
}

TEST(ContrastEventModel, MismatchLeakAndShotNoiseRates) {
  ContrastModelOptions options;
  options.leak_rate_hz = 20;
  options.leak_jitter = 0;
  options.threshold_sigma = 0.03;
  const int width = 100, height = 100;
  absl::StatusOr<ContrastEventModel> model = ContrastEventModel::Create(width, height, options);
  ASSERT_TRUE(model.ok());
  const std::vector<float> grey(width * height, 0.5f);
  std::vector<events::CdEvent> out;
  for (int64_t t = 0; t <= 1'000'000; t += 1000) ASSERT_TRUE(model->AddFrame(grey, t, out).ok());
  // A static scene with leak only: ON events at ~20 Hz per pixel.
  const double rate = static_cast<double>(out.size()) / (width * height);
  EXPECT_NEAR(rate, 20.0, 1.5);
  for (const auto& e : out) EXPECT_EQ(e.polarity, 1);
  ASSERT_TRUE(std::is_sorted(out.begin(), out.end(),
                             [](const auto& a, const auto& b) { return a.t_us < b.t_us; }));

  ContrastModelOptions noisy;
  noisy.leak_rate_hz = 0;
  noisy.shot_noise_rate_hz = 50;
  model = ContrastEventModel::Create(width, height, noisy);
  ASSERT_TRUE(model.ok());
  out.clear();
  for (int64_t t = 0; t <= 200'000; t += 1000) ASSERT_TRUE(model->AddFrame(grey, t, out).ok());
  // 50 Hz x 10^4 pixels x 0.2 s = 10^5 expected (Poisson: sigma ~316).
  EXPECT_NEAR(static_cast<double>(out.size()), 1e5, 2000);
  EXPECT_EQ(model->stats().noise_events, static_cast<int64_t>(out.size()));
  const auto on = std::count_if(out.begin(), out.end(), [](const auto& e) { return e.polarity; });
  EXPECT_NEAR(static_cast<double>(on) / static_cast<double>(out.size()), 0.5, 0.01);

  EXPECT_FALSE(model->AddFrame(grey, 200'000, out).ok());  // time must increase
  EXPECT_FALSE(model->AddFrame(std::vector<float>(5, 0.5f), 300'000, out).ok());
  ContrastModelOptions bad;
  bad.threshold_on = 0;
  EXPECT_FALSE(ContrastEventModel::Create(4, 4, bad).ok());
}

struct SimulationRun {
  SimulationStats stats;
  events::CollectingSink events;
  std::vector<TruthRecord> truth;
};

SimulationRun RunSimulation(const Scene& scene, const SimulationOptions& options) {
  SimulationRun run;
  absl::StatusOr<SimulationStats> stats =
      Simulate(scene, options, run.events, [&](const TruthRecord& r) { run.truth.push_back(r); });
  EXPECT_TRUE(stats.ok()) << stats.status();
  if (stats.ok()) run.stats = *stats;
  return run;
}

TEST(Simulate, DefaultSceneEventsMatchItsGroundTruth) {
  const Scene scene = DefaultScene();
  SimulationOptions options;
  options.contrast.leak_rate_hz = 0;  // every event from the moving object
  const SimulationRun run = RunSimulation(scene, options);
  const std::vector<events::CdEvent>& ev = run.events.events;
  ASSERT_GT(ev.size(), 10'000u);
  EXPECT_TRUE(std::is_sorted(ev.begin(), ev.end(),
                             [](const auto& a, const auto& b) { return a.t_us < b.t_us; }));
  const auto on = std::count_if(ev.begin(), ev.end(), [](const auto& e) { return e.polarity; });
  EXPECT_GT(on, static_cast<std::ptrdiff_t>(ev.size() / 5));
  EXPECT_LT(on, static_cast<std::ptrdiff_t>(ev.size() * 4 / 5));

  // One truth record per stack end in [50 ms, 1 s]: 96 at stride 1.
  ASSERT_EQ(run.truth.size(), 96u);
  EXPECT_EQ(run.stats.origin_us, 0);
  int visible = 0, hidden = 0;
  for (size_t k = 0; k < run.truth.size(); ++k) {
    const TruthRecord& r = run.truth[k];
    EXPECT_EQ(r.t_us, 50'000 + 10'000 * static_cast<int64_t>(k));
    EXPECT_EQ(r.start_t_us, r.t_us - 50'000);
    EXPECT_LT(PoseDistance(r.pose, scene.trajectory.At(r.t_us)), 1e-12);
    const auto expected =
        geometry::ProjectToPixels(scene.camera.intrinsics, r.pose, scene.landmarks);
    for (size_t i = 0; i < expected.size(); ++i) {
      EXPECT_LT((r.points2d[i] - expected[i]).norm(), 1e-9);
      (r.visible[i] ? visible : hidden)++;
    }
  }
  // A box shows at most 7 of its corners: some landmarks are always hidden.
  EXPECT_GT(visible, 0);
  EXPECT_GT(hidden, static_cast<int>(run.truth.size()));

  // Without noise, every event lies where the object is: within 2 px of the box of the mesh's
  // projection at the event's time (frames are at most 0.5 px of motion apart).
  int outside = 0;
  int64_t box_t = -1;
  Eigen::AlignedBox2d box;
  for (const auto& e : ev) {
    if (e.t_us != box_t) {
      box_t = e.t_us;
      box.setEmpty();
      for (const auto& p : geometry::ProjectToPixels(
               scene.camera.intrinsics, scene.trajectory.At(e.t_us), scene.mesh.vertices)) {
        box.extend(p);
      }
      box.extend(box.min() - Eigen::Vector2d(2, 2));
      box.extend(box.max() + Eigen::Vector2d(2, 2));
    }
    if (!box.contains(Eigen::Vector2d(e.x, e.y))) ++outside;
  }
  EXPECT_EQ(outside, 0);

  // The same run again gives the same events (seeded mismatch).
  const SimulationRun again = RunSimulation(scene, options);
  EXPECT_EQ(again.events.events, ev);
}

TEST(Simulate, StacksOfItsEventsEndAtTheTruthTimes) {
  const Scene scene = DefaultScene();
  SimulationOptions options;
  options.frames = 3;
  options.stride = 2;
  SimulationRun run = RunSimulation(scene, options);
  events::StackOptions stack_options;
  stack_options.frame_us = options.frame_us;
  stack_options.frames = options.frames;
  stack_options.stride = options.stride;
  stack_options.sensor = {scene.camera.width, scene.camera.height};
  stack_options.origin_us = run.stats.origin_us;
  std::vector<int64_t> stack_ends;
  std::vector<int64_t> stack_events;
  events::EventStacker stacker(stack_options, [&](const events::EventStack& s) {
    stack_ends.push_back(s.end_t_us);
    stack_events.push_back(s.events);
  });
  stacker.OnEvents(run.events.events);
  stacker.AdvanceTo(scene.trajectory.end_us() + 1);
  stacker.Finish();
  std::vector<int64_t> truth_ends;
  for (const auto& r : run.truth) truth_ends.push_back(r.t_us);
  EXPECT_EQ(stack_ends, truth_ends);
  for (const int64_t n : stack_events) EXPECT_GT(n, 0);
}

TEST(Simulate, RejectsBadOptionsAndStillTrajectories) {
  Scene scene = DefaultScene();
  events::CollectingSink sink;
  SimulationOptions options;
  options.frames = 0;
  EXPECT_EQ(Simulate(scene, options, sink, [](const TruthRecord&) {}).status().code(),
            absl::StatusCode::kInvalidArgument);
  options = {};
  options.shading.supersample = 0;
  EXPECT_FALSE(Simulate(scene, options, sink, [](const TruthRecord&) {}).ok());
  Scene still{scene.mesh, scene.landmarks, scene.camera,
              *PoseTrajectory::Create({scene.trajectory.keyframes()[0]})};
  EXPECT_FALSE(Simulate(still, SimulationOptions{}, sink, [](const TruthRecord&) {}).ok());
}

TEST(Simulate, FreshSpacecraftAlongItsAnnotatedPoses) {
  const std::string path = test_support::SharedDataPath("fresh/satty-4-far.json");
  if (path.empty()) GTEST_SKIP() << "../shared/data/fresh/satty-4-far.json not present";
  const nlohmann::json doc = nlohmann::json::parse(*io::ReadTextFile(path));
  // Five annotated poses, 50 ms apart (the spacing is ours: the file has no times).
  std::vector<PoseKeyframe> keyframes;
  for (int i = 0; i < 5; ++i) {
    const auto& pose = doc["annotations"][static_cast<size_t>(i) * 10]["pose"];
    PoseKeyframe k;
    k.t_us = i * 50'000;
    for (int r = 0; r < 3; ++r) {
      for (int c = 0; c < 3; ++c) k.pose.R(r, c) = pose[r][c].get<double>();
      k.pose.t[r] = pose[r][3].get<double>();
    }
    keyframes.push_back(k);
  }
  absl::StatusOr<PoseTrajectory> trajectory = PoseTrajectory::Create(keyframes);
  ASSERT_TRUE(trajectory.ok()) << trajectory.status();
  objects::Camera camera;
  camera.width = 800;
  camera.height = 720;
  for (int r = 0; r < 3; ++r) {
    for (int c = 0; c < 3; ++c) camera.intrinsics.K(r, c) = doc["intrinsics"][r][c].get<double>();
  }
  Scene scene{*LoadMesh(path), *LoadLandmarks(path), camera, *trajectory};
  SimulationOptions options;
  options.stride = 5;
  const SimulationRun run = RunSimulation(scene, options);
  ASSERT_EQ(run.truth.size(), 4u);  // ends at 50, 100, 150, 200 ms: the keyframes
  for (size_t k = 0; k < run.truth.size(); ++k) {
    const auto& keypoints = doc["annotations"][(k + 1) * 10]["keypoints"];
    int visible = 0;
    for (size_t i = 0; i < 18; ++i) {
      const Eigen::Vector2d annotated(keypoints[i][0].get<double>(), keypoints[i][1].get<double>());
      // The annotations are these projections (float poses, re-orthonormalized here).
      EXPECT_LT((run.truth[k].points2d[i] - annotated).norm(), 0.01) << "frame " << k;
      visible += run.truth[k].visible[i];
    }
    EXPECT_GT(visible, 6);
    EXPECT_LT(visible, 18);
  }
  EXPECT_GT(run.events.events.size(), 10'000u);
}

}  // namespace
}  // namespace neuropose::sim
