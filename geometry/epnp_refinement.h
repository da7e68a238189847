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

}  // namespace neuropose::geometry
