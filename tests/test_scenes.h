// Small problems with known answers, shared by the test suites.
#pragma once

#include <random>

#include "eval/instances.h"

namespace neuropose::test_support {

// A FRESH-like satellite instance: N = 18, the given outlier ratio, noise sigma.
inline eval::PnPInstance SatelliteInstance(double outlier_ratio, double sigma_px, uint64_t seed,
                                           double threshold_px = 2.0) {
  const eval::ObjectScene scene = eval::BuiltinScene("fresh-satellite", 1, seed);
  std::mt19937_64 rng(seed);
  const eval::NoiseSetting setting{"test", sigma_px, 10.0, 50.0, threshold_px};
  return eval::PerturbInstance(scene.camera, scene.landmarks, scene.keypoints.front(),
                               scene.poses.front(), setting, outlier_ratio, rng);
}

}  // namespace neuropose::test_support
