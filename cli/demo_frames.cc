#include "cli/demo_frames.h"

#include <random>
#include <string>

#include "eval/instances.h"

namespace neuropose::cli {

std::vector<geometry::PnPProblem> DemoFrames(int count, uint64_t seed) {
  const eval::ObjectScene scene = eval::BuiltinScene("fresh-satellite", count, seed + 2026);
  std::mt19937_64 rng(seed);
  const eval::NoiseSetting setting{"demo", 1.0, 10.0, 50.0, 3.0};
  std::vector<geometry::PnPProblem> frames;
  for (int i = 0; i < count && i < static_cast<int>(scene.poses.size()); ++i) {
    eval::PnPInstance instance = eval::PerturbInstance(
        scene.camera, scene.landmarks, scene.keypoints[i], scene.poses[i], setting, 0.3, rng);
    instance.problem.id = "frame-" + std::to_string(i + 1);
    frames.push_back(std::move(instance.problem));
  }
  return frames;
}

}  // namespace neuropose::cli
