#include "pipeline/stack_pose.h"

#include "absl/strings/str_cat.h"
#include "backends/cpu/spose_cpu_executor.h"
#include "backends/loihi2/energy_model.h"
#include "backends/loihi2/spose_loihi2_executor.h"
#include "base/status_macros.h"

namespace neuropose::pipeline {
namespace {

// A stage's energy: the modeled chip's dynamic + static energy when the stage ran on one, else
// what the CPU meter read.
cost::Energy StageEnergy(const cost::ChipFigures* chip, const backends::CpuEnergyMeter& meter) {
  if (chip == nullptr) return meter.Read();
  return {.joules = chip->dynamic_energy_j + chip->static_energy_j,
          .source = chip->source,
          .detail = absl::StrCat("chip dynamic + static energy, profile ", chip->profile)};
}

}  // namespace

absl::StatusOr<std::unique_ptr<spose::SPoseExecutor>> MakeSPoseExecutor(
    const spose::SPoseNetwork& network, std::string_view backend) {
  if (backend == "loihi2") {
    ASSIGN_OR_RETURN(std::unique_ptr<backends::loihi2::SPoseLoihi2Executor> loihi,
                     backends::loihi2::SPoseLoihi2Executor::Create(network));
    return std::unique_ptr<spose::SPoseExecutor>(std::move(loihi));
  }
  return std::make_unique<backends::cpu::SPoseCpuExecutor>(network);
}

absl::StatusOr<LandmarkProblem> ProblemFromLandmarks(
    const PoseModel& model, const std::vector<spose::DecodedLandmark>& landmarks,
    const StackPoseOptions& options) {
  LandmarkProblem out;
  out.problem.camera = model.camera;
  out.problem.threshold_px = options.threshold_px;
  for (size_t i = 0; i < landmarks.size() && i < model.points3d.size(); ++i) {
    if (landmarks[i].confidence < options.min_confidence) continue;
    out.used.push_back(static_cast<int>(i));
    out.problem.points2d.push_back(landmarks[i].point);
    out.problem.points3d.push_back(model.points3d[i]);
    if (options.confidence_as_prior) out.problem.weights.push_back(landmarks[i].confidence);
  }
  if (out.problem.points2d.size() < 4) {
    return absl::FailedPreconditionError(
        absl::StrCat(out.problem.points2d.size(), " landmarks at confidence ",
                     options.min_confidence, " or more; PnP needs 4"));
  }
  return out;
}

absl::StatusOr<LandmarkProblem> StackProblem(const PoseModel& model,
                                             const std::vector<spose::DecodedLandmark>& landmarks,
                                             const StackPoseOptions& options, int64_t stack_index) {
  ASSIGN_OR_RETURN(LandmarkProblem problem, ProblemFromLandmarks(model, landmarks, options));
  problem.problem.id = absl::StrCat("stack ", stack_index);
  return problem;
}

void InliersToLandmarks(const std::vector<int>& used, std::vector<int>& inliers) {
  for (int& i : inliers) {
    if (i >= 0 && static_cast<size_t>(i) < used.size()) i = used[static_cast<size_t>(i)];
  }
}

absl::StatusOr<StackPose> EstimateStackPose(const PoseModel& model, spose::SPoseExecutor& spose,
                                            const backends::PoseBackend& solver,
                                            const events::EventStack& stack,
                                            const StackPoseOptions& options) {
  StackPose out;
  out.stack = stack.index;
  out.start_t_us = stack.start_t_us;
  out.t_us = stack.end_t_us;
  out.events = stack.events;

  if (stack.events == 0) {
    out.solve = absl::FailedPreconditionError("the stack has no events: no pose");
    return out;
  }
  backends::CpuEnergyMeter meter(backends::loihi2::HostCpuPowerOf());
  const backends::Stopwatch watch;
  absl::StatusOr<spose::SPoseOutput> landmarks = spose.Run(stack);
  if (!landmarks.ok()) return landmarks.status();
  out.spose_ms = watch.ElapsedMs();
  out.spose_energy = StageEnergy(landmarks->chip ? &*landmarks->chip : nullptr, meter);
  out.spose = *std::move(landmarks);
  out.landmarks = out.spose.landmarks;

  absl::StatusOr<LandmarkProblem> problem =
      StackProblem(model, out.landmarks, options, stack.index);
  if (!problem.ok()) {
    out.solve = problem.status();
    return out;
  }
  out.used = problem->used;
  meter.Restart();
  const backends::Stopwatch solve_watch;
  out.solve = solver.Solve(problem->problem, options.seed);
  out.pnp_ms = solve_watch.ElapsedMs();
  out.pnp_energy =
      StageEnergy(out.solve.ok() && out.solve->chip ? &*out.solve->chip : nullptr, meter);
  if (out.solve.ok()) InliersToLandmarks(out.used, out.solve->inliers);
  return out;
}

}  // namespace neuropose::pipeline
