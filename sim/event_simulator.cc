#include "sim/event_simulator.h"

#include <algorithm>
#include <chrono>
#include <cmath>
#include <map>

#include "absl/strings/str_cat.h"
#include "base/status_macros.h"
#include "geometry/camera.h"
#include "io/json_numbers.h"

namespace neuropose::sim {
namespace {

using Clock = std::chrono::steady_clock;

double SecondsSince(Clock::time_point start) {
  return std::chrono::duration<double>(Clock::now() - start).count();
}

int64_t FloorToGrid(int64_t t, int64_t step) {
  const int64_t q = t / step;
  return (q * step > t ? q - 1 : q) * step;
}

// The vertices whose image motion bounds the frame interval: at most ~512, spread over the
// mesh, plus the landmarks.
std::vector<Eigen::Vector3d> MotionProbes(const Scene& scene) {
  std::vector<Eigen::Vector3d> probes;
  const size_t stride = std::max<size_t>(1, scene.mesh.vertices.size() / 512);
  for (size_t i = 0; i < scene.mesh.vertices.size(); i += stride) {
    probes.push_back(scene.mesh.vertices[i]);
  }
  probes.insert(probes.end(), scene.landmarks.begin(), scene.landmarks.end());
  return probes;
}

// The probes' homogeneous ideal pinhole images K (R X + t).
std::vector<Eigen::Vector3d> ProbeImages(const Eigen::Matrix3d& K, const geometry::Pose& pose,
                                         const std::vector<Eigen::Vector3d>& probes) {
  std::vector<Eigen::Vector3d> images;
  images.reserve(probes.size());
  for (const Eigen::Vector3d& X : probes) images.push_back(K * (pose.R * X + pose.t));
  return images;
}

// Largest image displacement, in pixels, of the probes in front of the camera in both poses:
// `from` their images at the current pose, `to` the candidate next pose.
double MaxImageMotion(const std::vector<Eigen::Vector3d>& from, const Eigen::Matrix3d& K,
                      const geometry::Pose& to, const std::vector<Eigen::Vector3d>& probes) {
  double largest = 0;
  for (size_t i = 0; i < probes.size(); ++i) {
    const Eigen::Vector3d xb = K * (to.R * probes[i] + to.t);
    if (from[i].z() <= 0 || xb.z() <= 0) continue;
    largest = std::max(largest, (from[i].hnormalized() - xb.hnormalized()).norm());
  }
  return largest;
}

}  // namespace

absl::Status ValidateSimulationOptions(const SimulationOptions& o) {
  if (o.frame_us < kMinFrameUs || o.frame_us > events::kMaxFrameUs || o.frames < 1 ||
      o.frames > 1024 || o.stride < 1 || o.stride > events::kMaxStride) {
    return absl::InvalidArgumentError(
        absl::StrCat("stack frames must be ", kMinFrameUs, "..", events::kMaxFrameUs,
                     " us, frames 1..1024 and the stride 1..", events::kMaxStride));
  }
  if (!(o.max_pixel_step > 0) || !std::isfinite(o.max_pixel_step)) {
    return absl::InvalidArgumentError("max_pixel_step must be > 0");
  }
  if (o.min_frame_interval_us < 1 || o.max_frame_interval_us < o.min_frame_interval_us) {
    return absl::InvalidArgumentError(
        "frame intervals must satisfy 1 <= min_frame_interval_us <= max_frame_interval_us");
  }
  return ValidateContrastModelOptions(o.contrast);
}

nlohmann::json TruthToJson(const TruthRecord& record) {
  nlohmann::json points = nlohmann::json::array();
  for (const Eigen::Vector2d& p : record.points2d) points.push_back({p.x(), p.y()});
  nlohmann::json visible = nlohmann::json::array();
  for (const uint8_t v : record.visible) visible.push_back(v != 0);
  return {{"stack", record.stack},
          {"start_t_us", record.start_t_us},
          {"t_us", record.t_us},
          {"R", io::NumberRows(record.pose.R)},
          {"t", {record.pose.t.x(), record.pose.t.y(), record.pose.t.z()}},
          {"points2d", points},
          {"visible", visible}};
}

absl::StatusOr<SimulationStats> Simulate(const Scene& scene, const SimulationOptions& options,
                                         events::EventSink& events, const TruthConsumer& truth) {
  RETURN_IF_ERROR(ValidateSimulationOptions(options));
  for (const Eigen::Vector3d& X : scene.landmarks) {
    if (!X.allFinite()) return absl::InvalidArgumentError("a landmark is not finite");
  }
  ASSIGN_OR_RETURN(Renderer renderer, Renderer::Create(scene.camera, scene.mesh, options.shading));
  ASSIGN_OR_RETURN(
      ContrastEventModel model,
      ContrastEventModel::Create(scene.camera.width, scene.camera.height, options.contrast));

  const PoseTrajectory& trajectory = scene.trajectory;
  const int64_t start = trajectory.start_us();
  const int64_t end = trajectory.end_us();
  if (end <= start) {
    return absl::InvalidArgumentError("the trajectory spans no time: give two keyframes or more");
  }
  // Unsigned: a span past 2^63 us is too long too.
  if (static_cast<uint64_t>(end) - static_cast<uint64_t>(start) >
      static_cast<uint64_t>(kMaxSimulatedUs)) {
    return absl::InvalidArgumentError(absl::StrCat(
        "the trajectory spans ", (static_cast<double>(end) - static_cast<double>(start)) * 1e-6,
        " s; the simulator renders at most ", kMaxSimulatedUs / 1'000'000, " s"));
  }
  SimulationStats stats;
  stats.origin_us = FloorToGrid(start, options.frame_us);
  int64_t next_stack = 0;
  const auto stack_end = [&](int64_t k) {
    return stats.origin_us + (k * options.stride + options.frames) * options.frame_us;
  };
  const std::vector<Eigen::Vector3d> probes = MotionProbes(scene);
  const Eigen::Matrix3d& K = scene.camera.intrinsics.K;

  std::vector<float> intensity;
  std::vector<events::CdEvent> batch;
  int64_t t = start;
  geometry::Pose pose = trajectory.At(t);
  for (;;) {
    Clock::time_point tick = Clock::now();
    renderer.Render(pose, intensity);
    stats.render_seconds += SecondsSince(tick);
    ++stats.rendered_frames;
    tick = Clock::now();
    batch.clear();
    RETURN_IF_ERROR(model.AddFrame(intensity, t, batch));
    stats.model_seconds += SecondsSince(tick);
    if (!batch.empty()) {
      stats.events += static_cast<int64_t>(batch.size());
      events.OnEvents(batch);
    }
    if (t == stack_end(next_stack)) {
      TruthRecord record;
      record.stack = next_stack;
      record.t_us = t;
      record.start_t_us = t - static_cast<int64_t>(options.frames) * options.frame_us;
      record.pose = pose;
      record.points2d = geometry::ProjectToPixels(scene.camera.intrinsics, pose, scene.landmarks);
      record.visible = renderer.Visible(pose, scene.landmarks, record.points2d);
      truth(record);
      ++stats.truth_records;
      ++next_stack;
    }
    if (t >= end) break;
    // The next frame time: bounded by the interval limits, the next truth time and the end,
    // shortened while the image would move more than max_pixel_step.
    const int64_t limit = std::min({t + options.max_frame_interval_us, stack_end(next_stack), end});
    int64_t next = limit;
    geometry::Pose next_pose = trajectory.At(next);
    const std::vector<Eigen::Vector3d> current = ProbeImages(K, pose, probes);
    for (int attempt = 0; attempt < 8 && next - t > options.min_frame_interval_us; ++attempt) {
      const double motion = MaxImageMotion(current, K, next_pose, probes);
      if (motion <= options.max_pixel_step) break;
      const double scale = 0.9 * options.max_pixel_step / motion;
      next = t + std::max<int64_t>(options.min_frame_interval_us,
                                   static_cast<int64_t>(static_cast<double>(next - t) * scale));
      next_pose = trajectory.At(next);
    }
    t = next;
    pose = next_pose;
  }
  stats.contrast = model.stats();
  return stats;
}

absl::StatusOr<SimulationStats> SimulateStacks(const Scene& scene, const SimulationOptions& options,
                                               const StackWithTruthConsumer& consumer) {
  events::CollectingSink sink;
  std::map<int64_t, TruthRecord> truth;
  absl::StatusOr<SimulationStats> stats =
      Simulate(scene, options, sink, [&](const TruthRecord& r) { truth.emplace(r.t_us, r); });
  if (!stats.ok()) return stats;
  events::StackOptions stack_options;
  stack_options.frame_us = options.frame_us;
  stack_options.frames = options.frames;
  stack_options.stride = options.stride;
  stack_options.sensor = {scene.camera.width, scene.camera.height};
  stack_options.origin_us = stats->origin_us;
  events::EventStacker stacker(stack_options, [&](const events::EventStack& stack) {
    if (const auto record = truth.find(stack.end_t_us); record != truth.end()) {
      consumer(stack, record->second);
    }
  });
  stacker.OnEvents(sink.events);
  stacker.AdvanceTo(scene.trajectory.end_us() + 1);
  stacker.Finish();
  return stats;
}

}  // namespace neuropose::sim
