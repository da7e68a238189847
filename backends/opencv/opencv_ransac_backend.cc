#include "backends/opencv/opencv_ransac_backend.h"

#include <opencv2/calib3d.hpp>
#include <opencv2/core/eigen.hpp>

#include "absl/strings/str_cat.h"
#include "base/status_macros.h"
#include "geometry/epnp_refinement.h"
#include "geometry/problem_validation.h"

namespace neuropose::backends::opencv {
namespace {

int PnPFlag(MinimalSolver solver) {
  switch (solver) {
    case MinimalSolver::kEpnp:
      return cv::SOLVEPNP_EPNP;
    case MinimalSolver::kP3p:
      return cv::SOLVEPNP_P3P;
    case MinimalSolver::kIterativeLm:
    case MinimalSolver::kUsacMagsac:
      break;
  }
  return cv::SOLVEPNP_ITERATIVE;
}

}  // namespace

std::string_view OpencvRansacBackend::name() const {
  switch (solver_) {
    case MinimalSolver::kEpnp:
      return "opencv-epnp";
    case MinimalSolver::kIterativeLm:
      return "opencv-lm";
    case MinimalSolver::kP3p:
      return "opencv-p3p";
    case MinimalSolver::kUsacMagsac:
      return "opencv-usac";
  }
  return "opencv";
}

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
    if (solver_ == MinimalSolver::kUsacMagsac) {
      cv::UsacParams usac;
      usac.confidence = settings_.confidence;
      usac.maxIterations = settings_.iterations;
      usac.threshold = problem.threshold_px;
      usac.score = cv::SCORE_METHOD_MAGSAC;
      usac.loMethod = cv::LOCAL_OPTIM_INNER_AND_ITER_LO;
      usac.randomGeneratorState = static_cast<int>(seed & 0x7fffffff);
      usac.isParallel = false;
      found = cv::solvePnPRansac(object, image, K, problem.camera.distortion, rvec, tvec, inliers,
                                 usac);
    } else {
      found = cv::solvePnPRansac(object, image, K, problem.camera.distortion, rvec, tvec, false,
                                 settings_.iterations, static_cast<float>(problem.threshold_px),
                                 settings_.confidence, inliers, PnPFlag(solver_));
    }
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
