// neuropose eval pnp: the paper's validation experiment (its Figs. 3-4).
// neuropose eval loihi: the paper's Loihi 2 experiment (its Fig. 6), single-threaded.
#include <algorithm>
#include <cstdio>
#include <fstream>
#include <functional>
#include <memory>
#include <string>
#include <thread>

#include <opencv2/imgcodecs.hpp>

#include "absl/flags/commandlineflag.h"
#include "absl/flags/declare.h"
#include "absl/flags/flag.h"
#include "absl/strings/str_join.h"
#include "absl/strings/str_split.h"
#include "backends/registry.h"
#include "base/status_macros.h"
#include "cli/backend_flags.h"
#include "cli/commands.h"
#include "cli/stack_image.h"
#include "eval/fresh_dataset.h"
#include "eval/loihi_experiment.h"
#include "eval/loihi_report.h"
#include "eval/pipeline_experiment.h"
#include "eval/pnp_experiment.h"
#include "eval/report.h"
#include "io/output_file.h"
#include "pipeline/pose_model.h"
#include "sim/object_catalog.h"

ABSL_FLAG(
    std::string, dataset, "",
    "eval pnp: FRESH ground truth JSON (e.g. ../shared/data/fresh/satty-4-far.json) to add as "
    "an object; pose, eval pipeline: the reference file of a model trained on one (default: "
    "its file under ../shared/data)");
ABSL_FLAG(std::string, json, "", "Write the table as JSON to this file");
ABSL_FLAG(std::string, poses, "",
          "eval pipeline: write every solved stack's errors, confidence and landmark "
          "confidences as CSV to this file");
ABSL_FLAG(std::string, plot, "",
          "Draw AUC, rotation and translation error vs outliers to this PNG");
ABSL_FLAG(std::string, compare, "auto",
          "eval pipeline: other models of the same object run on the same stacks, comma-separated "
          "(auto: MODEL-relu, the ReLU comparison network, when there is one; \"\": none)");
ABSL_FLAG(int, sequences, 20, "eval pipeline: held-out simulated sequences");
ABSL_FLAG(std::string, envelope, "",
          "eval pipeline: the operating envelope the held-out sequences are drawn from "
          "(sim/object_catalog.h, e.g. any-attitude; default: the model's own)");
ABSL_FLAG(int, sequence_ms, 300, "eval pipeline: the length of each sequence (10..60000 ms)");
ABSL_DECLARE_FLAG(bool, track);
ABSL_FLAG(int, occlusion_ms, 0,
          "eval pipeline --track: hide the object this long in the middle of each sequence and "
          "report how many stacks each tracked solver takes to re-acquire (0: none; at most half "
          "of --sequence_ms)");
ABSL_FLAG(int, runs, 10, "Runs per outlier ratio (the paper: 10)");
ABSL_FLAG(int, instances, 20, "PnP instances per object (the paper: 20)");
ABSL_FLAG(int, threads, 0, "Worker threads; 0 = one per core");
ABSL_FLAG(std::string, methods,
          "cpu,cpu-fast,cpu-v2,opencv-epnp,opencv-lm,opencv-p3p,opencv-usac,opengv",
          "Comma-separated methods: cpu (paper settings), cpu-fast (every beyond-paper option), "
          "cpu-v2 (the v2 network), loihi2, loihi2-v2, and the classical peers opencv-epnp, "
          "opencv-lm, opencv-p3p, opencv-usac, opengv (eval loihi, when not given: "
          "loihi2,loihi2-v2,cpu,cpu-v2,opencv-epnp,opencv-p3p,opencv-usac,opengv)");
ABSL_FLAG(int, trials, 30,
          "eval loihi: solver seeds per instance (the paper: 30). eval loihi runs on one thread, "
          "since the CPU energy meter is process-wide");
ABSL_FLAG(std::string, objects, "epose-bottle,fresh-satellite",
          "Built-in objects (epose-bottle uses the E-POSE setting, fresh-satellite the FRESH one)");
ABSL_DECLARE_FLAG(uint64_t, seed);
ABSL_DECLARE_FLAG(std::string, model);
ABSL_DECLARE_FLAG(std::string, models_dir);
ABSL_DECLARE_FLAG(int, stride);
ABSL_DECLARE_FLAG(double, threshold);
ABSL_DECLARE_FLAG(double, min_confidence);
ABSL_DECLARE_FLAG(bool, confidence_prior);

