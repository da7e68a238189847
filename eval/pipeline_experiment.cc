#include "eval/pipeline_experiment.h"

#include <algorithm>
#include <cmath>

#include <opencv2/imgproc.hpp>

#include "absl/strings/str_cat.h"
#include "absl/strings/str_format.h"
#include "backends/cpu/spose_cpu_executor.h"
#include "backends/registry.h"
#include "backends/tracked_solve.h"
#include "base/status_macros.h"
#include "eval/report_util.h"
#include "geometry/metrics.h"
#include "geometry/pose_covariance.h"
#include "objects/symmetry.h"
#include "pipeline/stack_pose.h"
#include "sim/event_simulator.h"
#include "sim/random_trajectory.h"
#include "tracking/pose_tracker.h"

namespace neuropose::eval {
namespace {

cv::Mat SumImage(const events::EventStack& stack) {
  cv::Mat sum(stack.height, stack.width, CV_32F, cv::Scalar(0));
  for (int j = 0; j < stack.frames; ++j) {
    for (int c = 0; c < 2; ++c) {
      for (int y = 0; y < stack.height; ++y) {
        for (int x = 0; x < stack.width; ++x) sum.at<float>(y, x) += stack.at(j, c, y, x);
      }
    }
  }
  cv::Mat out;
  sum.convertTo(out, CV_8U, 80.0);  // 3+ events per pixel saturate
  return out;
}

// Every model must be trained on `object` (the same landmarks) and take the same stacks.
absl::Status CheckModelsFitObject(const std::vector<const pipeline::PoseModel*>& models,
                                  const sim::SimObject& object) {
  if (models.empty()) return absl::InvalidArgumentError("no model to evaluate");
  for (const pipeline::PoseModel* model : models) {
    if (object.landmarks.size() != model->points3d.size()) {
      return absl::InvalidArgumentError(
          absl::StrCat("model ", model->name, " has ", model->points3d.size(),
                       " landmarks, the object ", object.landmarks.size()));
    }
    for (size_t i = 0; i < object.landmarks.size(); ++i) {
      if ((object.landmarks[i] - model->points3d[i]).norm() > 1e-6) {
        return absl::InvalidArgumentError(absl::StrCat(
            "model ", model->name, " was not trained on this object (landmark ", i, " differs)"));
      }
    }
    if (model->frame_us != models.front()->frame_us ||
        model->spose.network.frames != models.front()->spose.network.frames) {
      return absl::InvalidArgumentError(
          absl::StrCat("model ", model->name, " takes other stacks than ", models.front()->name));
    }
  }
  return absl::OkStatus();
}

// One model's executor and what its stacks gave, per solver.
struct ModelTally {
  ModelTally(const pipeline::PoseModel& pose_model, const objects::ObjectSymmetry& object_symmetry,
             size_t solvers)
      : model(&pose_model),
        symmetry(&object_symmetry),
        executor(std::make_unique<backends::cpu::SPoseCpuExecutor>(pose_model.spose.network)),
        rotation(solvers),
        translation(solvers),
        relative(solvers),
        symmetric_rotation(solvers),
        symmetric_relative(solvers),
        mahalanobis2(solvers),
        poses(solvers),
        solved(solvers, 0),
        awaiting(solvers, false),
        awaiting_answer(solvers, false),
        reacquired_after(solvers),
        answered_after(solvers),
        labels(object_symmetry, pose_model.points3d) {}

