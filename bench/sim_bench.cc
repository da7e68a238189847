// The event simulator's speed on one core: rendered frames per second (the built-in scene, the
// FRESH spacecraft at 800 x 720, the 16k-triangle YCB mustard bottle through a distorted
// DAVIS346), the contrast model's pixel rate, and whole simulations in simulated seconds per
// wall-clock second. The FRESH and YCB cases skip without ../shared/data.
#include <cstdlib>
#include <filesystem>
#include <optional>
#include <string>
#include <vector>

#include <benchmark/benchmark.h>

#include "objects/object_catalog.h"
#include "objects/triangle_mesh.h"
#include "sim/contrast_event_model.h"
#include "sim/default_scene.h"
#include "sim/event_simulator.h"
#include "sim/renderer.h"
#include "sim/scene_files.h"

namespace neuropose::sim {
namespace {

using objects::Bounds;
using objects::LoadMesh;

std::string SharedData(const std::string& relative) {
  const std::string path = objects::SharedDataDirectory() + "/" + relative;
  return std::filesystem::exists(path) ? path : "";
}

// A scene around a mesh, framed by a camera, with the default scene's motion scaled to it.
std::optional<Scene> MeshScene(const std::string& relative) {
  const std::string path = SharedData(relative);
  if (path.empty()) return std::nullopt;
  absl::StatusOr<objects::TriangleMesh> mesh = LoadMesh(path);
  if (!mesh.ok()) return std::nullopt;
  objects::Camera camera;
  std::vector<PoseKeyframe> keyframes;
  const Scene reference = DefaultScene();
  if (relative.find("fresh") != std::string::npos) {
    camera.width = 800;
    camera.height = 720;
    camera.intrinsics.K << 1289.07, 0, 400, 0, 1289.07, 360, 0, 0, 1;
  } else {
    camera.width = 346;
    camera.height = 260;
    camera.intrinsics.K << 292.52, 0, 172.61, 0, 293.19, 130.125, 0, 0, 1;
    camera.intrinsics.distortion = {-0.362, 0.115, 0.00096, 4.6e-6, 0.130};
  }
  // The object at a depth where it fills about half the image, tumbling as the default scene.
  const auto [lo, hi] = Bounds(*mesh);
  const Eigen::Vector3d centre = 0.5 * (lo + hi);
  const double size = (hi - lo).norm();
  const double depth = 2.0 * size * camera.intrinsics.K(0, 0) / camera.width;
  for (const PoseKeyframe& k : reference.trajectory.keyframes()) {
    PoseKeyframe scaled = k;
    scaled.pose.t = -(k.pose.R * centre) + Eigen::Vector3d(0, 0, depth);
    keyframes.push_back(scaled);
  }
  return Scene{*std::move(mesh), {centre}, camera, *PoseTrajectory::Create(keyframes)};
}

std::optional<Scene> SceneNamed(int which) {
  if (which == 0) return DefaultScene();
  return MeshScene(which == 1 ? "fresh/satty-4-far.json" : "meshes/mustard_bottle.obj");
}

const char* kSceneNames[] = {"builtin_346x260", "fresh_800x720", "ycb_mustard_346x260_distorted"};

void BM_RenderFrame(benchmark::State& state) {
  const std::optional<Scene> scene = SceneNamed(static_cast<int>(state.range(0)));
  if (!scene) {
    state.SkipWithError("../shared/data absent");
    return;
  }
  state.SetLabel(kSceneNames[state.range(0)]);
  ShadingOptions shading;
  shading.supersample = static_cast<int>(state.range(1));
  absl::StatusOr<Renderer> renderer = Renderer::Create(scene->camera, scene->mesh, shading);
  std::vector<float> image;
  int64_t t = 0;
  for (auto _ : state) {
    renderer->Render(scene->trajectory.At(t), image);
    benchmark::DoNotOptimize(image.data());
    t = (t + 1000) % scene->trajectory.end_us();
  }
  state.counters["frames_per_s"] =
      benchmark::Counter(static_cast<double>(state.iterations()), benchmark::Counter::kIsRate);
}
BENCHMARK(BM_RenderFrame)
    ->ArgsProduct({{0, 1, 2}, {1, 2}})
    ->ArgNames({"scene", "supersample"})
    ->Unit(benchmark::kMillisecond);

void BM_ContrastModel(benchmark::State& state) {
  const int width = 800, height = 720;
  absl::StatusOr<ContrastEventModel> model =
      ContrastEventModel::Create(width, height, ContrastModelOptions{});
  // Two frames alternating: a moving gradient, so about a tenth of the pixels fire each time.
  std::vector<float> a(width * height), b(width * height);
  for (int y = 0; y < height; ++y) {
    for (int x = 0; x < width; ++x) {
      a[y * width + x] = 0.1f + 0.8f * static_cast<float>(x % 100) / 100.f;
      b[y * width + x] = 0.1f + 0.8f * static_cast<float>((x + 3) % 100) / 100.f;
    }
  }
  std::vector<events::CdEvent> out;
  int64_t t = 0;
  int64_t events = 0;
  for (auto _ : state) {
    out.clear();
    t += 1000;
    (void)model->AddFrame((t / 1000) % 2 ? a : b, t, out);
    events += static_cast<int64_t>(out.size());
  }
  state.counters["pixels_per_s"] = benchmark::Counter(
      static_cast<double>(state.iterations()) * width * height, benchmark::Counter::kIsRate);
  state.counters["events_per_s"] =
      benchmark::Counter(static_cast<double>(events), benchmark::Counter::kIsRate);
}
BENCHMARK(BM_ContrastModel)->Unit(benchmark::kMillisecond);

class DiscardSink : public events::EventSink {
 public:
  void OnEvents(std::span<const events::CdEvent> e) override {
    count += static_cast<int64_t>(e.size());
  }
  void OnTriggers(std::span<const events::TriggerEvent>) override {}
  int64_t count = 0;
};

void BM_Simulate(benchmark::State& state) {
  const std::optional<Scene> scene = SceneNamed(static_cast<int>(state.range(0)));
  if (!scene) {
    state.SkipWithError("../shared/data absent");
    return;
  }
  state.SetLabel(kSceneNames[state.range(0)]);
  int64_t frames = 0, events = 0;
  for (auto _ : state) {
    DiscardSink sink;
    absl::StatusOr<SimulationStats> stats =
        Simulate(*scene, SimulationOptions{}, sink, [](const TruthRecord&) {});
    frames += stats->rendered_frames;
    events += stats->events;
  }
  const double simulated_s = static_cast<double>(scene->trajectory.end_us()) * 1e-6;
  state.counters["simulated_s_per_s"] = benchmark::Counter(
      simulated_s * static_cast<double>(state.iterations()), benchmark::Counter::kIsRate);
  state.counters["frames_per_s"] =
      benchmark::Counter(static_cast<double>(frames), benchmark::Counter::kIsRate);
  state.counters["events_per_s"] =
      benchmark::Counter(static_cast<double>(events), benchmark::Counter::kIsRate);
}
BENCHMARK(BM_Simulate)->DenseRange(0, 2)->ArgName("scene")->Unit(benchmark::kMillisecond);

}  // namespace
}  // namespace neuropose::sim

BENCHMARK_MAIN();
