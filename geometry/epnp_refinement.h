// The final refits on a chosen inlier set: the paper's EPnP (OpenCV) for every method, and the
// optional maximum-likelihood polish after it.
#pragma once

#include <vector>

#include "absl/status/statusor.h"
#include "geometry/types.h"

namespace neuropose::geometry {

// The fewest points cv::solvePnP's EPnP accepts.
inline constexpr int kMinEpnpPoints = 4;

// cv::solvePnP(SOLVEPNP_EPNP) on the given inliers. FAILED_PRECONDITION when there are
// fewer than kMinEpnpPoints inliers or EPnP returns no finite pose; callers then keep the
// hypothesis' own pose.
absl::StatusOr<Pose> RefineWithEpnp(const PnPProblem& problem, const std::vector<int>& inliers);

// Levenberg-Marquardt on the inliers' reprojection error from `initial`
// (cv::solvePnPRefineLM, distortion included): the maximum-likelihood pose under Gaussian
// pixel noise near `initial`. FAILED_PRECONDITION with fewer than kMinEpnpPoints inliers or a
// non-finite result; callers then keep `initial`.
absl::StatusOr<Pose> RefineWithLm(const PnPProblem& problem, const std::vector<int>& inliers,
                                  const Pose& initial);

// A pose refit on its inliers until they stop changing.
enum class RefitMethod {
  kEpnp,  // RefineWithEpnp: from the inliers alone
  kLm,    // RefineWithLm: from the pose being refit
};
struct VerifiedRefit {
  Pose pose;
  std::vector<int> inliers;  // those `pose` reprojects within the threshold
  bool refined = false;      // a refit was taken
};

// Refits `start` on `fit_on` by `method`, re-verifies the refit by reprojection and refits
// again on what it explains, while that set changes and has at least kMinCorrespondences, for
// at most `rounds` (0: `start` as it is). A refit that explains fewer correspondences than the
// pose it would replace is not taken, so the inliers never shrink below start's.
VerifiedRefit RefitUntilStable(const PnPProblem& problem, const Pose& start,
                               std::vector<int> fit_on, int rounds, RefitMethod method);

}  // namespace neuropose::geometry
