// neuropose simulate: events and ground truth from a rendered scene (sim/event_simulator.h).
//   neuropose simulate [--mesh F --landmarks F --trajectory F --camera F] --out F [--truth F]
// Without the four scene files, the built-in scene (sim/default_scene.h).
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <memory>
#include <string>
#include <vector>

#include "absl/flags/declare.h"
#include "absl/flags/flag.h"
#include "absl/strings/str_cat.h"
#include "absl/strings/str_join.h"
#include "base/status_macros.h"
#include "cli/commands.h"
#include "cli/event_flags.h"
#include "events/event_encoder.h"
#include "events/event_file.h"
#include "io/output_file.h"
#include "objects/object_files.h"
#include "objects/triangle_mesh.h"
#include "sim/default_scene.h"
#include "sim/event_simulator.h"
#include "sim/scene_files.h"

ABSL_DECLARE_FLAG(uint64_t, seed);  // solve_command.cc's, here the pixel model's seed

ABSL_FLAG(std::string, mesh, "", "simulate: the object mesh, .obj or FRESH .json");
ABSL_FLAG(std::string, landmarks, "",
          "simulate: {\"points3d\": [[X,Y,Z],...]} or a FRESH .json (landmarks_3d)");
ABSL_FLAG(std::string, trajectory, "",
          "simulate: JSON Lines keyframes {\"t_us\", \"R\", \"t\"} (object to camera)");
ABSL_FLAG(std::string, camera, "", "simulate: {\"width\", \"height\", \"K\", \"dist\"}");
ABSL_FLAG(std::string, truth, "",
          "simulate: write the ground truth here (JSON Lines); pose: read it, and add each "
          "pose's error");
ABSL_FLAG(std::string, dvs_model, "default",
          "simulate: pixel model preset, default (v2e's defaults) or noisy (v2e's noisy)");
ABSL_FLAG(double, contrast_threshold, 0,
          "simulate: ON and OFF log-intensity thresholds (0: the preset's, 0.2)");
ABSL_FLAG(double, threshold_sigma, -1, "simulate: per-pixel threshold mismatch (-1: preset)");
ABSL_FLAG(int64_t, refractory_us, -1, "simulate: refractory period in us (-1: preset)");
ABSL_FLAG(double, leak_hz, -1, "simulate: leak event rate per pixel in Hz (-1: preset)");
ABSL_FLAG(double, shot_noise_hz, -1, "simulate: shot-noise rate per pixel in Hz (-1: preset)");
ABSL_FLAG(int, supersample, 2, "simulate: render samples per pixel along each axis");

