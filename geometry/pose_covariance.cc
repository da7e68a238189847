#include "geometry/pose_covariance.h"

#include <array>
#include <atomic>
#include <cmath>
#include <limits>

#include <Eigen/Cholesky>
#include <Eigen/Geometry>
#include <opencv2/calib3d.hpp>
#include <opencv2/core/eigen.hpp>

namespace neuropose::geometry {
namespace {

// The confidence's rotation scale: a pose that is ±5° uncertain keeps e^-1 of its support.
constexpr double kConfidenceRotationScaleDeg = 5.0;

// The regularized incomplete beta function I_x(a, b), by its continued fraction (modified
// Lentz), on the side where it converges fast.
double IncompleteBeta(double a, double b, double x) {
  if (x <= 0) return 0;
  if (x >= 1) return 1;
  if (x > (a + 1) / (a + b + 2)) return 1 - IncompleteBeta(b, a, 1 - x);
  const double front = std::exp(std::lgamma(a + b) - std::lgamma(a) - std::lgamma(b) +
                                a * std::log(x) + b * std::log1p(-x)) /
                       a;
  constexpr double kTiny = 1e-300;
  double f = 1, c = 1, d = 0;
  for (int i = 0; i <= 400; ++i) {
    const int m = i / 2;
    double numerator;
    if (i == 0) {
      numerator = 1;
    } else if (i % 2 == 0) {
      numerator = m * (b - m) * x / ((a + 2 * m - 1) * (a + 2 * m));
    } else {
      numerator = -((a + m) * (a + b + m) * x) / ((a + 2 * m) * (a + 2 * m + 1));
    }
    d = 1 + numerator * d;
    d = 1 / (std::abs(d) < kTiny ? kTiny : d);
    c = 1 + numerator / c;
    if (std::abs(c) < kTiny) c = kTiny;
    const double step = c * d;
    f *= step;
    if (std::abs(1 - step) < 1e-12) break;
  }
  return front * (f - 1);
}

}  // namespace

double FQuantile(double p, int d1, int d2) {
  const auto cdf = [&](double f) {
    return IncompleteBeta(d1 / 2.0, d2 / 2.0, d1 * f / (d1 * f + d2));
  };
  double lo = 0, hi = 1;
  while (cdf(hi) < p && hi < 1e12) hi *= 2;
  for (int i = 0; i < 200 && hi - lo > 1e-12 * hi; ++i) {
    const double mid = 0.5 * (lo + hi);
    (cdf(mid) < p ? lo : hi) = mid;
  }
  return 0.5 * (lo + hi);
}

double EstimatedNoiseInflation(int residual_dof) {
  // It depends on ν alone, and a quantile costs a bisection (≈ 4 µs): each ν of the daemon's
  // range (max_points 4096) is computed once, by whichever solve needs it first (a race only
  // computes it twice).
  constexpr int kCached = 8192;
  static std::array<std::atomic<double>, kCached> cache{};
  const auto compute = [&] { return 6 * FQuantile(0.95, 6, residual_dof) / kChiSquare6Bound95; };
  if (residual_dof < 1 || residual_dof >= kCached) return compute();
  std::atomic<double>& slot = cache[static_cast<size_t>(residual_dof)];
  double value = slot.load(std::memory_order_relaxed);
  if (value == 0) {
    value = compute();
    slot.store(value, std::memory_order_relaxed);
  }
  return value;
}

absl::StatusOr<PoseUncertainty> EstimatePoseUncertainty(const PnPProblem& problem, const Pose& pose,
                                                        const std::vector<int>& inliers) {
  const int n = static_cast<int>(inliers.size());
  if (n < 4) {
    return absl::FailedPreconditionError("fewer than 4 inliers: no residual left for the noise");
  }
  // The points in camera orientation (R X, not yet translated): projecting them with rvec 0
  // and tvec t makes OpenCV's derivative by rvec the derivative by δ of exp([δ]×) R X + t,
  // exactly (at rvec 0 the Rodrigues vector and δ agree to first order), and by tvec the
  // derivative by τ; distortion is in both.
  std::vector<cv::Point3d> rotated(n);
  std::vector<cv::Point2d> measured(n);
  for (int k = 0; k < n; ++k) {
    const Eigen::Vector3d Y = pose.R * problem.points3d[inliers[k]];
    rotated[k] = {Y.x(), Y.y(), Y.z()};
    measured[k] = {problem.points2d[inliers[k]].x(), problem.points2d[inliers[k]].y()};
  }
  cv::Mat K;
  cv::eigen2cv(problem.camera.K, K);
  const cv::Mat rvec = cv::Mat::zeros(3, 1, CV_64F);
  const cv::Mat tvec = (cv::Mat_<double>(3, 1) << pose.t.x(), pose.t.y(), pose.t.z());
  std::vector<cv::Point2d> projected;
  cv::Mat jacobian;  // 2n x (3 rvec + 3 tvec + 2 f + 2 c + distortion)
  cv::projectPoints(rotated, rvec, tvec, K, problem.camera.distortion, projected, jacobian);
  Eigen::Matrix<double, Eigen::Dynamic, 6> J(2 * n, 6);
  double squared = 0;
  for (int row = 0; row < 2 * n; ++row) {
    for (int c = 0; c < 6; ++c) J(row, c) = jacobian.at<double>(row, c);
  }
  for (int k = 0; k < n; ++k) {
    const double du = projected[k].x - measured[k].x, dv = projected[k].y - measured[k].y;
    squared += du * du + dv * dv;
  }
  const Matrix6d information = J.transpose() * J;
  const Eigen::LDLT<Matrix6d> factor(information);
  if (factor.info() != Eigen::Success || !factor.isPositive() ||
      factor.vectorD().minCoeff() <= 1e-12 * factor.vectorD().maxCoeff()) {
    return absl::FailedPreconditionError("the inliers do not determine all six pose parameters");
  }
  PoseUncertainty out;
  out.inliers = n;
  out.sigma_px = std::sqrt(squared / (2 * n - 6));
  out.covariance = EstimatedNoiseInflation(2 * n - 6) * out.sigma_px * out.sigma_px *
                   factor.solve(Matrix6d::Identity());
  out.covariance = 0.5 * (out.covariance + out.covariance.transpose());
  const double sigma_rotation_deg =
      std::sqrt(std::max(0.0, out.covariance.topLeftCorner<3, 3>().trace())) * 180.0 / M_PI;
  const double support = static_cast<double>(n) / static_cast<double>(problem.points2d.size());
  out.confidence = support * std::exp(-sigma_rotation_deg / kConfidenceRotationScaleDeg);
  if (!out.covariance.allFinite()) {
    return absl::FailedPreconditionError("the pose covariance is not finite");
  }
  return out;
}

Vector6d PoseError(const Pose& truth, const Pose& estimate) {
  const Eigen::AngleAxisd delta(truth.R * estimate.R.transpose());
  Vector6d e;
  e.head<3>() = delta.angle() * delta.axis();
  e.tail<3>() = truth.t - estimate.t;
  return e;
}

double SquaredMahalanobis(const Vector6d& error, const Matrix6d& covariance) {
  const Eigen::LDLT<Matrix6d> factor(covariance);
  if (factor.info() != Eigen::Success || !factor.isPositive()) {
    return std::numeric_limits<double>::infinity();
  }
  return error.dot(factor.solve(error));
}

}  // namespace neuropose::geometry
