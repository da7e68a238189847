// neuropose pose --events FILE --model NAME [--backend cpu|loihi2] [--solver neuropnp|opencv-epnp]:
// events to poses, one JSON line per stack (pipeline/stack_pose.h).
#include <algorithm>
#include <cstdio>
#include <iostream>
#include <map>
#include <memory>
#include <string>

#include "absl/flags/declare.h"
#include "absl/flags/flag.h"
#include "absl/strings/str_cat.h"
#include "absl/strings/str_format.h"
#include "absl/strings/str_join.h"
#include "backends/loihi2/spose_loihi2_executor.h"
#include "base/status_macros.h"
#include "cli/backend_flags.h"
#include "cli/commands.h"
#include "cli/event_flags.h"
#include "cli/stack_pose_json.h"
#include "events/event_file.h"
#include "geometry/metrics.h"
#include "pipeline/pose_model.h"
#include "pipeline/stack_pose.h"
#include "sim/scene_files.h"

ABSL_FLAG(std::string, events, "", "pose, stream: the event recording (.raw, .csv, .aedat4)");
ABSL_FLAG(std::string, model, "builtin", "pose, stream: the SPose model, a name or a directory");
ABSL_FLAG(std::string, models_dir, "",
          "pose: where model names are looked up (default: $NEUROPOSE_MODELS_DIR, else the "
          "source tree's models/)");
ABSL_FLAG(std::string, solver, "neuropnp", "pose: neuropnp or opencv-epnp");
ABSL_DECLARE_FLAG(std::string, dataset);  // eval_command.cc's
ABSL_FLAG(double, min_confidence, 0,
          "pose, eval pipeline: landmarks below this SimCC confidence are not given to PnP");
ABSL_FLAG(bool, confidence_prior, true,
          "pose, eval pipeline: give PnP each landmark's SimCC confidence as its prior (NeuroPnP "
          "v2 samples by it)");
ABSL_DECLARE_FLAG(std::string, backend);
ABSL_DECLARE_FLAG(std::string, truth);
ABSL_DECLARE_FLAG(uint64_t, seed);
ABSL_DECLARE_FLAG(double, threshold);

