#include "backends/opencv/opencv_ransac_backend.h"

#include <opencv2/calib3d.hpp>
#include <opencv2/core/eigen.hpp>

#include "absl/strings/str_cat.h"
#include "base/status_macros.h"
#include "geometry/epnp_refinement.h"
#include "geometry/problem_validation.h"

namespace neuropose::backends::opencv {

absl::StatusOr<SolveResult> OpencvRansacBackend::Solve(const geometry::PnPProblem& problem,
                                                       uint64_t seed) const {
  const Stopwatch stopwatch;
  RETURN_IF_ERROR(geometry::ValidateProblem(problem));
  std::vector<cv::Point3d> object;
  std::vector<cv::Point2d> image;
  for (size_t i = 0; i < problem.points2d.size(); ++i) {
    object.emplace_back(problem.points3d[i].x(), problem.points3d[i].y(), problem.points3d[i].z());
    image.emplace_back(problem.points2d[i].x(), problem.points2d[i].y());
  }
  cv::Mat K, rvec, tvec, R;
  cv::eigen2cv(problem.camera.K, K);
  std::vector<int> inliers;
  // solvePnPRansac draws from cv::theRNG(), which is per thread.
  cv::theRNG() = cv::RNG(seed);
  bool found = false;
  try {
    found = cv::solvePnPRansac(
        object, image, K, problem.camera.distortion, rvec, tvec, false, settings_.iterations,
        static_cast<float>(problem.threshold_px), settings_.confidence, inliers,
        solver_ == MinimalSolver::kEpnp ? cv::SOLVEPNP_EPNP : cv::SOLVEPNP_ITERATIVE);
  } catch (const cv::Exception& e) {
    return absl::InternalError(absl::StrCat("cv::solvePnPRansac failed: ", e.what()));
  }
  if (!found || inliers.empty()) {
    return absl::NotFoundError("no hypothesis explained any correspondence within the threshold");
  }
  SolveResult result;
  result.backend = std::string(name());
  cv::Rodrigues(rvec, R);
  cv::cv2eigen(R, result.pose.R);
  cv::cv2eigen(tvec, result.pose.t);
  std::sort(inliers.begin(), inliers.end());
  result.inliers = inliers;
  // OpenCV does not report how many hypotheses it drew; hypotheses stays 0.
  if (settings_.refine_with_epnp) {
    if (absl::StatusOr<geometry::Pose> refined = geometry::RefineWithEpnp(problem, inliers);
        refined.ok()) {
      result.pose = *refined;
      result.refined = true;
    }
  }
  result.compute_ms = stopwatch.ElapsedMs();
  return result;
}

}  // namespace neuropose::backends::opencv
