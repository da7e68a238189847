// The paper's final step for every method: EPnP (OpenCV) on the chosen inlier set.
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

}  // namespace neuropose::geometry