  // SPose on the stack, its landmarks against the truth, then every solver on them. `example`,
  // when given, receives the stack's image and both landmark sets.
  absl::Status Score(const events::EventStack& stack, const sim::TruthRecord& truth,
                     const std::vector<std::unique_ptr<backends::PoseBackend>>& solvers,
                     const pipeline::StackPoseOptions& pose_options, uint64_t seed,
                     ExampleStack* example) {
    ++stacks_since_occlusion;
    const backends::Stopwatch watch;
    ASSIGN_OR_RETURN(spose::SPoseOutput out, executor->Run(stack));
    ms += watch.ElapsedMs();
    // A symmetric object's model finds the landmarks of the view's canonical copy.
    const std::vector<Eigen::Vector2d> truth_points = labels.Of(truth.pose.R, truth.points2d);
    for (size_t l = 0; l < truth_points.size(); ++l) {
      const Eigen::Vector2d& p = truth_points[l];
      if (p.x() < 0 || p.y() < 0 || p.x() >= stack.width || p.y() >= stack.height) continue;
      landmark_errors.push_back((out.landmarks[l].point - p).norm());
    }
    if (example != nullptr) {
      example->image = SumImage(stack);
      for (size_t l = 0; l < truth_points.size(); ++l) {
        example->truth.emplace_back(truth_points[l].x(), truth_points[l].y());
        example->predicted.emplace_back(out.landmarks[l].point.x(), out.landmarks[l].point.y());
      }
    }
    absl::StatusOr<pipeline::LandmarkProblem> problem =
        pipeline::ProblemFromLandmarks(*model, out.landmarks, pose_options);
    if (!problem.ok()) {
      // Too few confident landmarks: unsolved, and a tracked solver saw no object.
      for (auto& tracker : trackers) {
        if (tracker) tracker->Missed(truth.t_us);
      }
      return absl::OkStatus();
    }
    for (size_t m = 0; m < solvers.size(); ++m) {
      tracking::TrackState state = tracking::TrackState::kLost;
      absl::StatusOr<backends::SolveResult> result =
          Solve(m, *solvers[m], problem->problem, seed, truth.t_us, state);
      if (!result.ok()) continue;
      ++solved[m];
      // A pose is right or wrong up to the object's symmetry: nothing can tell its copies apart.
      const geometry::Pose symmetric_truth =
          objects::ClosestSymmetricTruth(*symmetry, result->pose, truth.pose);
      const double symmetric_rotation_deg =
          geometry::RotationErrorDeg(result->pose.R, symmetric_truth.R);
      if (awaiting_answer[m] && state != tracking::TrackState::kLost) {
        answered_after[m].push_back(stacks_since_occlusion);
        awaiting_answer[m] = false;
      }
      if (awaiting[m] && state != tracking::TrackState::kLost &&
          symmetric_rotation_deg <= kWrongPoseDeg) {
        reacquired_after[m].push_back(stacks_since_occlusion);
        awaiting[m] = false;
      }
      rotation[m].push_back(geometry::RotationErrorDeg(result->pose.R, truth.pose.R));
      symmetric_rotation[m].push_back(symmetric_rotation_deg);
      symmetric_relative[m].push_back(
          geometry::RelativeTranslationError(result->pose.t, symmetric_truth.t));
      translation[m].push_back(geometry::TranslationError(result->pose.t, truth.pose.t));
      relative[m].push_back(geometry::RelativeTranslationError(result->pose.t, truth.pose.t));
      PoseRecord record = Describe(*result, *problem, out.landmarks);
      record.sequence = sequence;
      record.stack = static_cast<int>(seed);  // the caller seeds each stack with its number
      record.rotation_deg = rotation[m].back();
      record.symmetric_rotation_deg = symmetric_rotation_deg;
      record.symmetric_relative_translation = symmetric_relative[m].back();
      if (trackers[m] != nullptr) record.track = tracking::TrackStateName(state);
      poses[m].push_back(std::move(record));
      if (result->uncertainty) {
        mahalanobis2[m].push_back(geometry::SquaredMahalanobis(
            geometry::PoseError(symmetric_truth, result->pose), result->uncertainty->covariance));
      }
    }
    return absl::OkStatus();
  }

  ModelSummary Summary(const std::vector<std::string>& solver_names, int stacks) const {
    ModelSummary summary;
    summary.model = model->name;
    summary.neuron = model->spose.network.neuron == spose::Neuron::kRelu ? "relu" : "iaf";
    const std::vector<double>& errors = landmark_errors;
    summary.landmark_error_px = Summarize(errors);
    summary.median_landmark_error_px = Median(errors);
    summary.within_5px = errors.empty()
                             ? 0
                             : static_cast<double>(std::count_if(errors.begin(), errors.end(),
                                                                 [](double e) { return e < 5; })) /
                                   static_cast<double>(errors.size());
    summary.spose_ms = stacks > 0 ? ms / static_cast<double>(stacks) : 0;
    for (size_t m = 0; m < solver_names.size(); ++m) {
      SolverSummary solver;
      solver.solver = solver_names[m];
      solver.stacks = stacks;
      solver.solved = solved[m];
      solver.rotation_deg = Summarize(rotation[m]);
      solver.translation = Summarize(translation[m]);
      solver.relative_translation = Summarize(relative[m]);
      solver.median_rotation_deg = Median(rotation[m]);
      solver.median_relative_translation = Median(relative[m]);
      solver.symmetric_rotation_deg = Summarize(symmetric_rotation[m]);
      solver.median_symmetric_rotation_deg = Median(symmetric_rotation[m]);
      solver.symmetric_relative_translation = Summarize(symmetric_relative[m]);
      solver.median_symmetric_relative_translation = Median(symmetric_relative[m]);
      SummarizeUncertainty(m, solver);
      solver.reacquired_after = reacquired_after[m];
      solver.answered_after = answered_after[m];
      solver.poses = poses[m];
      summary.solvers.push_back(solver);
    }
    return summary;
  }

