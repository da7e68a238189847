#include <random>

#include <gtest/gtest.h>

#include "backends/cpu/cpu_backend.h"
#include "eval/instances.h"
#include "geometry/metrics.h"

namespace neuropose {
namespace {

TEST(NeuroPnPSmoke, NoiseFreePaperSettings) {
  const eval::ObjectScene scene = eval::BuiltinScene("fresh-satellite", 3, 7);
  std::mt19937_64 rng(1);
  eval::NoiseSetting clean{"clean", 0, 10, 50, 2};
  for (size_t k = 0; k < scene.poses.size(); ++k) {
    eval::PnPInstance instance = eval::PerturbInstance(
        scene.camera, scene.landmarks, scene.keypoints[k], scene.poses[k], clean, 0.3, rng);
    backends::cpu::CpuBackend backend{neuropnp::NeuroPnPOptions{}};
    auto result = backend.Solve(instance.problem, 3);
    ASSERT_TRUE(result.ok()) << result.status();
    std::printf("rot %.3g deg  trans %.3g  inliers %zu  %.1f ms  steps %lld\n",
                geometry::RotationErrorDeg(result->pose.R, instance.truth.R),
                geometry::RelativeTranslationError(result->pose.t, instance.truth.t),
                result->inliers.size(), result->compute_ms,
                static_cast<long long>(result->network->gradient_steps));
  }
}

}  // namespace
}  // namespace neuropose
