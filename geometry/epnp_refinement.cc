#include "geometry/epnp_refinement.h"

#include <opencv2/calib3d.hpp>
#include <opencv2/core/eigen.hpp>

#include "absl/strings/str_cat.h"
#include "geometry/metrics.h"
#include "geometry/problem_validation.h"

namespace neuropose::geometry {
namespace {

// The inliers' correspondences as OpenCV takes them.
void GatherInliers(const PnPProblem& problem, const std::vector<int>& inliers,
                   std::vector<cv::Point3d>& object, std::vector<cv::Point2d>& image) {
  object.reserve(inliers.size());
  image.reserve(inliers.size());
  for (int i : inliers) {
    const auto& X = problem.points3d[static_cast<size_t>(i)];
    const auto& x = problem.points2d[static_cast<size_t>(i)];
    object.emplace_back(X.x(), X.y(), X.z());
    image.emplace_back(x.x(), x.y());
  }
}

}  // namespace

absl::StatusOr<Pose> RefineWithEpnp(const PnPProblem& problem, const std::vector<int>& inliers) {
  if (static_cast<int>(inliers.size()) < kMinEpnpPoints) {
    return absl::FailedPreconditionError(
        absl::StrCat("EPnP needs ", kMinEpnpPoints, " inliers, got ", inliers.size()));
  }
  std::vector<cv::Point3d> object;
  std::vector<cv::Point2d> image;
  GatherInliers(problem, inliers, object, image);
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

absl::StatusOr<Pose> RefineWithLm(const PnPProblem& problem, const std::vector<int>& inliers,
                                  const Pose& initial) {
  if (static_cast<int>(inliers.size()) < kMinEpnpPoints) {
    return absl::FailedPreconditionError(
        absl::StrCat("the polish needs ", kMinEpnpPoints, " inliers, got ", inliers.size()));
  }
  std::vector<cv::Point3d> object;
  std::vector<cv::Point2d> image;
  GatherInliers(problem, inliers, object, image);
  cv::Mat K, R, rvec, tvec;
  cv::eigen2cv(problem.camera.K, K);
  cv::eigen2cv(initial.R, R);
  cv::Rodrigues(R, rvec);
  cv::eigen2cv(initial.t, tvec);
  try {
    cv::solvePnPRefineLM(object, image, K, problem.camera.distortion, rvec, tvec);
  } catch (const cv::Exception& e) {
    return absl::FailedPreconditionError(absl::StrCat("the LM polish failed: ", e.what()));
  }
  cv::Rodrigues(rvec, R);
  Pose pose;
  cv::cv2eigen(R, pose.R);
  cv::cv2eigen(tvec, pose.t);
  if (!pose.R.allFinite() || !pose.t.allFinite()) {
    return absl::FailedPreconditionError("the LM polish returned a non-finite pose");
  }
  return pose;
}

VerifiedRefit RefitUntilStable(const PnPProblem& problem, const Pose& start,
                               std::vector<int> fit_on, int rounds, RefitMethod method) {
  VerifiedRefit out{start, ReprojectionInliers(problem, start)};
  for (int round = 0; round < rounds; ++round) {
    if (static_cast<int>(fit_on.size()) < kMinCorrespondences) break;
    absl::StatusOr<Pose> refit = method == RefitMethod::kEpnp
                                     ? RefineWithEpnp(problem, fit_on)
                                     : RefineWithLm(problem, fit_on, out.pose);
    if (!refit.ok()) break;
    std::vector<int> explained = ReprojectionInliers(problem, *refit);
    if (explained.size() < out.inliers.size()) break;
    out.pose = *refit;
    out.refined = true;
    out.inliers = explained;
    if (explained == fit_on) break;
    fit_on = std::move(explained);
  }
  return out;
}

}  // namespace neuropose::geometry