namespace neuropose::cli {
namespace {

constexpr char kPoseUsage[] =
    "usage: neuropose pose --events FILE [--model builtin] [--backend cpu|loihi2] "
    "[--solver neuropnp|opencv-epnp] [--stride N] [--window-ms 50 --frames 5]";

int Fail(const std::string& message) {
  std::fprintf(stderr, "neuropose pose: %s\n", message.c_str());
  return kExitUsage;
}

// The PnP backend for --solver on --backend: NeuroPnP on the backend, or OpenCV's EPnP-RANSAC.
absl::StatusOr<std::string> SolverBackendName(const std::string& backend,
                                              const std::string& solver) {
  if (backend != "cpu" && backend != "loihi2") {
    return absl::InvalidArgumentError(
        absl::StrCat("--backend ", backend, ": pose runs on cpu or loihi2"));
  }
  if (solver == "neuropnp") return backend;
  if (solver == "opencv-epnp") return solver;
  return absl::InvalidArgumentError(absl::StrCat("--solver ", solver, ": neuropnp or opencv-epnp"));
}

// --truth's poses by time (empty without the flag). Truth lines are keyframes with more keys
// (sim/scene_files.h reads them as a trajectory).
absl::StatusOr<std::map<int64_t, geometry::Pose>> ReadTruthFlag() {
  std::map<int64_t, geometry::Pose> truth;
  const std::string truth_path = absl::GetFlag(FLAGS_truth);
  if (truth_path.empty()) return truth;
  ASSIGN_OR_RETURN(sim::PoseTrajectory read, sim::LoadTrajectory(truth_path));
  for (const sim::PoseKeyframe& k : read.keyframes()) truth[k.t_us] = k.pose;
  return truth;
}

// The stacks the model takes: its network's frames and frame length, which the flags must name.
absl::StatusOr<events::StackOptions> StackOptionsFor(const pipeline::PoseModel& model) {
  ASSIGN_OR_RETURN(int64_t frame_us, FrameMicrosecondsFromFlags());
  const spose::SPoseNetwork& network = model.spose.network;
  if (frame_us != model.frame_us || absl::GetFlag(FLAGS_frames) != network.frames) {
    return absl::InvalidArgumentError(
        absl::StrCat("model ", model.name, " takes stacks of ", network.frames, " frames of ",
                     model.frame_us / 1000.0, " ms (--window-ms ",
                     network.frames * model.frame_us / 1000.0, " --frames ", network.frames, ")"));
  }
  events::StackOptions stack_options;
  stack_options.frame_us = frame_us;
  stack_options.frames = network.frames;
  stack_options.stride = absl::GetFlag(FLAGS_stride);
  stack_options.sensor = {model.sensor_width, model.sensor_height};
  RETURN_IF_ERROR(events::ValidateStackOptions(stack_options));
  return stack_options;
}

// A recording whose header names another sensor than the model's is refused.
absl::Status CheckRecordingFitsModel(const std::string& path, const pipeline::PoseModel& model) {
  ASSIGN_OR_RETURN(events::FileHeaderInfo header, events::ReadFileHeader(path));
  if (header.sensor.known() &&
      (header.sensor.width != model.sensor_width || header.sensor.height != model.sensor_height)) {
    return absl::InvalidArgumentError(absl::StrCat(
        path, " is ", header.sensor.width, "x", header.sensor.height, "; model ", model.name,
        " was trained for ", model.sensor_width, "x", model.sensor_height));
  }
  return absl::OkStatus();
}

// On stderr: where the model was trained to hold (sim/object_catalog.h's envelopes), so that
// poses of a recording outside it are read as such.
void ReportEnvelope(const pipeline::PoseModel& model) {
  if (model.envelope.empty()) return;
  std::fprintf(stderr, "neuropose pose: model %s was trained in its envelope %s: %s\n",
               model.name.c_str(), model.envelope.c_str(), model.envelope_description.c_str());
}

// On stderr: the modeled chip SPose runs on, when it runs on loihi2.
void ReportSPoseChip(const spose::SPoseExecutor& executor) {
  const auto* loihi = dynamic_cast<const backends::loihi2::SPoseLoihi2Executor*>(&executor);
  if (loihi == nullptr) return;
  const backends::loihi2::SPoseChipReport& report = loihi->chip_report();
  std::fprintf(stderr,
               "neuropose pose: SPose on %s (modeled): %lld neurons, %lld synapses, %d cores, "
               "%d chip(s)%s%s\n",
               report.profile.c_str(), static_cast<long long>(report.neurons),
               static_cast<long long>(report.synapses), report.cores, report.chips,
               report.fits_one_chip() ? "" : "; does not fit one chip: ",
               absl::StrJoin(report.limits_broken, "; ").c_str());
  if (loihi->requantized() > 0) {
    std::fprintf(stderr, "neuropose pose: %lld weights were off the 8-bit grid and rounded\n",
                 static_cast<long long>(loihi->requantized()));
  }
}

// One JSON line per stack (or quiet spell) on stdout, scored against the truth where it has
// a pose; the summary at the end.
class PoseLines {
 public:
  explicit PoseLines(std::map<int64_t, geometry::Pose> truth) : truth_(std::move(truth)) {}

  void Stack(const pipeline::StackPose& pose, std::string_view spose_backend) {
    if (!pose.solve.ok()) ++unsolved_;
    nlohmann::json line = StackPoseToJson(pose, spose_backend);
    if (const auto t = truth_.find(pose.t_us); t != truth_.end() && pose.solve.ok()) {
      const geometry::Pose& p = pose.solve->pose;
      rotation_errors_.push_back(geometry::RotationErrorDeg(p.R, t->second.R));
      relative_errors_.push_back(geometry::RelativeTranslationError(p.t, t->second.t));
      line["error"] = {{"rotation_deg", rotation_errors_.back()},
                       {"translation", geometry::TranslationError(p.t, t->second.t)},
                       {"relative_translation", relative_errors_.back()}};
    }
    std::cout << line.dump() << "\n";
  }

  // A quiet spell is one line however long it is (a gap in time costs nothing).
  void Quiet(const events::QuietStacks& run) {
    unsolved_ += run.count();
    const nlohmann::json line = {
        {"stack", run.first_index},
        {"last_stack", run.last_index},
        {"start_t_us", run.start_t_us},
        {"t_us", run.end_t_us},
        {"events", 0},
        {"ok", false},
        {"error", absl::StrCat(run.count() == 1 ? "the stack has"
                                                : absl::StrCat(run.count(), " stacks have"),
                               " no events: no pose")}};
    std::cout << line.dump() << "\n";
  }

