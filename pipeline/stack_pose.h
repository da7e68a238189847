// Events to pose, one stack at a time: SPose predicts the landmarks of an event stack, a PnP
// backend solves the pose from them and the model's 3D landmarks. The caller owns the stream
// (an events::EventStacker, per file or per client stream) and hands each stack over here, so
// the CLI and the daemon run the same two stages.
#pragma once

#include <cstdint>
#include <memory>
#include <optional>
#include <string_view>
#include <vector>

#include "absl/status/statusor.h"
#include "backends/backend.h"
#include "cost/figures.h"
#include "events/event_stack.h"
#include "pipeline/pose_model.h"
#include "spose/executor.h"

namespace neuropose::pipeline {

struct StackPoseOptions {
  double threshold_px = 8.0;  // the PnP backend's inlier threshold
  // Landmarks whose SimCC confidence (product of the two axes' softmax peaks) is below this are
  // not given to PnP.
  double min_confidence = 0.0;
  // Hands each landmark's confidence to PnP as its prior (PnPProblem::weights), which NeuroPnP
  // v2 samples by.
  bool confidence_as_prior = true;
  uint64_t seed = 0;  // the PnP backend's hypothesis sampling
};

struct StackPose {
  int64_t stack = 0, start_t_us = 0, t_us = 0;  // the stack's index and span; t_us = its end
  int64_t events = 0;
  std::vector<spose::DecodedLandmark> landmarks;  // SPose's estimate, one per model landmark
  std::vector<int> used;                          // the landmarks given to PnP
  spose::SPoseOutput spose;                       // logits, per-layer activity, work counts
  // Each stage's wall time and energy (the modeled chip's dynamic + static energy when the stage
  // ran on one, else the CPU's, measured or modeled).
  double spose_ms = 0, pnp_ms = 0;
  cost::Energy spose_energy, pnp_energy;
  // The pose, or why there is none (NOT_FOUND: no pose explains the landmarks; FAILED_PRECONDITION:
  // too few confident landmarks). Inliers index the model's landmarks.
  absl::StatusOr<backends::SolveResult> solve = absl::UnknownError("not solved");
};

// SPose's executor for a backend name: the loihi2 executor for "loihi2", the cpu executor for
// any other (the classical solvers run SPose on cpu). INVALID_ARGUMENT when the loihi2
// datapath cannot run the network.
absl::StatusOr<std::unique_ptr<spose::SPoseExecutor>> MakeSPoseExecutor(
    const spose::SPoseNetwork& network, std::string_view backend);

// The PnP problem of SPose's landmarks: those at or above options.min_confidence, with the
// model's 3D points and camera. `used` lists the landmarks it holds, in order.
struct LandmarkProblem {
  geometry::PnPProblem problem;
  std::vector<int> used;
};
// FAILED_PRECONDITION when fewer than 4 landmarks are confident enough.
absl::StatusOr<LandmarkProblem> ProblemFromLandmarks(
    const PoseModel& model, const std::vector<spose::DecodedLandmark>& landmarks,
    const StackPoseOptions& options);

// The two stages apart, for a caller that runs them on different threads (the daemon runs
// SPose as a queued job's front stage and the solve on the pool's backend); EstimateStackPose
// runs both in one call.
//   Between them: the problem of stack `stack_index`'s landmarks (ProblemFromLandmarks, the
//   problem named after the stack).
absl::StatusOr<LandmarkProblem> StackProblem(const PoseModel& model,
                                             const std::vector<spose::DecodedLandmark>& landmarks,
                                             const StackPoseOptions& options, int64_t stack_index);
//   After the solve: its inliers index the problem's points; this maps them to the model's
//   landmarks (LandmarkProblem::used). An index past `used` (none a solve returns) is kept.
void InliersToLandmarks(const std::vector<int>& used, std::vector<int>& inliers);

// INVALID_ARGUMENT when the stack does not fit the model's network; a failed solve is reported
// in StackPose::solve, not as an error.
absl::StatusOr<StackPose> EstimateStackPose(const PoseModel& model, spose::SPoseExecutor& spose,
                                            const backends::PoseBackend& solver,
                                            const events::EventStack& stack,
                                            const StackPoseOptions& options = {});

}  // namespace neuropose::pipeline
