// The two-stage pipeline's evaluation (the paper's Table 1, on data nobody tuned on): simulated
// sequences of the model's object along random trajectories drawn from seeds the trainer never
// uses, each stack through SPose (cpu) and then each PnP solver, against the simulator's truth.
// Other models of the same object (e.g. the ReLU comparison network, spose/network.h) can run on
// the very same stacks.
#pragma once

#include <cstdint>
#include <string>
#include <vector>

#include <nlohmann/json.hpp>
#include <opencv2/core/mat.hpp>

#include "absl/status/statusor.h"
#include "backends/registry.h"
#include "eval/statistics.h"
#include "pipeline/pose_model.h"
#include "sim/object_catalog.h"

namespace neuropose::eval {

struct PipelineExperimentOptions {
  int sequences = 20;
  int64_t sequence_us = 300'000;
  int stride = 5;  // frames between stacks
  // The trainer draws training sequences from its --seed (default 1) and validation ones from
  // seed + 1,000,000; evaluation sequences come from this seed on, apart from both.
  uint64_t seed = 5'000'000;
  double max_shot_noise_hz = 2.0;  // per sequence, uniform in [0, this], as in training
  double threshold_px = 8.0;
  double min_confidence = 0.0;      // landmarks below it are not given to PnP
  bool confidence_as_prior = true;  // pipeline::StackPoseOptions::confidence_as_prior
  // How the solvers are configured (the paper's settings by default; --network etc.).
  backends::BackendConfig backend_config;
  // PnP solvers after SPose, by registry name (cpu = NeuroPnP, opencv-epnp = EPnP-RANSAC).
  std::vector<std::string> solvers = {"cpu", "opencv-epnp"};
  // Also run each solver tracked along each sequence's stacks (tracking/, as a tracked
  // StreamPoses does), reported as SOLVER+track beside the independent solves.
  bool track = false;
  // With track: the object is hidden for this long in the middle of each sequence (its stacks
  // there carry no events, as when it leaves the view: the tracks coast, then end), and each
  // tracked solver's re-acquisition after it is reported. 0: no occlusion.
  int64_t occlusion_us = 0;
  int example_stacks = 4;  // stacks kept for the plot
};

// One solved stack, for studying what tells a wrong pose from a right one (`eval pipeline
// --poses FILE` writes them as CSV).
struct PoseRecord {
  // The sequence (from 0) and the stack's number among all scored stacks of the run (stacks
  // without events and occluded ones are not scored).
  int sequence = 0, stack = 0;
  double rotation_deg = 0, symmetric_rotation_deg = 0, symmetric_relative_translation = 0;
  // geometry::PoseUncertainty's figures (0 without one): its confidence, noise estimate and the
  // rotation's standard deviation √tr(Σ_δδ).
  double confidence = 0, sigma_px = 0, sigma_rotation_deg = 0;
  int landmarks_used = 0, inliers = 0;
  // SPose's landmark confidences (spose::DecodedLandmark), mean over the landmarks given to PnP
  // and over the pose's inliers.
  double landmark_confidence = 0, inlier_landmark_confidence = 0;
  std::string track;  // tracked solvers: TRACKING, ACQUIRED or LOST; else empty
};

struct SolverSummary {
  std::string solver;
  int stacks = 0, solved = 0;
  MeanStd rotation_deg, translation, relative_translation;  // over the solved stacks
  double median_rotation_deg = 0;
  double median_relative_translation = 0;
  // The same up to the object's symmetry (objects::ClosestSymmetricTruth: the copy of the
  // truth nearest the pose), equal to the plain figures for an asymmetric object. The wrong-pose
  // and re-acquisition counts below use these: no camera can tell the copies apart.
  MeanStd symmetric_rotation_deg, symmetric_relative_translation;
  double median_symmetric_rotation_deg = 0, median_symmetric_relative_translation = 0;
  // How far the poses' uncertainty can be trusted (geometry/pose_covariance.h), over the
  // solved stacks: the share whose error is inside the covariance's χ²(6) 95% region (of those
  // with one), and how the confidence separates wrong poses (rotation error over
  // kWrongPoseDeg) from the others at the cut kLowConfidence: the share of wrong poses under
  // it (flagged) and of the others under it (lost).
  int with_covariance = 0;
  double coverage95 = 0;
  int wrong = 0;
  double wrong_flagged = 0, good_lost = 0;
  // Tracked solvers after an occlusion (PipelineExperimentOptions::occlusion_us), one entry
  // per sequence: the stacks after the object came back until the first one whose pose is
  // TRACKING or ACQUIRED and within kWrongPoseDeg of the truth (1: the first stack), or 0 when
  // none of the sequence's remaining stacks was; `answered_after` the same for the first pose
  // that is not LOST, right or wrong.
  std::vector<int> reacquired_after, answered_after;
  std::vector<PoseRecord> poses;  // one per solved stack
};

// A pose this far off is wrong for a robot (issue 16's events-path target).
inline constexpr double kWrongPoseDeg = 20.0;
// The documented confidence cut (README): poses under it are to be treated as lost. Chosen on
// other sequences than the reported ones (eval pipeline --seed 1, i.e. seed 5,000,001, apart
// from the trainer's too) of the FRESH model, in its envelope and over 3 s: flagged wrong poses
// minus lost good ones is within 0.003 of its best over 0.35-0.40, and 0.35 loses the fewest
// good ones of those (0.5, the first cut, lost 19-33%). docs/results.md reports it held out.
inline constexpr double kLowConfidence = 0.35;

struct ExampleStack {
  cv::Mat image;  // the stack's events summed over its frames, 8-bit gray
  std::vector<cv::Point2d> truth, predicted;
};

// One landmark model's figures, and each solver's on its landmarks.
struct ModelSummary {
  std::string model;
  std::string neuron;  // "iaf" (SPose) or "relu" (the non-spiking comparison)
  // Landmark error in sensor pixels, over landmarks inside the image.
  MeanStd landmark_error_px;
  double median_landmark_error_px = 0, within_5px = 0;
  double spose_ms = 0;  // mean cpu time per stack
  std::vector<SolverSummary> solvers;
};

struct PipelineReport {
  int sequences = 0, stacks = 0;
  int64_t occlusion_us = 0;
  int occluded_stacks = 0;  // hidden by the occlusion, not among `stacks`
  // Where the sequences were drawn from (sim::OperatingEnvelope), and the first model's own
  // envelope ("" for a model that predates envelopes).
  std::string envelope, envelope_description, model_envelope;
  std::string symmetry;                // the object's: none, discrete or continuous
  double mean_distance = 0;            // object distance, mean over stacks (translation's scale)
  std::vector<ModelSummary> models;    // in the order given
  std::vector<ExampleStack> examples;  // the first model's landmarks
};

// The sequences follow `object`'s random motion (sim/object_catalog.h), each
// options.sequence_us long, stacked with the first model's γ. INVALID_ARGUMENT when `models` is
// empty, when `object` is not a model's (its landmarks differ from the model's 3D points), when
// the models differ in frames or γ, when a solver name is unknown, or for an occlusion without
// track or longer than half a sequence.
absl::StatusOr<PipelineReport> RunPipelineExperiment(std::vector<const pipeline::PoseModel*> models,
                                                     const sim::SimObject& object,
                                                     const PipelineExperimentOptions& options);

std::string PipelineTable(const PipelineReport& report);
nlohmann::json PipelineJson(const PipelineReport& report);
// Every solved stack of every model and solver, one CSV row each (PoseRecord's fields).
std::string PipelinePosesCsv(const PipelineReport& report);
// Predicted (red crosses) against true (green circles) landmarks on the example stacks.
cv::Mat PipelinePlot(const PipelineReport& report);

}  // namespace neuropose::eval
