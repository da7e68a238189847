// The paper's validation experiment (Sec. "Correctness of NeuroPnP"): for every object and
// outlier ratio eta, `runs` repetitions of `instances_per_object` perturbed PnP instances, each
// solved by every method; AUC of inlier/outlier separation, rotation and translation errors,
// averaged per run and reported as mean and std across the runs.
#pragma once

#include <cstdint>
#include <functional>
#include <string>
#include <vector>

#include "absl/status/statusor.h"
#include "backends/backend.h"
#include "eval/instances.h"
#include "eval/statistics.h"

namespace neuropose::eval {

struct ExperimentObject {
  // Needs landmarks and at least one pose; keypoints, when given, must be one exact projection
  // per pose (otherwise they are computed from the poses).
  ObjectScene scene;
  NoiseSetting setting;
};

struct Method {
  std::string label;  // unique within an experiment
  // Not owned; must outlive RunExperiment. Solve is called concurrently when threads > 1.
  const backends::PoseBackend* backend = nullptr;
};

struct ExperimentConfig {
  // Fractions in [0, 1) of displaced points (the paper's eta / 100).
  std::vector<double> outlier_ratios = {0.1, 0.2, 0.3, 0.4, 0.5};
  // Instance k of an object is perturbed from pose k % poses (the same poses in every run).
  int instances_per_object = 20;
  int runs = 10;
  uint64_t seed = 1;
  // Worker threads; the numbers (except times) do not depend on it.
  int threads = 1;
  // Optional: called after each finished instance with (done, total), one call at a time.
  std::function<void(int64_t, int64_t)> progress;
};

// One number's mean and sample standard deviation (n - 1; 0 for a single value).
// Metrics of one solve, or their mean over a run's instances.
struct SolveMetrics {
  // AUC of the reprojection error (px, under the method's final pose) as an outlier score.
  double auc = 0;
  double rotation_error_deg = 0;
  // ||t - t_truth|| in the object's length unit, and divided by ||t_truth||.
  double translation_error = 0;
  double relative_translation_error = 0;
  // SolveResult::compute_ms, or the wall time to the error for a failed solve.
  double time_ms = 0;
};

// A failed solve (an error status) enters every mean as rotation error 180 deg, AUC 0.5,
// translation error ||t_truth|| (relative 1): failures are penalized, not dropped.
struct RowStats {
  // Across runs of the per-run means over instances.
  MeanStd auc;
  MeanStd rotation_error_deg;
  MeanStd translation_error;
  MeanStd relative_translation_error;
  MeanStd time_ms;
  // Over all runs x instances solves.
  double median_rotation_error_deg = 0;
  double mean_time_ms = 0;
  double fraction_rotation_below_1deg = 0;
  int solves = 0;
  int failures = 0;
  // Status of the first failed solve (in run, instance order), empty without failures.
  std::string first_failure;
  // Calibration of the poses' covariances (geometry/pose_covariance.h) over the solves that
  // have one: the share whose squared Mahalanobis error eᵀΣ⁻¹e is within χ²(6)'s 95% bound
  // (about 0.95 when calibrated), and that error's median (5.35 for χ²(6)); NaN without any.
  int with_covariance = 0;
  double coverage95 = 0;
  double median_mahalanobis2 = 0;
  // One entry per run: means over its instances.
  std::vector<SolveMetrics> per_run;
};

struct ExperimentRow {
  std::string object;
  std::string setting;
  std::string length_unit;
  std::string method;
  std::string backend;  // PoseBackend::name()
  double outlier_ratio = 0;
  RowStats stats;
};

struct ExperimentReport {
  // Ordered by object, then method, then outlier ratio (the inputs' orders).
  std::vector<ExperimentRow> rows;
};

// The perturbed instance that every method is given for (object, eta, run, instance), from a
// seed derived from (config.seed, object_index, eta_index, run, instance) alone.
// Preconditions: the indices are in range and the object is valid (RunExperiment checks).
PnPInstance MakeExperimentInstance(const ExperimentObject& object, int object_index,
                                   const ExperimentConfig& config, int eta_index, int run,
                                   int instance);

// The seed a method's Solve gets for that instance; the same for every method, so adding or
// reordering methods does not change the others' numbers.
uint64_t ExperimentSolverSeed(const ExperimentConfig& config, int object_index, int eta_index,
                              int run, int instance);

// INVALID_ARGUMENT for an empty or malformed input (no objects/methods/ratios, a null backend,
// duplicate labels, eta outside [0, 1), runs/instances/threads < 1, a scene without poses or
// with mismatched keypoints). Failed solves are not errors: they are counted in the rows.
absl::StatusOr<ExperimentReport> RunExperiment(const std::vector<ExperimentObject>& objects,
                                               const std::vector<Method>& methods,
                                               const ExperimentConfig& config);

}  // namespace neuropose::eval
