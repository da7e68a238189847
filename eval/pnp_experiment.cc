#include "eval/pnp_experiment.h"

#include <algorithm>
#include <atomic>
#include <cmath>
#include <exception>
#include <limits>
#include <mutex>
#include <optional>
#include <random>
#include <set>
#include <thread>

#include "absl/status/status.h"
#include "absl/strings/str_cat.h"
#include "base/status_macros.h"
#include "eval/seeds.h"
#include "geometry/camera.h"
#include "geometry/metrics.h"
#include "geometry/pose_covariance.h"

namespace neuropose::eval {
namespace {

// Streams of the seed derivation, so instance and solver seeds never coincide.
constexpr uint64_t kInstanceStream = 1;
constexpr uint64_t kSolverStream = 2;

// A hash of the whole tuple, so neighbouring indices give unrelated streams.
uint64_t DeriveSeed(uint64_t seed, uint64_t stream, int object_index, int eta_index, int run,
                    int instance) {
  return HashSeed(seed,
                  {stream, static_cast<uint64_t>(object_index), static_cast<uint64_t>(eta_index),
                   static_cast<uint64_t>(run), static_cast<uint64_t>(instance)});
}

absl::Status ValidateInputs(const std::vector<ExperimentObject>& objects,
                            const std::vector<Method>& methods, const ExperimentConfig& config) {
  if (objects.empty()) return absl::InvalidArgumentError("no objects");
  if (methods.empty()) return absl::InvalidArgumentError("no methods");
  if (config.outlier_ratios.empty()) return absl::InvalidArgumentError("no outlier ratios");
  for (const double eta : config.outlier_ratios) {
    if (!(eta >= 0 && eta < 1)) {
      return absl::InvalidArgumentError(absl::StrCat("outlier ratio ", eta, " not in [0, 1)"));
    }
  }
  if (config.instances_per_object < 1 || config.runs < 1 || config.threads < 1) {
    return absl::InvalidArgumentError(
        absl::StrCat("instances_per_object, runs and threads must be >= 1, got ",
                     config.instances_per_object, ", ", config.runs, ", ", config.threads));
  }
  std::set<std::string> labels;
  for (const Method& method : methods) {
    if (method.backend == nullptr) {
      return absl::InvalidArgumentError(absl::StrCat("method '", method.label, "' has no backend"));
    }
    if (!labels.insert(method.label).second) {
      return absl::InvalidArgumentError(
          absl::StrCat("duplicate method label '", method.label, "'"));
    }
  }
  for (const ExperimentObject& object : objects) {
    const ObjectScene& scene = object.scene;
    if (scene.landmarks.empty() || scene.poses.empty()) {
      return absl::InvalidArgumentError(
          absl::StrCat("object '", scene.name, "' has no landmarks or no poses"));
    }
    if (!scene.keypoints.empty()) {
      if (scene.keypoints.size() != scene.poses.size()) {
        return absl::InvalidArgumentError(
            absl::StrCat("object '", scene.name, "' has ", scene.keypoints.size(),
                         " keypoint sets for ", scene.poses.size(), " poses"));
      }
      for (const auto& frame : scene.keypoints) {
        if (frame.size() != scene.landmarks.size()) {
          return absl::InvalidArgumentError(absl::StrCat(
              "object '", scene.name, "' has a keypoint set of the wrong size ", frame.size()));
        }
      }
    }
    const NoiseSetting& s = object.setting;
    if (!(s.sigma_px >= 0 && s.outlier_min_px >= 0 && s.outlier_min_px <= s.outlier_max_px &&
          s.threshold_px > 0)) {
      return absl::InvalidArgumentError(
          absl::StrCat("object '", scene.name, "' has a malformed noise setting '", s.name, "'"));
    }
  }
  return absl::OkStatus();
}

struct SolveRecord {
  SolveMetrics metrics;
  bool ok = false;
  std::string error;
  std::optional<double> mahalanobis2;  // when the pose came with a covariance
};

SolveRecord SolveOne(const backends::PoseBackend& backend, const PnPInstance& instance,
                     uint64_t seed) {
  SolveRecord record;
  const backends::Stopwatch stopwatch;
  absl::StatusOr<backends::SolveResult> result;
  try {
    result = backend.Solve(instance.problem, seed);
  } catch (const std::exception& e) {
    // Backends should not throw; if one does, it is a failed solve, not a dead worker.
    result = absl::InternalError(absl::StrCat("exception: ", e.what()));
  }
  if (!result.ok()) {
    record.error = result.status().ToString();
    record.metrics = {.auc = 0.5,
                      .rotation_error_deg = 180.0,
                      .translation_error = instance.truth.t.norm(),
                      .relative_translation_error = 1.0,
                      .time_ms = stopwatch.ElapsedMs()};
    return record;
  }
  record.ok = true;
  const geometry::Pose& pose = result->pose;
  record.metrics.auc = geometry::InlierOutlierAuc(
      geometry::ReprojectionErrorsPx(instance.problem, pose), instance.is_outlier);
  record.metrics.rotation_error_deg = geometry::RotationErrorDeg(pose.R, instance.truth.R);
  record.metrics.translation_error = geometry::TranslationError(pose.t, instance.truth.t);
  record.metrics.relative_translation_error =
      geometry::RelativeTranslationError(pose.t, instance.truth.t);
  record.metrics.time_ms = result->compute_ms;
  if (result->uncertainty) {
    record.mahalanobis2 = geometry::SquaredMahalanobis(geometry::PoseError(instance.truth, pose),
                                                       result->uncertainty->covariance);
  }
  return record;
}

}  // namespace

PnPInstance MakeExperimentInstance(const ExperimentObject& object, int object_index,
                                   const ExperimentConfig& config, int eta_index, int run,
                                   int instance) {
  const ObjectScene& scene = object.scene;
  const size_t pose_index = static_cast<size_t>(instance) % scene.poses.size();
  const geometry::Pose& truth = scene.poses[pose_index];
  const std::vector<Eigen::Vector2d> exact =
      scene.keypoints.empty() ? geometry::ProjectToPixels(scene.camera, truth, scene.landmarks)
                              : scene.keypoints[pose_index];
  std::mt19937_64 rng(
      DeriveSeed(config.seed, kInstanceStream, object_index, eta_index, run, instance));
  PnPInstance out = PerturbInstance(scene.camera, scene.landmarks, exact, truth, object.setting,
                                    config.outlier_ratios[static_cast<size_t>(eta_index)], rng);
  out.problem.id = absl::StrCat(scene.name, "/eta", eta_index, "/run", run, "/", instance);
  return out;
}

uint64_t ExperimentSolverSeed(const ExperimentConfig& config, int object_index, int eta_index,
                              int run, int instance) {
  return DeriveSeed(config.seed, kSolverStream, object_index, eta_index, run, instance);
}

namespace {

// Every (object, eta, run, instance) job of an experiment, numbered
// ((object * etas + eta) * runs + run) * instances + instance; results are stored by (job,
// method), so the worker that ran a job does not matter.
struct JobGrid {
  int objects = 0, etas = 0, runs = 0, instances = 0;
  size_t methods = 0;
  int64_t jobs() const { return static_cast<int64_t>(objects) * etas * runs * instances; }
  size_t Record(int object, int eta, int run, int instance, size_t method) const {
    const int64_t job =
        ((static_cast<int64_t>(object) * etas + eta) * runs + run) * instances + instance;
    return static_cast<size_t>(job) * methods + method;
  }
};

// Solves every job with every method on config.threads threads.
std::vector<SolveRecord> SolveEveryJob(const std::vector<ExperimentObject>& objects,
                                       const std::vector<Method>& methods,
                                       const ExperimentConfig& config, const JobGrid& grid) {
  const int64_t jobs = grid.jobs();
  std::vector<SolveRecord> records(static_cast<size_t>(jobs) * grid.methods);
  std::atomic<int64_t> next{0};
  std::mutex progress_mutex;
  int64_t done = 0;
  const auto worker = [&] {
    for (int64_t job = next++; job < jobs; job = next++) {
      int64_t rest = job;
      const int instance = static_cast<int>(rest % grid.instances);
      rest /= grid.instances;
      const int run = static_cast<int>(rest % grid.runs);
      rest /= grid.runs;
      const int eta = static_cast<int>(rest % grid.etas);
      const int object = static_cast<int>(rest / grid.etas);
      const PnPInstance pnp = MakeExperimentInstance(objects[static_cast<size_t>(object)], object,
                                                     config, eta, run, instance);
      const uint64_t seed = ExperimentSolverSeed(config, object, eta, run, instance);
      for (size_t m = 0; m < grid.methods; ++m) {
        records[grid.Record(object, eta, run, instance, m)] =
            SolveOne(*methods[m].backend, pnp, seed);
      }
      if (config.progress) {
        const std::lock_guard<std::mutex> lock(progress_mutex);
        config.progress(++done, jobs);
      }
    }
  };
  const int64_t threads = std::min<int64_t>(config.threads, jobs);
  if (threads <= 1) {
    worker();
  } else {
    std::vector<std::thread> pool;
    pool.reserve(static_cast<size_t>(threads));
    for (int64_t t = 0; t < threads; ++t) pool.emplace_back(worker);
    for (std::thread& thread : pool) thread.join();
  }
  return records;
}

// One table row's figures: method m on object o at outlier ratio e, over every run.
RowStats SummarizeRow(const std::vector<SolveRecord>& records, const JobGrid& grid, int o, int e,
                      size_t m) {
  RowStats stats;
  std::vector<double> all_rotations, run_auc, run_rot, run_trans, run_rel, run_time;
  std::vector<double> mahalanobis2;
  double time_sum = 0;
  int below_1deg = 0;
  for (int r = 0; r < grid.runs; ++r) {
    SolveMetrics sum;
    for (int i = 0; i < grid.instances; ++i) {
      const SolveRecord& record = records[grid.Record(o, e, r, i, m)];
      const SolveMetrics& x = record.metrics;
      sum.auc += x.auc;
      sum.rotation_error_deg += x.rotation_error_deg;
      sum.translation_error += x.translation_error;
      sum.relative_translation_error += x.relative_translation_error;
      sum.time_ms += x.time_ms;
      all_rotations.push_back(x.rotation_error_deg);
      time_sum += x.time_ms;
      if (x.rotation_error_deg < 1.0) ++below_1deg;
      if (record.mahalanobis2) mahalanobis2.push_back(*record.mahalanobis2);
      ++stats.solves;
      if (!record.ok) {
        if (stats.failures == 0) stats.first_failure = record.error;
        ++stats.failures;
      }
    }
    const double n = grid.instances;
    const SolveMetrics mean{.auc = sum.auc / n,
                            .rotation_error_deg = sum.rotation_error_deg / n,
                            .translation_error = sum.translation_error / n,
                            .relative_translation_error = sum.relative_translation_error / n,
                            .time_ms = sum.time_ms / n};
    stats.per_run.push_back(mean);
    run_auc.push_back(mean.auc);
    run_rot.push_back(mean.rotation_error_deg);
    run_trans.push_back(mean.translation_error);
    run_rel.push_back(mean.relative_translation_error);
    run_time.push_back(mean.time_ms);
  }
  stats.auc = Summarize(run_auc);
  stats.rotation_error_deg = Summarize(run_rot);
  stats.translation_error = Summarize(run_trans);
  stats.relative_translation_error = Summarize(run_rel);
  stats.time_ms = Summarize(run_time);
  stats.median_rotation_error_deg = Median(std::move(all_rotations));
  stats.mean_time_ms = time_sum / stats.solves;
  stats.fraction_rotation_below_1deg = static_cast<double>(below_1deg) / stats.solves;
  stats.with_covariance = static_cast<int>(mahalanobis2.size());
  stats.coverage95 = std::numeric_limits<double>::quiet_NaN();
  stats.median_mahalanobis2 = std::numeric_limits<double>::quiet_NaN();
  if (!mahalanobis2.empty()) {
    const auto covered = std::count_if(mahalanobis2.begin(), mahalanobis2.end(), [](double d2) {
      return d2 <= geometry::kChiSquare6Bound95;
    });
    stats.coverage95 = static_cast<double>(covered) / static_cast<double>(mahalanobis2.size());
    stats.median_mahalanobis2 = Median(std::move(mahalanobis2));
  }
  return stats;
}

}  // namespace

absl::StatusOr<ExperimentReport> RunExperiment(const std::vector<ExperimentObject>& objects,
                                               const std::vector<Method>& methods,
                                               const ExperimentConfig& config) {
  RETURN_IF_ERROR(ValidateInputs(objects, methods, config));
  const JobGrid grid{.objects = static_cast<int>(objects.size()),
                     .etas = static_cast<int>(config.outlier_ratios.size()),
                     .runs = config.runs,
                     .instances = config.instances_per_object,
                     .methods = methods.size()};
  const std::vector<SolveRecord> records = SolveEveryJob(objects, methods, config, grid);
  ExperimentReport report;
  for (int o = 0; o < grid.objects; ++o) {
    const ExperimentObject& object = objects[static_cast<size_t>(o)];
    for (size_t m = 0; m < grid.methods; ++m) {
      for (int e = 0; e < grid.etas; ++e) {
        report.rows.push_back(
            ExperimentRow{.object = object.scene.name,
                          .setting = object.setting.name,
                          .length_unit = object.scene.length_unit,
                          .method = methods[m].label,
                          .backend = std::string(methods[m].backend->name()),
                          .outlier_ratio = config.outlier_ratios[static_cast<size_t>(e)],
                          .stats = SummarizeRow(records, grid, o, e, m)});
      }
    }
  }
  return report;
}

}  // namespace neuropose::eval