  // What a pose and the landmarks it was solved from say about it; Score adds the errors.
  static PoseRecord Describe(const backends::SolveResult& result,
                             const pipeline::LandmarkProblem& problem,
                             const std::vector<spose::DecodedLandmark>& landmarks) {
    PoseRecord record;
    record.landmarks_used = static_cast<int>(problem.used.size());
    record.inliers = static_cast<int>(result.inliers.size());
    if (result.uncertainty) {
      record.confidence = result.uncertainty->confidence;
      record.sigma_px = result.uncertainty->sigma_px;
      record.sigma_rotation_deg =
          std::sqrt(result.uncertainty->covariance.topLeftCorner<3, 3>().trace()) * 180.0 / M_PI;
    }
    double used_sum = 0, inlier_sum = 0;
    int inliers_summed = 0;
    for (int l : problem.used) used_sum += landmarks[static_cast<size_t>(l)].confidence;
    for (int i : result.inliers) {  // inliers index the problem's points
      if (i >= 0 && static_cast<size_t>(i) < problem.used.size()) {
        inlier_sum +=
            landmarks[static_cast<size_t>(problem.used[static_cast<size_t>(i)])].confidence;
        ++inliers_summed;
      }
    }
    if (!problem.used.empty()) record.landmark_confidence = used_sum / problem.used.size();
    if (inliers_summed > 0) record.inlier_landmark_confidence = inlier_sum / inliers_summed;
    return record;
  }

  // Solver m on a stack's problem: independently, or from its tracker's prediction (`state`
  // says how that went).
  absl::StatusOr<backends::SolveResult> Solve(size_t m, const backends::PoseBackend& solver,
                                              const geometry::PnPProblem& problem, uint64_t seed,
                                              int64_t t_us, tracking::TrackState& state) {
    if (trackers[m] == nullptr) return solver.Solve(problem, seed);
    backends::TrackedSolve tracked =
        backends::SolveTracked(solver, *trackers[m], problem, seed, t_us);
    state = tracked.state;
    return std::move(tracked.result);
  }

  // A new sequence: fresh tracks for the tracked solvers. A sequence still waiting for a
  // re-acquisition (it never came) counts as 0.
  void StartSequence(const std::vector<bool>& tracked) {
    EndSequence();
    ++sequence;
    trackers.clear();
    for (bool t : tracked) {
      trackers.push_back(t ? std::make_unique<tracking::PoseTracker>() : nullptr);
    }
  }
  void EndSequence() {
    for (size_t m = 0; m < awaiting.size(); ++m) {
      if (awaiting[m]) reacquired_after[m].push_back(0);
      if (awaiting_answer[m]) answered_after[m].push_back(0);
      awaiting[m] = awaiting_answer[m] = false;
    }
  }

  // A stack the occlusion hid: the tracks see no object; from the next scored stack on, each
  // tracked solver waits to re-acquire.
  void Occluded(int64_t t_us) {
    for (size_t m = 0; m < trackers.size(); ++m) {
      if (trackers[m] == nullptr) continue;
      trackers[m]->Missed(t_us);
      awaiting[m] = awaiting_answer[m] = true;
    }
    stacks_since_occlusion = 0;
  }

