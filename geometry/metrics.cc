#include "geometry/metrics.h"

#include <algorithm>
#include <cmath>
#include <limits>
#include <numeric>

#include "geometry/camera.h"

namespace neuropose::geometry {

double RotationErrorDeg(const Eigen::Matrix3d& R_a, const Eigen::Matrix3d& R_b) {
  // atan2 of sine and cosine stays accurate near 0, where acos of the trace loses half the digits.
  const Eigen::Matrix3d M = R_a.transpose() * R_b;
  const double sin_angle =
      0.5 * Eigen::Vector3d(M(2, 1) - M(1, 2), M(0, 2) - M(2, 0), M(1, 0) - M(0, 1)).norm();
  const double cos_angle = 0.5 * (M.trace() - 1.0);
  return std::atan2(sin_angle, cos_angle) * 180.0 / M_PI;
}

double TranslationError(const Eigen::Vector3d& t_a, const Eigen::Vector3d& t_b) {
  return (t_a - t_b).norm();
}

double RelativeTranslationError(const Eigen::Vector3d& t_a, const Eigen::Vector3d& t_b) {
  return (t_a - t_b).norm() / t_b.norm();
}

std::vector<double> ReprojectionErrorsPx(const PnPProblem& problem, const Pose& pose) {
  const std::vector<Eigen::Vector2d> projected =
      ProjectToPixels(problem.camera, pose, problem.points3d);
  std::vector<double> errors(problem.points2d.size());
  for (size_t i = 0; i < errors.size(); ++i) {
    const double depth = (pose.R * problem.points3d[i] + pose.t).z();
    errors[i] = depth > 0 ? (projected[i] - problem.points2d[i]).norm()
                          : std::numeric_limits<double>::infinity();
  }
  return errors;
}

std::vector<int> ReprojectionInliers(const PnPProblem& problem, const Pose& pose) {
  const std::vector<double> errors = ReprojectionErrorsPx(problem, pose);
  std::vector<int> inliers;
  for (size_t i = 0; i < errors.size(); ++i) {
    if (errors[i] <= problem.threshold_px) inliers.push_back(static_cast<int>(i));
  }
  return inliers;
}

double InlierOutlierAuc(const std::vector<double>& outlier_scores,
                        const std::vector<bool>& is_outlier) {
  const size_t n = outlier_scores.size();
  std::vector<size_t> order(n);
  std::iota(order.begin(), order.end(), 0);
  std::sort(order.begin(), order.end(),
            [&](size_t a, size_t b) { return outlier_scores[a] < outlier_scores[b]; });
  // Mid-ranks (1-based) over tied groups, then the Mann-Whitney U of the outlier class.
  double outlier_rank_sum = 0;
  size_t outliers = 0;
  for (size_t begin = 0; begin < n;) {
    size_t end = begin;
    while (end < n && outlier_scores[order[end]] == outlier_scores[order[begin]]) ++end;
    const double mid_rank = 0.5 * static_cast<double>(begin + 1 + end);
    for (size_t k = begin; k < end; ++k) {
      if (is_outlier[order[k]]) {
        outlier_rank_sum += mid_rank;
        ++outliers;
      }
    }
    begin = end;
  }
  const size_t inliers = n - outliers;
  if (outliers == 0 || inliers == 0) return 1.0;
  const double u = outlier_rank_sum - 0.5 * static_cast<double>(outliers * (outliers + 1));
  return u / static_cast<double>(outliers * inliers);
}

}  // namespace neuropose::geometry
