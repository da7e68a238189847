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
#include "client/backend_flags.h"
#include "client/commands.h"
#include "client/event_flags.h"
#include "client/stack_pose_json.h"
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
ABSL_DECLARE_FLAG(std::string, backend);
ABSL_DECLARE_FLAG(std::string, truth);
ABSL_DECLARE_FLAG(uint64_t, seed);
ABSL_DECLARE_FLAG(double, threshold);

namespace neuropose::client {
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
  absl::StatusOr<backends::BackendConfig> config = BackendConfigFromFlags();
  if (!config.ok()) return Fail(std::string(config.status().message()));
  absl::StatusOr<std::unique_ptr<backends::PoseBackend>> solver =
      backends::MakeBackend(*solver_name, *config);
  if (!solver.ok()) return Fail(std::string(solver.status().message()));

  absl::StatusOr<int64_t> frame_us = FrameMicrosecondsFromFlags();
  if (!frame_us.ok()) return Fail(std::string(frame_us.status().message()));
  const spose::SPoseNetwork& network = model->spose.network;
  const int64_t model_frame_us = model->frame_us;
  if (*frame_us != model_frame_us || absl::GetFlag(FLAGS_frames) != network.frames) {
    return Fail(absl::StrCat("model ", model->name, " takes stacks of ", network.frames,
                             " frames of ", model_frame_us / 1000.0, " ms (--window-ms ",
                             network.frames * model_frame_us / 1000.0, " --frames ", network.frames,
                             ")"));
  }
  std::map<int64_t, geometry::Pose> truth;
  if (const std::string truth_path = absl::GetFlag(FLAGS_truth); !truth_path.empty()) {
    // Truth lines are keyframes with more keys (sim/scene_files.h reads them as a trajectory).
    absl::StatusOr<sim::PoseTrajectory> read = sim::LoadTrajectory(truth_path);
    if (!read.ok()) return Fail(std::string(read.status().message()));
    for (const sim::PoseKeyframe& k : read->keyframes()) truth[k.t_us] = k.pose;
  }
  std::vector<double> rotation_errors, relative_errors;
  absl::StatusOr<events::FileHeaderInfo> header = events::ReadFileHeader(path);
  if (!header.ok()) return Fail(std::string(header.status().message()));
  if (header->sensor.known() && (header->sensor.width != model->sensor_width ||
                                 header->sensor.height != model->sensor_height)) {
    return Fail(absl::StrCat(path, " is ", header->sensor.width, "x", header->sensor.height,
                             "; model ", model->name, " was trained for ", model->sensor_width, "x",
                             model->sensor_height));
  }

  events::StackOptions stack_options;
  stack_options.frame_us = *frame_us;
  stack_options.frames = network.frames;
  stack_options.stride = absl::GetFlag(FLAGS_stride);
  stack_options.sensor = {model->sensor_width, model->sensor_height};
  if (absl::Status valid = events::ValidateStackOptions(stack_options); !valid.ok()) {
    return Fail(std::string(valid.message()));
  }
  absl::StatusOr<std::unique_ptr<spose::SPoseExecutor>> made =
      pipeline::MakeSPoseExecutor(network, backend);
  if (!made.ok()) return Fail(std::string(made.status().message()));
  std::unique_ptr<spose::SPoseExecutor> executor = *std::move(made);
  if (const auto* loihi =
          dynamic_cast<const backends::loihi2::SPoseLoihi2Executor*>(executor.get())) {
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
  pipeline::StackPoseOptions options;
  options.threshold_px = absl::GetFlag(FLAGS_threshold);
  options.min_confidence = absl::GetFlag(FLAGS_min_confidence);
  options.seed = absl::GetFlag(FLAGS_seed);
  absl::Status failure;
  int64_t unsolved = 0;
  events::EventStacker stacker(
      stack_options,
      [&](const events::EventStack& stack) {
        if (!failure.ok()) return;
        absl::StatusOr<pipeline::StackPose> pose =
            pipeline::EstimateStackPose(*model, *executor, **solver, stack, options);
        if (!pose.ok()) {
          failure = pose.status();
          return;
        }
        if (!pose->solve.ok()) ++unsolved;
        nlohmann::json line = StackPoseToJson(*pose, executor->name());
        if (const auto t = truth.find(pose->t_us); t != truth.end() && pose->solve.ok()) {
          const geometry::Pose& p = pose->solve->pose;
          rotation_errors.push_back(geometry::RotationErrorDeg(p.R, t->second.R));
          relative_errors.push_back(geometry::RelativeTranslationError(p.t, t->second.t));
          line["error"] = {{"rotation_deg", rotation_errors.back()},
                           {"translation", geometry::TranslationError(p.t, t->second.t)},
                           {"relative_translation", relative_errors.back()}};
        }
        std::cout << line.dump() << "\n";
      },
      [&](const events::QuietStacks& run) {
        // A quiet spell is one line however long it is (a gap in time costs nothing).
        unsolved += run.count();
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
      });
  absl::StatusOr<events::DecodedFile> decoded = events::DecodeFile(path, stacker);
  if (!decoded.ok()) return Fail(std::string(decoded.status().message()));
  stacker.Finish();
  std::cout.flush();
  if (!failure.ok()) return Fail(std::string(failure.message()));
  std::string against_truth;
  if (!rotation_errors.empty()) {
    std::sort(rotation_errors.begin(), rotation_errors.end());
    std::sort(relative_errors.begin(), relative_errors.end());
    against_truth = absl::StrFormat(
        "; against --truth (%zu poses): median rotation error %.2f deg, median translation "
        "error %.1f%% of the distance",
        rotation_errors.size(), rotation_errors[rotation_errors.size() / 2],
        100 * relative_errors[relative_errors.size() / 2]);
  }
  std::fprintf(stderr, "neuropose pose: %lld stacks, %lld without a pose%s\n",
               static_cast<long long>(stacker.stats().stacks), static_cast<long long>(unsolved),
               against_truth.c_str());
  return kExitOk;
}

}  // namespace neuropose::client