  const pipeline::PoseModel* model;
  const objects::ObjectSymmetry* symmetry;
  std::vector<std::unique_ptr<tracking::PoseTracker>> trackers;  // per solver; null: untracked
  std::unique_ptr<backends::cpu::SPoseCpuExecutor> executor;
  std::vector<double> landmark_errors;
  void SummarizeUncertainty(size_t m, SolverSummary& solver) const {
    const std::vector<double>& d2 = mahalanobis2[m];
    solver.with_covariance = static_cast<int>(d2.size());
    solver.coverage95 = d2.empty()
                            ? 0
                            : static_cast<double>(std::count_if(
                                  d2.begin(), d2.end(),
                                  [](double x) { return x <= geometry::kChiSquare6Bound95; })) /
                                  static_cast<double>(d2.size());
    int wrong = 0, wrong_flagged = 0, good = 0, good_lost = 0;
    for (size_t k = 0; k < rotation[m].size(); ++k) {
      const bool low = poses[m][k].confidence < kLowConfidence;
      if (symmetric_rotation[m][k] > kWrongPoseDeg) {
        ++wrong;
        wrong_flagged += low;
      } else {
        ++good;
        good_lost += low;
      }
    }
    solver.wrong = wrong;
    solver.wrong_flagged = wrong > 0 ? static_cast<double>(wrong_flagged) / wrong : 0;
    solver.good_lost = good > 0 ? static_cast<double>(good_lost) / good : 0;
  }

