#include "geometry/epnp_refinement.h"

#include <opencv2/calib3d.hpp>
#include <opencv2/core/eigen.hpp>

#include "absl/strings/str_cat.h"

namespace neuropose::geometry {

absl::StatusOr<Pose> RefineWithEpnp(const PnPProblem& problem, const std::vector<int>& inliers) {
  if (static_cast<int>(inliers.size()) < kMinEpnpPoints) {
    return absl::FailedPreconditionError(
        absl::StrCat("EPnP needs ", kMinEpnpPoints, " inliers, got ", inliers.size()));
  }
  std::vector<cv::Point3d> object;
  std::vector<cv::Point2d> image;
  for (int i : inliers) {
    const auto& X = problem.points3d[static_cast<size_t>(i)];
    const auto& x = problem.points2d[static_cast<size_t>(i)];
    object.emplace_back(X.x(), X.y(), X.z());
    image.emplace_back(x.x(), x.y());
  }
  cv::Mat K, rvec, tvec, R;
  cv::eigen2cv(problem.camera.K, K);
  bool ok = false;
  try {
    ok = cv::solvePnP(object, image, K, problem.camera.distortion, rvec, tvec, false,
                      cv::SOLVEPNP_EPNP);
  } catch (const cv::Exception& e) {
    return absl::FailedPreconditionError(absl::StrCat("EPnP failed: ", e.what()));
  }
  if (!ok) return absl::FailedPreconditionError("EPnP found no pose");
  cv::Rodrigues(rvec, R);
  Pose pose;
  cv::cv2eigen(R, pose.R);
  cv::cv2eigen(tvec, pose.t);
  if (!pose.R.allFinite() || !pose.t.allFinite()) {
    return absl::FailedPreconditionError("EPnP returned a non-finite pose");
  }
  return pose;
}

}  // namespace neuropose::geometry
