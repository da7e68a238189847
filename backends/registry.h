// Backends by name: the NeuroPnP network on cpu or loihi2, and the classical peers opencv-epnp,
// opencv-lm, opencv-p3p, opencv-usac and opengv.
#pragma once

#include <memory>
#include <string>
#include <string_view>
#include <vector>

#include "absl/status/statusor.h"
#include "backends/backend.h"
#include "backends/loihi2/loihi2_options.h"
#include "neuropnp/options.h"
#include "neuropnp/topology.h"

namespace neuropose::backends {

struct BackendConfig {
  // For `cpu`: the paper's CPU settings by default.
  neuropnp::NeuroPnPOptions neuropnp;
  // For `loihi2`: the paper's Loihi settings (M 10, K 10, G 50) and the built-in profile.
  neuropnp::NeuroPnPOptions loihi2 = loihi2::Loihi2PaperOptions();
  neuropnp::SynapseLayout loihi2_layout = neuropnp::SynapseLayout::kFactored;
  int loihi2_lanes = 1;  // hypothesis lanes (0: as many as fit); see loihi2::Loihi2Backend
  // For the OpenCV baselines: RANSAC iterations (L) and confidence of adaptive stopping.
  int ransac_iterations = 100;
  double ransac_confidence = 0.99;
  // The paper's final EPnP refit on the inliers, for every method.
  bool refine_with_epnp = true;
  // After the backend: Levenberg-Marquardt on the reprojection error at the final inliers
  // (cv::solvePnPRefineLM), i.e. the maximum-likelihood pose under Gaussian pixel noise, which
  // the covariance (geometry/pose_covariance.h) describes. Off: the backends' own poses.
  bool polish_pose = false;
};

std::vector<std::string> BackendNames();

// cpu and loihi2 run the NeuroPnP network; the rest are classical peers.
bool IsNetworkBackend(std::string_view name);

// INVALID_ARGUMENT naming the known backends when `name` is not one of them.
absl::StatusOr<std::unique_ptr<PoseBackend>> MakeBackend(std::string_view name,
                                                         const BackendConfig& config);

}  // namespace neuropose::backends