  std::vector<std::vector<double>> rotation, translation, relative;
  // The same up to the object's symmetry (equal to the plain ones for an asymmetric object).
  std::vector<std::vector<double>> symmetric_rotation, symmetric_relative;
  // Per solver, the squared Mahalanobis errors of the solved stacks with a covariance, and one
  // record per solved stack (confidence 0 without a covariance).
  std::vector<std::vector<double>> mahalanobis2;
  std::vector<std::vector<PoseRecord>> poses;
  std::vector<int> solved;
  // The occlusion's account, per solver: waiting to re-acquire, and each sequence's figure.
  std::vector<bool> awaiting, awaiting_answer;
  std::vector<std::vector<int>> reacquired_after, answered_after;
  objects::CanonicalLabels labels;
  int stacks_since_occlusion = 0;
  int sequence = -1;  // the one being scored, from 0
  double ms = 0;
};

}  // namespace

absl::StatusOr<PipelineReport> RunPipelineExperiment(std::vector<const pipeline::PoseModel*> models,
                                                     const sim::SimObject& object,
                                                     const PipelineExperimentOptions& options) {
  RETURN_IF_ERROR(CheckModelsFitObject(models, object));
  if (options.occlusion_us < 0 || (options.occlusion_us > 0 && !options.track) ||
      2 * options.occlusion_us > options.sequence_us) {
    return absl::InvalidArgumentError(
        "an occlusion needs tracking and at most half of a sequence's length");
  }
  std::vector<std::unique_ptr<backends::PoseBackend>> solvers;
  std::vector<std::string> solver_names;
  std::vector<bool> tracked;
  for (int pass = 0; pass < (options.track ? 2 : 1); ++pass) {
    for (const std::string& name : options.solvers) {
      ASSIGN_OR_RETURN(std::unique_ptr<backends::PoseBackend> solver,
                       backends::MakeBackend(name, options.backend_config));
      solvers.push_back(std::move(solver));
      solver_names.push_back(pass == 0 ? name : name + "+track");
      tracked.push_back(pass == 1);
    }
  }
  std::vector<ModelTally> tallies;
  tallies.reserve(models.size());
  for (const pipeline::PoseModel* model : models) {
    tallies.emplace_back(*model, object.symmetry, solvers.size());
  }
  pipeline::StackPoseOptions pose_options;
  pose_options.threshold_px = options.threshold_px;
  pose_options.min_confidence = options.min_confidence;
  pose_options.confidence_as_prior = options.confidence_as_prior;

  PipelineReport report;
  report.sequences = options.sequences;
  report.occlusion_us = options.occlusion_us;
  report.envelope = object.envelope.name;
  report.envelope_description = object.envelope.description;
  report.model_envelope = models.front()->envelope;
  report.symmetry = objects::SymmetryKindName(object.symmetry.kind);
  std::vector<double> distances;
  std::mt19937_64 rng(options.seed);
  std::uniform_real_distribution<double> unit(0, 1);
  sim::RandomMotionOptions motion = object.motion;
  motion.duration_us = options.sequence_us;
  for (int s = 0; s < options.sequences; ++s) {
    const sim::Scene sequence = object.Along(sim::RandomTrajectory(object.camera, motion, rng));
    // The occlusion: the middle of the sequence.
    const int64_t hidden_from =
        sequence.trajectory.start_us() + (options.sequence_us - options.occlusion_us) / 2;
    const int64_t hidden_until = hidden_from + options.occlusion_us;
    sim::SimulationOptions sim_options;
    sim_options.frame_us = models.front()->frame_us;
    sim_options.frames = models.front()->spose.network.frames;
    sim_options.stride = options.stride;
    sim_options.contrast.seed = rng();
    sim_options.contrast.shot_noise_rate_hz = options.max_shot_noise_hz * unit(rng);
    for (ModelTally& tally : tallies) tally.StartSequence(tracked);
    absl::Status failure;
    absl::StatusOr<sim::SimulationStats> stats = sim::SimulateStacks(
        sequence, sim_options, [&](const events::EventStack& stack, const sim::TruthRecord& t) {
          if (!failure.ok()) return;
          if (options.occlusion_us > 0 && t.start_t_us < hidden_until && t.t_us > hidden_from) {
            ++report.occluded_stacks;
            for (ModelTally& tally : tallies) tally.Occluded(t.t_us);
            return;
          }
          if (stack.events == 0) {
            // Not scored, but a stack a robot would have waited through.
            for (ModelTally& tally : tallies) ++tally.stacks_since_occlusion;
            return;
          }
          ++report.stacks;
          distances.push_back(t.pose.t.norm());
          for (size_t k = 0; k < tallies.size() && failure.ok(); ++k) {
            ExampleStack example;
            const bool keep = k == 0 &&
                              static_cast<int>(report.examples.size()) < options.example_stacks &&
                              report.stacks % 7 == 1;
            failure =
                tallies[k].Score(stack, t, solvers, pose_options,
                                 static_cast<uint64_t>(report.stacks), keep ? &example : nullptr);
            if (keep && failure.ok()) report.examples.push_back(std::move(example));
          }
        });
    if (!stats.ok()) return stats.status();
    if (!failure.ok()) return failure;
    for (ModelTally& tally : tallies) tally.EndSequence();
  }
  report.mean_distance = Summarize(distances).mean;
  for (const ModelTally& tally : tallies) {
    report.models.push_back(tally.Summary(solver_names, report.stacks));
  }
  return report;
}

std::string PipelineTable(const PipelineReport& r) {
  const bool symmetric = r.symmetry != "none";
  std::vector<std::vector<std::string>> rows = {{"pipeline", "solved", "rotation (deg)", "median",
                                                 "translation", "rel. transl.", "median", "cov95",
                                                 "wrong", "flagged", "good lost"}};
  if (symmetric) {
    rows[0].insert(rows[0].begin() + 4, {"rot. up to sym.", "median"});
    rows[0].insert(rows[0].begin() + 10, {"rel. up to sym."});
  }
  std::string header = absl::StrCat(r.stacks, " held-out stacks from ", r.sequences,
                                    " simulated sequences (mean distance ",
                                    absl::StrFormat("%.2f", r.mean_distance), ")\n");
  absl::StrAppend(&header, "envelope ", r.envelope, ": ", r.envelope_description,
                  r.model_envelope.empty() ? " (the model records none)"
                  : r.model_envelope == r.envelope
                      ? " (the model's own)"
                      : absl::StrCat(" (OUTSIDE the model's envelope, ", r.model_envelope, ")"),
                  "\n");
  if (symmetric) {
    absl::StrAppend(&header, "the object is symmetric (", r.symmetry,
                    "): errors plain and up to its symmetry; wrong poses and coverage count "
                    "the latter\n");
  }
  for (const ModelSummary& model : r.models) {
    const std::string network = model.neuron == "relu" ? "ReLU" : "SPose";
    absl::StrAppend(
        &header, network, " model ", model.model, ": landmark error ",
        absl::StrFormat("%.2f ± %.2f px (median %.2f px, %.1f%% within 5 px); %.2f ms/stack\n",
                        model.landmark_error_px.mean, model.landmark_error_px.std,
                        model.median_landmark_error_px, 100 * model.within_5px, model.spose_ms));
    for (const SolverSummary& s : model.solvers) {
      const bool tracked = s.solver.ends_with("+track");
      const std::string base = tracked ? s.solver.substr(0, s.solver.size() - 6) : s.solver;
      const std::string solver = absl::StrCat(base == "cpu"      ? "NeuroPnP (cpu)"
                                              : base == "loihi2" ? "NeuroPnP (loihi2)"
                                                                 : absl::StrCat(base, "-RANSAC"),
                                              tracked ? ", tracked" : "");
      rows.push_back({absl::StrCat(network, " ", model.model, " + ", solver),
                      absl::StrFormat("%d/%d", s.solved, s.stacks),
                      absl::StrFormat("%.2f ± %.2f", s.rotation_deg.mean, s.rotation_deg.std),
                      absl::StrFormat("%.2f", s.median_rotation_deg),
                      absl::StrFormat("%.3f ± %.3f", s.translation.mean, s.translation.std),
                      absl::StrFormat("%.1f%%", 100 * s.relative_translation.mean),
                      absl::StrFormat("%.1f%%", 100 * s.median_relative_translation),
                      absl::StrFormat("%.0f%%", 100 * s.coverage95), absl::StrCat(s.wrong),
                      absl::StrFormat("%.0f%%", 100 * s.wrong_flagged),
                      absl::StrFormat("%.0f%%", 100 * s.good_lost)});
      if (symmetric) {
        std::vector<std::string>& row = rows.back();
        row.insert(row.begin() + 4, {absl::StrFormat("%.2f ± %.2f", s.symmetric_rotation_deg.mean,
                                                     s.symmetric_rotation_deg.std),
                                     absl::StrFormat("%.2f", s.median_symmetric_rotation_deg)});
        row.insert(row.begin() + 10,
                   absl::StrFormat("%.1f%%", 100 * s.symmetric_relative_translation.mean));
      }
    }
  }
  std::string occlusion;
  if (r.occlusion_us > 0) {
    absl::StrAppend(&occlusion, "\nAfter a ", r.occlusion_us / 1000,
                    " ms occlusion in the middle of each sequence (", r.occluded_stacks,
                    " stacks hidden), the tracked solvers' first pose (TRACKING or ACQUIRED), "
                    "and their first within ",
                    kWrongPoseDeg, " deg of the truth, came:\n");
    // "within 3 stacks in k of n sequences (median m stacks, never in z)"
    auto describe = [](const std::vector<int>& after) {
      const auto within3 =
          std::count_if(after.begin(), after.end(), [](int k) { return k >= 1 && k <= 3; });
      std::vector<double> came;
      for (int k : after) {
        if (k > 0) came.push_back(k);
      }
      return absl::StrCat("within 3 stacks in ", within3, " of ", after.size(),
                          " sequences (median ",
                          absl::StrFormat("%.0f", came.empty() ? 0.0 : Median(came)),
                          " stacks, never in ", after.size() - came.size(), ")");
    };
    for (const ModelSummary& model : r.models) {
      for (const SolverSummary& s : model.solvers) {
        if (!s.solver.ends_with("+track")) continue;
        absl::StrAppend(&occlusion, "  ", model.model, " + ", s.solver, ": a pose ",
                        describe(s.answered_after), "; a right one ", describe(s.reacquired_after),
                        "\n");
      }
    }
  }
  return absl::StrCat(header, report_util::FormatColumns(rows), occlusion);
}

nlohmann::json PipelineJson(const PipelineReport& r) {
  nlohmann::json models = nlohmann::json::array();
  for (const ModelSummary& model : r.models) {
    nlohmann::json solvers = nlohmann::json::array();
    for (const SolverSummary& s : model.solvers) {
      solvers.push_back(
          {{"solver", s.solver},
           {"stacks", s.stacks},
           {"solved", s.solved},
           {"rotation_deg",
            {{"mean", s.rotation_deg.mean},
             {"std", s.rotation_deg.std},
             {"median", s.median_rotation_deg}}},
           {"symmetric_rotation_deg",
            {{"mean", s.symmetric_rotation_deg.mean},
             {"std", s.symmetric_rotation_deg.std},
             {"median", s.median_symmetric_rotation_deg}}},
           {"symmetric_relative_translation",
            {{"mean", s.symmetric_relative_translation.mean},
             {"std", s.symmetric_relative_translation.std},
             {"median", s.median_symmetric_relative_translation}}},
           {"translation", {{"mean", s.translation.mean}, {"std", s.translation.std}}},
           {"relative_translation",
            {{"mean", s.relative_translation.mean},
             {"std", s.relative_translation.std},
             {"median", s.median_relative_translation}}},
           {"with_covariance", s.with_covariance},
           {"coverage95", s.coverage95},
           {"wrong_poses", s.wrong},
           {"wrong_flagged", s.wrong_flagged},
           {"good_lost", s.good_lost},
           {"reacquired_after", s.reacquired_after},
           {"answered_after", s.answered_after}});
    }
    models.push_back({{"model", model.model},
                      {"neuron", model.neuron},
                      {"landmark_error_px",
                       {{"mean", model.landmark_error_px.mean},
                        {"std", model.landmark_error_px.std},
                        {"median", model.median_landmark_error_px},
                        {"within_5px", model.within_5px}}},
                      {"ms_per_stack", model.spose_ms},
                      {"solvers", solvers}});
  }
  return {{"sequences", r.sequences},
          {"stacks", r.stacks},
          {"envelope", r.envelope},
          {"model_envelope", r.model_envelope},
          {"symmetry", r.symmetry},
          {"occlusion_us", r.occlusion_us},
          {"occluded_stacks", r.occluded_stacks},
          {"mean_distance", r.mean_distance},
          {"models", models}};
}

std::string PipelinePosesCsv(const PipelineReport& r) {
  std::string csv =
      "model,solver,sequence,stack,rotation_deg,symmetric_rotation_deg,"
      "symmetric_relative_translation,confidence,sigma_px,sigma_rotation_deg,landmarks_used,"
      "inliers,landmark_confidence,inlier_landmark_confidence,track\n";
  for (const ModelSummary& model : r.models) {
    for (const SolverSummary& s : model.solvers) {
      for (const PoseRecord& p : s.poses) {
        absl::StrAppend(
            &csv, model.model, ",", s.solver, ",", p.sequence, ",", p.stack, ",",
            absl::StrFormat("%.4f,%.4f,%.5f,%.5f,%.4f,%.4f,", p.rotation_deg,
                            p.symmetric_rotation_deg, p.symmetric_relative_translation,
                            p.confidence, p.sigma_px, p.sigma_rotation_deg),
            p.landmarks_used, ",", p.inliers, ",",
            absl::StrFormat("%.5f,%.5f,", p.landmark_confidence, p.inlier_landmark_confidence),
            p.track, "\n");
      }
    }
  }
  return csv;
}

cv::Mat PipelinePlot(const PipelineReport& r) {
  if (r.examples.empty()) return cv::Mat(10, 10, CV_8UC3, cv::Scalar(255, 255, 255));
  const int w = r.examples.front().image.cols, h = r.examples.front().image.rows;
  const int columns = std::min<int>(2, static_cast<int>(r.examples.size()));
  const int rows = (static_cast<int>(r.examples.size()) + columns - 1) / columns;
  const int scale = 2;
  cv::Mat canvas(rows * h * scale, columns * w * scale, CV_8UC3, cv::Scalar(255, 255, 255));
  for (size_t i = 0; i < r.examples.size(); ++i) {
    const ExampleStack& e = r.examples[i];
    cv::Mat colour, big;
    cv::cvtColor(e.image, colour, cv::COLOR_GRAY2BGR);
    cv::resize(colour, big, cv::Size(w * scale, h * scale), 0, 0, cv::INTER_NEAREST);
    for (size_t l = 0; l < e.truth.size(); ++l) {
      const cv::Point t(static_cast<int>(e.truth[l].x * scale),
                        static_cast<int>(e.truth[l].y * scale));
      const cv::Point p(static_cast<int>(e.predicted[l].x * scale),
                        static_cast<int>(e.predicted[l].y * scale));
      cv::line(big, t, p, cv::Scalar(0, 200, 255), 1, cv::LINE_AA);
      cv::circle(big, t, 4, cv::Scalar(0, 200, 0), 2, cv::LINE_AA);
      cv::drawMarker(big, p, cv::Scalar(0, 0, 255), cv::MARKER_CROSS, 9, 2);
    }
    big.copyTo(canvas(cv::Rect(static_cast<int>(i % columns) * w * scale,
                               static_cast<int>(i / columns) * h * scale, w * scale, h * scale)));
  }
  report_util::Text(canvas, "green: truth, red: predicted", cv::Point(8, 20), 0.6, 1,
                    cv::Scalar(255, 255, 255));
  return canvas;
}

}  // namespace neuropose::eval