namespace neuropose::cli {
namespace {

constexpr char kSimulateUsage[] =
    "usage: neuropose simulate [--mesh F --landmarks F --trajectory F --camera F] "
    "--out FILE(.raw|.csv|.aedat4) [--truth FILE.jsonl] [--to evt2|evt3|csv|aedat4] "
    "[--window-ms 50 --frames 5 --stride 1]";

int Fail(const std::string& message) {
  std::fprintf(stderr, "neuropose simulate: %s\n", message.c_str());
  return kExitUsage;
}

absl::StatusOr<sim::Scene> LoadScene() {
  const std::string mesh = absl::GetFlag(FLAGS_mesh);
  const std::string landmarks = absl::GetFlag(FLAGS_landmarks);
  const std::string trajectory = absl::GetFlag(FLAGS_trajectory);
  const std::string camera = absl::GetFlag(FLAGS_camera);
  std::vector<std::string> missing;
  if (mesh.empty()) missing.push_back("--mesh");
  if (landmarks.empty()) missing.push_back("--landmarks");
  if (trajectory.empty()) missing.push_back("--trajectory");
  if (camera.empty()) missing.push_back("--camera");
  if (missing.size() == 4) return sim::DefaultScene();
  if (!missing.empty()) {
    return absl::InvalidArgumentError(
        absl::StrCat("a scene needs all four files (or none, for the built-in one); missing ",
                     absl::StrJoin(missing, ", ")));
  }
  ASSIGN_OR_RETURN(objects::TriangleMesh m, objects::LoadMesh(mesh));
  ASSIGN_OR_RETURN(std::vector<Eigen::Vector3d> l, objects::LoadLandmarks(landmarks));
  ASSIGN_OR_RETURN(sim::PoseTrajectory t, sim::LoadTrajectory(trajectory));
  ASSIGN_OR_RETURN(objects::Camera c, objects::LoadCamera(camera));
  return sim::Scene{std::move(m), std::move(l), c, std::move(t)};
}

absl::StatusOr<sim::SimulationOptions> OptionsFromFlags() {
  sim::SimulationOptions options;
  const std::string preset = absl::GetFlag(FLAGS_dvs_model);
  if (preset == "noisy") {
    options.contrast = sim::ContrastModelOptions::Noisy();
  } else if (preset != "default") {
    return absl::InvalidArgumentError(
        absl::StrCat("--dvs-model must be default or noisy, not '", preset, "'"));
  }
  sim::ContrastModelOptions& c = options.contrast;
  if (const double v = absl::GetFlag(FLAGS_contrast_threshold); v != 0) {
    c.threshold_on = c.threshold_off = v;
  }
  if (const double v = absl::GetFlag(FLAGS_threshold_sigma); v != -1) c.threshold_sigma = v;
  if (const int64_t v = absl::GetFlag(FLAGS_refractory_us); v != -1) c.refractory_us = v;
  if (const double v = absl::GetFlag(FLAGS_leak_hz); v != -1) c.leak_rate_hz = v;
  if (const double v = absl::GetFlag(FLAGS_shot_noise_hz); v != -1) c.shot_noise_rate_hz = v;
  c.seed = absl::GetFlag(FLAGS_seed);
  options.shading.supersample = absl::GetFlag(FLAGS_supersample);

  absl::StatusOr<int64_t> frame_us = FrameMicrosecondsFromFlags();
  if (!frame_us.ok()) return frame_us.status();
  options.frame_us = *frame_us;
  options.frames = absl::GetFlag(FLAGS_frames);
  options.stride = absl::GetFlag(FLAGS_stride);
  RETURN_IF_ERROR(sim::ValidateSimulationOptions(options));
  return options;
}

}  // namespace

int RunSimulate(const std::vector<std::string>& args) {
  if (!args.empty())
    return Fail(absl::StrCat("unexpected argument '", args[0], "'\n", kSimulateUsage));
  const std::string out_path = absl::GetFlag(FLAGS_out);
  if (out_path.empty()) return Fail(absl::StrCat("--out is required\n", kSimulateUsage));
  absl::StatusOr<events::EventFormat> format = absl::GetFlag(FLAGS_to).empty()
                                                   ? events::FormatForOutputName(out_path)
                                                   : events::ParseFormatId(absl::GetFlag(FLAGS_to));
  if (!format.ok()) return Fail(std::string(format.status().message()));
  absl::StatusOr<sim::SimulationOptions> options = OptionsFromFlags();
  if (!options.ok()) return Fail(std::string(options.status().message()));
  absl::StatusOr<sim::Scene> scene = LoadScene();
  if (!scene.ok()) return Fail(std::string(scene.status().message()));

  absl::StatusOr<events::EncoderOptions> encoder_options =
      EncoderOptionsFromFlags(*format, {scene->camera.width, scene->camera.height});
  if (!encoder_options.ok()) return Fail(std::string(encoder_options.status().message()));
  const std::string truth_path = absl::GetFlag(FLAGS_truth);
  const std::vector<std::pair<std::string, std::string>> inputs = {
      {"--mesh", absl::GetFlag(FLAGS_mesh)},
      {"--landmarks", absl::GetFlag(FLAGS_landmarks)},
      {"--trajectory", absl::GetFlag(FLAGS_trajectory)},
      {"--camera", absl::GetFlag(FLAGS_camera)}};
  if (absl::Status distinct =
          io::CheckOutputsAreDistinct(inputs, {{"--out", out_path}, {"--truth", truth_path}});
      !distinct.ok()) {
    return Fail(std::string(distinct.message()));
  }
  absl::StatusOr<std::unique_ptr<io::OutputFile>> out = io::OutputFile::Open(out_path);
  if (!out.ok()) return Fail(std::string(out.status().message()));
  std::unique_ptr<io::OutputFile> truth;
  if (!truth_path.empty()) {
    absl::StatusOr<std::unique_ptr<io::OutputFile>> opened =
        io::OutputFile::Open(truth_path, /*binary=*/false);
    if (!opened.ok()) return Fail(std::string(opened.status().message()));
    truth = *std::move(opened);
  }
  std::unique_ptr<events::EventEncoder> encoder = events::MakeEncoder(*format, *encoder_options);
  events::EncodingSink sink(*encoder, (*out)->stream());
  absl::StatusOr<sim::SimulationStats> stats =
      sim::Simulate(*scene, *options, sink, [&](const sim::TruthRecord& r) {
        if (truth != nullptr) truth->stream() << sim::TruthToJson(r).dump() << '\n';
      });
  absl::Status status = stats.ok() ? sink.Finish() : stats.status();
  // Both outputs are complete before either is moved into place.
  if (status.ok()) status = (*out)->Commit();
  if (status.ok() && truth != nullptr) status = truth->Commit();
  if (!status.ok()) return Fail(std::string(status.message()));
  const sim::PoseTrajectory& trajectory = scene->trajectory;
  const double seconds = static_cast<double>(trajectory.end_us() - trajectory.start_us()) * 1e-6;
  std::printf("scene: %s, %dx%d, %zu triangles, %zu landmarks\n",
              absl::GetFlag(FLAGS_mesh).empty() ? "built-in" : absl::GetFlag(FLAGS_mesh).c_str(),
              scene->camera.width, scene->camera.height, scene->mesh.triangles.size(),
              scene->landmarks.size());
  std::printf("simulated_s: %.6f\n", seconds);
  const auto per_second = [&](double busy_s) {
    return busy_s > 0 ? static_cast<double>(stats->rendered_frames) / busy_s : 0.0;
  };
  std::printf("rendered_frames: %lld (rendering %.1f frames/s, event model %.1f frames/s)\n",
              static_cast<long long>(stats->rendered_frames), per_second(stats->render_seconds),
              per_second(stats->model_seconds));
  std::printf("events: %lld\n", static_cast<long long>(stats->events));
  std::printf("on_events: %lld\n", static_cast<long long>(stats->contrast.on_events));
  std::printf("noise_events: %lld\n", static_cast<long long>(stats->contrast.noise_events));
  std::printf("truth_records: %lld (stacks from origin %lld us)\n",
              static_cast<long long>(stats->truth_records),
              static_cast<long long>(stats->origin_us));
  std::printf("out: %s (%s)\n", out_path.c_str(), std::string(events::FormatName(*format)).c_str());
  if (!truth_path.empty()) std::printf("truth: %s\n", truth_path.c_str());
  return kExitOk;
}

}  // namespace neuropose::cli