  void PrintSummary(int64_t stacks) {
    std::string against_truth;
    if (!rotation_errors_.empty()) {
      std::sort(rotation_errors_.begin(), rotation_errors_.end());
      std::sort(relative_errors_.begin(), relative_errors_.end());
      against_truth = absl::StrFormat(
          "; against --truth (%zu poses): median rotation error %.2f deg, median translation "
          "error %.1f%% of the distance",
          rotation_errors_.size(), rotation_errors_[rotation_errors_.size() / 2],
          100 * relative_errors_[relative_errors_.size() / 2]);
    }
    std::fprintf(stderr, "neuropose pose: %lld stacks, %lld without a pose%s\n",
                 static_cast<long long>(stacks), static_cast<long long>(unsolved_),
                 against_truth.c_str());
  }

 private:
  std::map<int64_t, geometry::Pose> truth_;
  std::vector<double> rotation_errors_, relative_errors_;
  int64_t unsolved_ = 0;
};

}  // namespace

int RunPose(const std::vector<std::string>& args) {
  if (!args.empty())
    return Fail(absl::StrCat("unexpected argument '", args.front(), "'\n", kPoseUsage));
  const std::string path = absl::GetFlag(FLAGS_events);
  if (path.empty()) return Fail(absl::StrCat("--events is required\n", kPoseUsage));
  std::string models_dir = absl::GetFlag(FLAGS_models_dir);
  if (models_dir.empty()) models_dir = pipeline::DefaultModelsDirectory();
  absl::StatusOr<pipeline::PoseModel> model =
      pipeline::FindPoseModel(absl::GetFlag(FLAGS_model), models_dir, absl::GetFlag(FLAGS_dataset));
  if (!model.ok()) return Fail(std::string(model.status().message()));

  const std::string backend = absl::GetFlag(FLAGS_backend);
  absl::StatusOr<std::string> solver_name = SolverBackendName(backend, absl::GetFlag(FLAGS_solver));
  if (!solver_name.ok()) return Fail(std::string(solver_name.status().message()));
  absl::StatusOr<backends::BackendConfig> config = BackendConfigFromFlags("v2");
  if (!config.ok()) return Fail(std::string(config.status().message()));
  absl::StatusOr<std::unique_ptr<backends::PoseBackend>> solver =
      backends::MakeBackend(*solver_name, *config);
  if (!solver.ok()) return Fail(std::string(solver.status().message()));

  absl::StatusOr<events::StackOptions> stack_options = StackOptionsFor(*model);
  if (!stack_options.ok()) return Fail(std::string(stack_options.status().message()));
  absl::StatusOr<std::map<int64_t, geometry::Pose>> truth = ReadTruthFlag();
  if (!truth.ok()) return Fail(std::string(truth.status().message()));
  if (absl::Status fits = CheckRecordingFitsModel(path, *model); !fits.ok()) {
    return Fail(std::string(fits.message()));
  }
  absl::StatusOr<std::unique_ptr<spose::SPoseExecutor>> made =
      pipeline::MakeSPoseExecutor(model->spose.network, backend);
  if (!made.ok()) return Fail(std::string(made.status().message()));
  std::unique_ptr<spose::SPoseExecutor> executor = *std::move(made);
  ReportSPoseChip(*executor);
  ReportEnvelope(*model);

  pipeline::StackPoseOptions options;
  options.threshold_px = absl::GetFlag(FLAGS_threshold);
  options.min_confidence = absl::GetFlag(FLAGS_min_confidence);
  options.confidence_as_prior = absl::GetFlag(FLAGS_confidence_prior);
  options.seed = absl::GetFlag(FLAGS_seed);
  PoseLines lines(*std::move(truth));
  absl::Status failure;
  events::EventStacker stacker(
      *stack_options,
      [&](const events::EventStack& stack) {
        if (!failure.ok()) return;
        absl::StatusOr<pipeline::StackPose> pose =
            pipeline::EstimateStackPose(*model, *executor, **solver, stack, options);
        if (!pose.ok()) {
          failure = pose.status();
          return;
        }
        lines.Stack(*pose, executor->name());
      },
      [&](const events::QuietStacks& run) { lines.Quiet(run); });
  absl::StatusOr<events::DecodedFile> decoded = events::DecodeFile(path, stacker);
  if (!decoded.ok()) return Fail(std::string(decoded.status().message()));
  stacker.Finish();
  std::cout.flush();
  if (!failure.ok()) return Fail(std::string(failure.message()));
  lines.PrintSummary(stacker.stats().stacks);
  return kExitOk;
}

}  // namespace neuropose::cli
