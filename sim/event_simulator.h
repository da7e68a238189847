// The event-camera simulator: renders a scene along its trajectory, turns the intensity frames
// into events (ContrastEventModel) and gives the ground truth at every stack end time.
//
// Rendering is adaptive (as ESIM samples by optic flow): the next frame is at most
// max_frame_interval_us later, less when the mesh would move more than max_pixel_step pixels
// in the image, never less than min_frame_interval_us, and a frame always falls on each stack
// end time so that the truth's visibility comes from a rendered depth.
//
// Stack times follow events::EventStacker with origin_us = floor(start / γ)·γ, start = the
// trajectory's first keyframe: stack k covers [origin + k·stride·γ, origin + (k·stride + J)·γ)
// and its truth is at the end time, for every end time up to the trajectory's last keyframe.
#pragma once

#include <cstdint>
#include <functional>
#include <vector>

#include <Eigen/Core>
#include <nlohmann/json.hpp>

#include "absl/status/statusor.h"
#include "events/event.h"
#include "events/event_stack.h"
#include "geometry/types.h"
#include "sim/contrast_event_model.h"
#include "sim/renderer.h"
#include "sim/scene.h"

namespace neuropose::sim {

// A stack frame shorter than this holds next to no events (the renderer steps 20 us and more).
inline constexpr int64_t kMinFrameUs = 100;
// The longest trajectory simulated: an hour of events is gigabytes already.
inline constexpr int64_t kMaxSimulatedUs = int64_t{3600} * 1'000'000;

struct SimulationOptions {
  ShadingOptions shading;
  ContrastModelOptions contrast;
  // Stacks whose end times get ground truth (the paper's γ = 10 ms, J = 5).
  int64_t frame_us = 10'000;
  int frames = 5;
  int stride = 1;
  double max_pixel_step = 0.5;
  int64_t min_frame_interval_us = 20;
  int64_t max_frame_interval_us = 2'000;
};

absl::Status ValidateSimulationOptions(const SimulationOptions& options);

struct TruthRecord {
  int64_t stack = 0;       // k
  int64_t start_t_us = 0;  // the stack's start (inclusive)
  int64_t t_us = 0;        // its end (exclusive), the time of the pose
  geometry::Pose pose;
  std::vector<Eigen::Vector2d> points2d;  // landmark projections, distortion included
  std::vector<uint8_t> visible;           // in front, inside the sensor and not occluded
};

// {"stack", "start_t_us", "t_us", "R", "t", "points2d", "visible"}: one JSON Lines record.
nlohmann::json TruthToJson(const TruthRecord& record);

struct SimulationStats {
  int64_t origin_us = 0;
  int64_t rendered_frames = 0;
  int64_t events = 0;
  int64_t truth_records = 0;
  double render_seconds = 0;  // wall time in Renderer::Render
  double model_seconds = 0;   // wall time in the contrast model
  ContrastModelStats contrast;
};

using TruthConsumer = std::function<void(const TruthRecord&)>;

// Events go to `events` in time order (sensor = the scene's camera), truth to `truth`.
// INVALID_ARGUMENT for bad options or scene parts.
absl::StatusOr<SimulationStats> Simulate(const Scene& scene, const SimulationOptions& options,
                                         events::EventSink& events, const TruthConsumer& truth);

// Simulates `scene` and hands over each event stack (γ, J and stride from `options`, aligned
// with the truth) that has a truth record, with that record: the training and evaluation
// datasets' unit. Memory: the sequence's events are kept until it is stacked.
using StackWithTruthConsumer =
    std::function<void(const events::EventStack& stack, const TruthRecord& truth)>;
absl::StatusOr<SimulationStats> SimulateStacks(const Scene& scene, const SimulationOptions& options,
                                               const StackWithTruthConsumer& consumer);

}  // namespace neuropose::sim
