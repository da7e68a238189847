// Backends by name: cpu, opencv-epnp, opencv-lm.
#pragma once

#include <memory>
#include <string>
#include <string_view>
#include <vector>

#include "absl/status/statusor.h"
#include "backends/backend.h"
#include "neuropnp/options.h"

namespace neuropose::backends {

struct BackendConfig {
  // For `cpu`.
  neuropnp::NeuroPnPOptions neuropnp;
  // For the OpenCV baselines: RANSAC iterations (L) and confidence of adaptive stopping.
  int ransac_iterations = 100;
  double ransac_confidence = 0.99;
  // The paper's final EPnP refit on the inliers, for every method.
  bool refine_with_epnp = true;
};

std::vector<std::string> BackendNames();

// INVALID_ARGUMENT naming the known backends when `name` is not one of them.
absl::StatusOr<std::unique_ptr<PoseBackend>> MakeBackend(std::string_view name,
                                                         const BackendConfig& config);

}  // namespace neuropose::backends