namespace neuropose::cli {
namespace {

// A report as JSON, through a temporary file (io/output_file.h).
absl::Status WriteText(const std::string& path, const std::string& text) {
  ASSIGN_OR_RETURN(std::unique_ptr<io::OutputFile> out, io::OutputFile::Open(path, false));
  out->stream() << text;
  return out->Commit();
}

absl::Status WriteJson(const std::string& path, const nlohmann::json& doc) {
  return WriteText(path, doc.dump(2) + "\n");
}

// Counts past this would run for days and hold their results in memory: the paper's are 10-30.
constexpr int kMaxCount = 10'000;

int Fail(const std::string& message) {
  std::fprintf(stderr, "neuropose eval: %s\n", message.c_str());
  return kExitUsage;
}

// Makes the comma-separated methods; they own their backends through `owned`.
absl::Status MakeMethods(const std::string& labels, const backends::BackendConfig& config,
                         std::vector<std::unique_ptr<backends::PoseBackend>>& owned,
                         std::vector<eval::Method>& methods) {
  for (const std::string& label : std::vector<std::string>(absl::StrSplit(labels, ','))) {
    auto made = MakeMethod(label, config);
    if (!made.ok()) return made.status();
    owned.push_back(*std::move(made));
    methods.push_back({label, owned.back().get()});
  }
  return absl::OkStatus();
}

// Progress on stderr every 10%.
std::function<void(int64_t, int64_t)> ProgressPrinter() {
  return [last = -1](int64_t done, int64_t total) mutable {
    const int percent = static_cast<int>(100 * done / total);
    if (percent / 10 != last / 10) std::fprintf(stderr, "neuropose eval: %d%%\n", percent);
    last = percent;
  };
}

// --methods, or `fallback` when it is at its eval pnp default: this absl cannot tell whether a
// flag was set, so the default means "not given" for the experiments with other defaults.
std::string MethodsOr(const std::string& fallback) {
  const absl::CommandLineFlag& flag = absl::GetFlagReflectionHandle(FLAGS_methods);
  return flag.CurrentValue() != flag.DefaultValue() ? absl::GetFlag(FLAGS_methods) : fallback;
}

// neuropose eval loihi: integer instances, loihi2 against the CPU, on this one thread.
int RunEvalLoihi(const backends::BackendConfig& config) {
  // The CPU energy meter is process-wide: a second solving thread would be billed to the solve
  // being metered.
  if (absl::GetFlag(FLAGS_threads) > 1) {
    return Fail("eval loihi runs on one thread (the CPU energy meter is process-wide)");
  }
  // eval loihi compares the paper's three unless told otherwise.
  const std::string labels =
      MethodsOr("loihi2,loihi2-v2,cpu,cpu-v2,opencv-epnp,opencv-p3p,opencv-usac,opengv");
  std::vector<std::unique_ptr<backends::PoseBackend>> backends_owned;
  std::vector<eval::Method> methods;
  if (absl::Status status = MakeMethods(labels, config, backends_owned, methods); !status.ok()) {
    return Fail(std::string(status.message()));
  }
  eval::LoihiExperimentConfig experiment;
  experiment.instances = absl::GetFlag(FLAGS_instances);
  experiment.trials = absl::GetFlag(FLAGS_trials);
  experiment.seed = absl::GetFlag(FLAGS_seed);
  if (experiment.instances < 1 || experiment.instances > kMaxCount || experiment.trials < 1 ||
      experiment.trials > kMaxCount) {
    return Fail(absl::StrCat("--instances and --trials must be 1..", kMaxCount));
  }
  experiment.progress = ProgressPrinter();
  absl::StatusOr<eval::LoihiReport> report = eval::RunLoihiExperiment(methods, experiment);
  if (!report.ok()) return Fail(std::string(report.status().message()));
  std::fputs(eval::FormatLoihiTable(*report).c_str(), stdout);
  if (const std::string path = absl::GetFlag(FLAGS_json); !path.empty()) {
    if (absl::Status written = WriteJson(path, eval::LoihiReportToJson(*report)); !written.ok()) {
      return Fail(std::string(written.message()));
    }
  }
  if (const std::string path = absl::GetFlag(FLAGS_plot); !path.empty()) {
    if (absl::Status status = eval::WriteLoihiPlotPng(*report, path); !status.ok()) {
      return Fail(std::string(status.message()));
    }
  }
  return kExitOk;
}

// neuropose eval pipeline: SPose, then each PnP solver, on held-out simulated sequences.
int RunEvalPipeline(const backends::BackendConfig& config) {
  if (absl::Status distinct =
          io::CheckOutputsAreDistinct({}, {{"--json", absl::GetFlag(FLAGS_json)},
                                           {"--plot", absl::GetFlag(FLAGS_plot)},
                                           {"--poses", absl::GetFlag(FLAGS_poses)}});
      !distinct.ok()) {
    return Fail(std::string(distinct.message()));
  }
  std::string models_dir = absl::GetFlag(FLAGS_models_dir);
  if (models_dir.empty()) models_dir = pipeline::DefaultModelsDirectory();
  absl::StatusOr<pipeline::PoseModel> model =
      pipeline::FindPoseModel(absl::GetFlag(FLAGS_model), models_dir, absl::GetFlag(FLAGS_dataset));
  if (!model.ok()) return Fail(std::string(model.status().message()));
  std::vector<pipeline::PoseModel> others;
  std::vector<std::string> compare =
      absl::StrSplit(absl::GetFlag(FLAGS_compare), ',', absl::SkipEmpty());
  if (compare.size() == 1 && compare.front() == "auto") {
    compare.clear();
    const std::vector<std::string> known = pipeline::ListPoseModels(models_dir);
    const std::string relu = model->name + "-relu";
    if (std::find(known.begin(), known.end(), relu) != known.end()) compare.push_back(relu);
  }
  for (const std::string& name : compare) {
    absl::StatusOr<pipeline::PoseModel> other =
        pipeline::FindPoseModel(name, models_dir, absl::GetFlag(FLAGS_dataset));
    if (!other.ok()) return Fail(std::string(other.status().message()));
    others.push_back(*std::move(other));
  }
  std::vector<const pipeline::PoseModel*> models = {&*model};
  for (const pipeline::PoseModel& other : others) models.push_back(&other);
  // The held-out sequences are the model's object moving as its training data did.
  // By default the model's own envelope (its object's default for a model that records none).
  const std::string envelope =
      absl::GetFlag(FLAGS_envelope).empty() ? model->envelope : absl::GetFlag(FLAGS_envelope);
  absl::StatusOr<sim::SimObject> object =
      sim::LoadSimObject(model->scene, model->dataset, envelope);
  if (!object.ok()) return Fail(std::string(object.status().message()));
  eval::PipelineExperimentOptions options;
  options.solvers =
      absl::StrSplit(MethodsOr(absl::StrJoin(options.solvers, ",")), ',', absl::SkipEmpty());
  options.sequences = absl::GetFlag(FLAGS_sequences);
  options.sequence_us = int64_t{absl::GetFlag(FLAGS_sequence_ms)} * 1000;
  options.track = absl::GetFlag(FLAGS_track);
  options.occlusion_us = int64_t{absl::GetFlag(FLAGS_occlusion_ms)} * 1000;
  // --seed draws another set of held-out sequences (e.g. to choose a cut on one, report another).
  options.seed += absl::GetFlag(FLAGS_seed);
  options.stride = absl::GetFlag(FLAGS_stride);
  options.threshold_px = absl::GetFlag(FLAGS_threshold);
  options.min_confidence = absl::GetFlag(FLAGS_min_confidence);
  options.confidence_as_prior = absl::GetFlag(FLAGS_confidence_prior);
  options.backend_config = config;
  if (options.sequences < 1 || options.stride < 1) {
    return Fail("--sequences and --stride must be >= 1");
  }
  if (options.sequence_us < 10'000 || options.sequence_us > 60'000'000) {
    return Fail("--sequence_ms must be in [10, 60000]");
  }
  if (options.occlusion_us < 0 || (options.occlusion_us > 0 && !options.track) ||
      2 * options.occlusion_us > options.sequence_us) {
    return Fail("--occlusion_ms needs --track and must be in [0, --sequence_ms / 2]");
  }
  absl::StatusOr<eval::PipelineReport> report =
      eval::RunPipelineExperiment(models, *object, options);
  if (!report.ok()) return Fail(std::string(report.status().message()));
  std::fputs(eval::PipelineTable(*report).c_str(), stdout);
  if (const std::string path = absl::GetFlag(FLAGS_json); !path.empty()) {
    if (absl::Status written = WriteJson(path, eval::PipelineJson(*report)); !written.ok()) {
      return Fail(std::string(written.message()));
    }
  }
  if (const std::string path = absl::GetFlag(FLAGS_poses); !path.empty()) {
    if (absl::Status written = WriteText(path, eval::PipelinePosesCsv(*report)); !written.ok()) {
      return Fail(std::string(written.message()));
    }
  }
  if (const std::string path = absl::GetFlag(FLAGS_plot); !path.empty()) {
    if (absl::Status written = WriteImage(eval::PipelinePlot(*report), path); !written.ok()) {
      return Fail(std::string(written.message()));
    }
  }
  return kExitOk;
}

}  // namespace

int RunEval(const std::vector<std::string>& args) {
  if (args.size() != 1 ||
      (args.front() != "pnp" && args.front() != "loihi" && args.front() != "pipeline")) {
    return Fail(
        "usage: neuropose eval pnp [flags]  (the validation experiment, Figs. 3-4)\n"
        "       neuropose eval loihi [flags]  (the Loihi 2 experiment, Fig. 6; one thread)\n"
        "       neuropose eval pipeline [--model builtin]  (SPose + PnP on held-out sequences, "
        "Table 1)");
  }
  absl::StatusOr<backends::BackendConfig> config = BackendConfigFromFlags();
  if (!config.ok()) return Fail(std::string(config.status().message()));
  if (args.front() == "pipeline") return RunEvalPipeline(*config);
  if (args.front() == "loihi") return RunEvalLoihi(*config);

  std::vector<std::unique_ptr<backends::PoseBackend>> backends_owned;
  std::vector<eval::Method> methods;
  if (absl::Status status =
          MakeMethods(absl::GetFlag(FLAGS_methods), *config, backends_owned, methods);
      !status.ok()) {
    return Fail(std::string(status.message()));
  }

  std::vector<eval::ExperimentObject> objects;
  const int instances = absl::GetFlag(FLAGS_instances);
  if (instances < 1 || instances > kMaxCount) {
    return Fail(absl::StrCat("--instances must be 1..", kMaxCount));
  }
  if (absl::GetFlag(FLAGS_runs) < 1 || absl::GetFlag(FLAGS_runs) > kMaxCount) {
    return Fail(absl::StrCat("--runs must be 1..", kMaxCount));
  }
  if (absl::GetFlag(FLAGS_threads) < 0 || absl::GetFlag(FLAGS_threads) > 1024) {
    return Fail("--threads must be 0 (one per core)..1024");
  }
  for (const std::string& name :
       std::vector<std::string>(absl::StrSplit(absl::GetFlag(FLAGS_objects), ','))) {
    if (name.empty()) continue;
    if (name != "epose-bottle" && name != "fresh-satellite") {
      return Fail("unknown object '" + name + "'; known: epose-bottle, fresh-satellite");
    }
    objects.push_back({eval::BuiltinScene(name, instances, 7),
                       name == "epose-bottle" ? eval::EposeSetting() : eval::FreshSetting()});
  }
  if (const std::string dataset = absl::GetFlag(FLAGS_dataset); !dataset.empty()) {
    absl::StatusOr<eval::ObjectScene> fresh = eval::LoadFreshScene(dataset, instances);
    if (!fresh.ok()) return Fail(std::string(fresh.status().message()));
    objects.push_back({*std::move(fresh), eval::FreshSetting()});
  }

  eval::ExperimentConfig experiment;
  experiment.instances_per_object = instances;
  experiment.runs = absl::GetFlag(FLAGS_runs);
  experiment.seed = absl::GetFlag(FLAGS_seed) + 1;
  const int threads = absl::GetFlag(FLAGS_threads);
  experiment.threads =
      threads > 0 ? threads : static_cast<int>(std::thread::hardware_concurrency());
  experiment.progress = ProgressPrinter();
  absl::StatusOr<eval::ExperimentReport> report = eval::RunExperiment(objects, methods, experiment);
  if (!report.ok()) return Fail(std::string(report.status().message()));
  std::fputs(eval::FormatTable(*report).c_str(), stdout);
  if (const std::string path = absl::GetFlag(FLAGS_json); !path.empty()) {
    if (absl::Status written = WriteJson(path, eval::ReportToJson(*report, experiment));
        !written.ok()) {
      return Fail(std::string(written.message()));
    }
  }
  if (const std::string path = absl::GetFlag(FLAGS_plot); !path.empty()) {
    if (absl::Status status = eval::WritePlotPng(*report, path); !status.ok()) {
      return Fail(std::string(status.message()));
    }
  }
  return kExitOk;
}

}  // namespace neuropose::cli
