// The paper's classical baselines: cv::solvePnPRansac, then EPnP on its inliers.
//   opencv-epnp = RobustPnP-EPnP (SOLVEPNP_EPNP)
//   opencv-lm   = RobustPnP-LM   (SOLVEPNP_ITERATIVE: DLT/EPnP start, Levenberg-Marquardt)
// In OpenCV 4.6 both draw 5-point EPnP hypotheses; they differ in the refit on the inliers.
// The inlier mask is the best hypothesis', as OpenCV returns it.
#pragma once

#include "backends/backend.h"

namespace neuropose::backends::opencv {

enum class MinimalSolver { kEpnp, kIterativeLm };

struct RansacSettings {
  int iterations = 100;
  double confidence = 0.99;
  bool refine_with_epnp = true;
};

class OpencvRansacBackend final : public PoseBackend {
 public:
  OpencvRansacBackend(MinimalSolver solver, RansacSettings settings)
      : solver_(solver), settings_(settings) {}

  std::string_view name() const override {
    return solver_ == MinimalSolver::kEpnp ? "opencv-epnp" : "opencv-lm";
  }
  // `seed` seeds OpenCV's RNG for this thread before the call.
  absl::StatusOr<SolveResult> Solve(const geometry::PnPProblem& problem,
                                    uint64_t seed) const override;

 private:
  MinimalSolver solver_;
  RansacSettings settings_;
};

}  // namespace neuropose::backends::opencv
