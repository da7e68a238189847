// neuropose demo: one built-in scenario solved by every backend, side by side.
#include <cstdio>
#include <optional>
#include <random>
#include <string>

#include "absl/flags/declare.h"
#include "absl/flags/flag.h"
#include "backends/registry.h"
#include "cli/backend_flags.h"
#include "cli/commands.h"
#include "eval/instances.h"
#include "geometry/metrics.h"

ABSL_DECLARE_FLAG(uint64_t, seed);

namespace neuropose::cli {
namespace {

std::string FormatPose(const geometry::Pose& pose) {
  const Eigen::Quaterniond q(pose.R);
  char buffer[160];
  std::snprintf(buffer, sizeof buffer, "t=(%8.1f %8.1f %8.1f) q=(%+.4f %+.4f %+.4f %+.4f)",
                pose.t.x(), pose.t.y(), pose.t.z(), q.w(), q.x(), q.y(), q.z());
  return buffer;
}

}  // namespace

int RunDemo(const std::vector<std::string>& args) {
  if (!args.empty()) {
    std::fprintf(stderr, "neuropose demo: unexpected argument '%s'\n", args.front().c_str());
    return kExitUsage;
  }
  absl::StatusOr<backends::BackendConfig> config = BackendConfigFromFlags();
  if (!config.ok()) {
    std::fprintf(stderr, "neuropose demo: %s\n", std::string(config.status().message()).c_str());
    return kExitUsage;
  }
  const uint64_t seed = absl::GetFlag(FLAGS_seed);
  const eval::ObjectScene scene = eval::BuiltinScene("fresh-satellite", 1, seed + 2026);
  std::mt19937_64 rng(seed);
  const eval::NoiseSetting setting{"demo", 1.0, 10.0, 50.0, 3.0};
  const eval::PnPInstance instance =
      eval::PerturbInstance(scene.camera, scene.landmarks, scene.keypoints.front(),
                            scene.poses.front(), setting, 0.3, rng);
  int outliers = 0;
  for (bool o : instance.is_outlier) outliers += o;
  std::printf(
      "Scenario: %s, N = %zu correspondences, %d outliers (%.0f%%), noise %.1f px, "
      "threshold %.1f px, seed %llu\n",
      scene.name.c_str(), instance.problem.points2d.size(), outliers,
      100.0 * outliers / static_cast<double>(instance.problem.points2d.size()), setting.sigma_px,
      setting.threshold_px, static_cast<unsigned long long>(seed));
  std::printf("%-18s %s\n\n", "ground truth", FormatPose(instance.truth).c_str());

  struct Entry {
    std::string label;
    std::string method;
  };
  const Entry entries[] = {{"cpu (paper)", "cpu"},         {"cpu (fast)", "cpu-fast"},
                           {"cpu (v2)", "cpu-v2"},         {"loihi2", "loihi2"},
                           {"loihi2 (v2)", "loihi2-v2"},   {"opencv-epnp", "opencv-epnp"},
                           {"opencv-lm", "opencv-lm"},     {"opencv-p3p", "opencv-p3p"},
                           {"opencv-usac", "opencv-usac"}, {"opengv", "opengv"}};
  std::vector<std::pair<std::string, cost::ChipFigures>> chips;
  std::printf("%-14s %9s %10s %9s %9s %10s %12s  %s\n", "backend", "rot[deg]", "trans[mm]", "rel.t",
              "inliers", "time[ms]", "grad.steps", "pose");
  for (const Entry& entry : entries) {
    absl::StatusOr<std::unique_ptr<backends::PoseBackend>> backend =
        MakeMethod(entry.method, *config);
    if (!backend.ok()) {
      std::fprintf(stderr, "neuropose demo: %s\n", std::string(backend.status().message()).c_str());
      return kExitUsage;
    }
    absl::StatusOr<backends::SolveResult> result = (*backend)->Solve(instance.problem, seed);
    if (!result.ok()) {
      std::printf("%-14s failed: %s\n", entry.label.c_str(),
                  std::string(result.status().message()).c_str());
      continue;
    }
    int true_inliers = 0;
    for (int i : result->inliers) true_inliers += !instance.is_outlier[static_cast<size_t>(i)];
    char inliers[32];
    std::snprintf(inliers, sizeof inliers, "%d/%zu", true_inliers, result->inliers.size());
    std::printf("%-14s %9.3f %10.2f %9.2e %9s %10.2f %12s  %s\n", entry.label.c_str(),
                geometry::RotationErrorDeg(result->pose.R, instance.truth.R),
                geometry::TranslationError(result->pose.t, instance.truth.t),
                geometry::RelativeTranslationError(result->pose.t, instance.truth.t), inliers,
                result->compute_ms,
                result->network ? std::to_string(result->network->gradient_steps).c_str() : "-",
                FormatPose(result->pose).c_str());
    if (result->chip) chips.emplace_back(entry.label, *result->chip);
  }
  if (!chips.empty()) std::printf("\n");
  for (const auto& [label, chip] : chips) {
    std::printf(
        "%s on the chip (%s, %s; host time above is the emulation's): %.1f ms, "
        "%lld time steps on %d cores, %.2f mJ dynamic (%.1f mW), %lld saturations\n",
        label.c_str(), chip.source.c_str(), chip.profile.c_str(), 1e3 * chip.chip_time_s,
        static_cast<long long>(chip.time_steps), chip.cores, 1e3 * chip.dynamic_energy_j,
        1e3 * chip.dynamic_power_w, static_cast<long long>(chip.saturations));
  }
  std::printf(
      "\ninliers: true inliers / reported inliers. NeuroPnP (cpu) runs the paper's network, or "
      "v2 (docs/cli.md), emulated in\nfloat64; the paper's network has 16N+15 = %zu "
      "neurons.\n",
      16 * instance.problem.points2d.size() + 15);
  return kExitOk;
}

}  // namespace neuropose::cli
