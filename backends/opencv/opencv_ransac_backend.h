// The classical baselines: cv::solvePnPRansac, then EPnP on its inliers.
//   opencv-epnp = RobustPnP-EPnP (SOLVEPNP_EPNP), the paper's
//   opencv-lm   = RobustPnP-LM   (SOLVEPNP_ITERATIVE: DLT/EPnP start, Levenberg-Marquardt), the
//                 paper's
//   opencv-p3p  = SOLVEPNP_P3P: 4-point samples (P3P and one point to choose among its roots)
//   opencv-usac = OpenCV 4.6's USAC (cv::UsacParams): P3P samples, MAGSAC++ scoring, inner and
//                 iterative local optimization
// In OpenCV 4.6 epnp and lm both draw 5-point EPnP hypotheses; they differ in the refit on the
// inliers. The inliers are the best hypothesis', as OpenCV returns them.
#pragma once

#include "backends/backend.h"

namespace neuropose::backends::opencv {

enum class MinimalSolver { kEpnp, kIterativeLm, kP3p, kUsacMagsac };

struct RansacSettings {
  int iterations = 100;
  double confidence = 0.99;
  bool refine_with_epnp = true;
};

class OpencvRansacBackend final : public PoseBackend {
 public:
  OpencvRansacBackend(MinimalSolver solver, RansacSettings settings)
      : solver_(solver), settings_(settings) {}

  std::string_view name() const override;
  // `seed` seeds OpenCV's RNG for this thread before the call.
  absl::StatusOr<SolveResult> Solve(const geometry::PnPProblem& problem,
                                    uint64_t seed) const override;

 private:
  MinimalSolver solver_;
  RansacSettings settings_;
};

}  // namespace neuropose::backends::opencv
