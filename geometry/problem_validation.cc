#include "geometry/problem_validation.h"

#include <algorithm>
#include <cmath>

#include <Eigen/SVD>

#include "absl/strings/str_cat.h"
#include "base/status_macros.h"
#include "geometry/gross_outliers.h"

namespace neuropose::geometry {
namespace {

// Singular-value ratio (relative to the largest spread) below which the centred points are
// treated as lacking a dimension. Noise-free planar data gives ~1e-16; real objects >1e-2.
constexpr double kDegenerateSpreadRatio = 1e-6;

// Of the points without gross outliers (normalization.h): one far point must not make the rest
// look collinear.
Eigen::Vector3d CentredSingularValues(const std::vector<Eigen::Vector3d>& all) {
  const std::vector<Eigen::Vector3d> points3d = WithoutGrossOutliers<3>(all);
  Eigen::Vector3d centroid = Eigen::Vector3d::Zero();
  for (const auto& X : points3d) centroid += X;
  centroid /= static_cast<double>(points3d.size());
  Eigen::Matrix3d scatter = Eigen::Matrix3d::Zero();
  for (const auto& X : points3d) scatter += (X - centroid) * (X - centroid).transpose();
  Eigen::JacobiSVD<Eigen::Matrix3d> svd(scatter);
  return svd.singularValues().cwiseSqrt();  // descending
}

// Magnitudes past these are not a camera or a scene but overflow waiting to happen: squares
// and products of them stay far inside double's range.
constexpr double kMaxImageCoordinatePx = 1e8;
constexpr double kMaxObjectCoordinate = 1e12;
constexpr double kMaxIntrinsic = 1e8;
// Real calibrations (OpenCV's rational and thin-prism models included) stay within tens;
// beyond this the model cannot be inverted over any image and the pose is noise.
constexpr double kMaxDistortionCoefficient = 1e4;

bool IsValidDistortionLength(size_t n) {
  return n == 0 || n == 4 || n == 5 || n == 8 || n == 12 || n == 14;
}

}  // namespace

absl::Status ValidateCamera(const CameraIntrinsics& camera) {
  const Eigen::Matrix3d& K = camera.K;
  if (!K.allFinite()) return absl::InvalidArgumentError("K is not finite");
  if (K(1, 0) != 0 || K(2, 0) != 0 || K(2, 1) != 0 || K(2, 2) != 1) {
    return absl::InvalidArgumentError("K must be upper triangular with K[2][2] = 1");
  }
  if (!(K(0, 0) > 0) || !(K(1, 1) > 0)) {
    return absl::InvalidArgumentError("K is singular: focal lengths fx and fy must be positive");
  }
  if (K.cwiseAbs().maxCoeff() > kMaxIntrinsic) {
    return absl::InvalidArgumentError(
        absl::StrCat("K has an entry beyond +-", kMaxIntrinsic, " pixels: not a camera"));
  }
  const auto& dist = camera.distortion;
  if (!IsValidDistortionLength(dist.size())) {
    return absl::InvalidArgumentError(
        absl::StrCat("distortion must have 0, 4, 5, 8, 12 or 14 coefficients, got ", dist.size()));
  }
  for (size_t i = 0; i < dist.size(); ++i) {
    if (!std::isfinite(dist[i])) return absl::InvalidArgumentError("distortion is not finite");
    if (std::abs(dist[i]) > kMaxDistortionCoefficient) {
      return absl::InvalidArgumentError(absl::StrCat("distortion coefficient ", i, " is ", dist[i],
                                                     ", beyond +-", kMaxDistortionCoefficient,
                                                     ": not a calibration"));
    }
  }
  return absl::OkStatus();
}

absl::Status ValidateProblem(const PnPProblem& problem) {
  const size_t n = problem.points2d.size();
  if (n != problem.points3d.size()) {
    return absl::InvalidArgumentError(
        absl::StrCat("points2d has ", n, " entries but points3d has ", problem.points3d.size()));
  }
  if (n < static_cast<size_t>(kMinCorrespondences)) {
    return absl::InvalidArgumentError(
        absl::StrCat("need at least ", kMinCorrespondences, " correspondences, got ", n));
  }
  for (size_t i = 0; i < n; ++i) {
    if (!problem.points2d[i].allFinite()) {
      return absl::InvalidArgumentError(absl::StrCat("points2d[", i, "] is not finite"));
    }
    if (!problem.points3d[i].allFinite()) {
      return absl::InvalidArgumentError(absl::StrCat("points3d[", i, "] is not finite"));
    }
    if (problem.points2d[i].cwiseAbs().maxCoeff() > kMaxImageCoordinatePx) {
      return absl::InvalidArgumentError(
          absl::StrCat("points2d[", i, "] is beyond +-", kMaxImageCoordinatePx, " pixels"));
    }
    if (problem.points3d[i].cwiseAbs().maxCoeff() > kMaxObjectCoordinate) {
      return absl::InvalidArgumentError(
          absl::StrCat("points3d[", i, "] is beyond +-", kMaxObjectCoordinate, " units"));
    }
  }
  if (!problem.weights.empty()) {
    if (problem.weights.size() != n) {
      return absl::InvalidArgumentError(absl::StrCat("weights has ", problem.weights.size(),
                                                     " entries for ", n, " correspondences"));
    }
    int positive = 0;
    for (size_t i = 0; i < n; ++i) {
      const double w = problem.weights[i];
      if (!std::isfinite(w) || w < 0 || w > 1e12) {
        return absl::InvalidArgumentError(
            absl::StrCat("weights[", i, "] must be a finite number in [0, 1e12]"));
      }
      positive += w > 0 ? 1 : 0;
    }
    if (positive < kMinCorrespondences) {
      return absl::InvalidArgumentError(absl::StrCat(
          "weights: only ", positive, " are positive; a sample needs ", kMinCorrespondences));
    }
  }
  const Eigen::Vector2d& first = problem.points2d[0];
  if (std::all_of(problem.points2d.begin(), problem.points2d.end(),
                  [&](const Eigen::Vector2d& x) { return x == first; })) {
    return absl::InvalidArgumentError("points2d all coincide: nothing to estimate a pose from");
  }
  if (!std::isfinite(problem.threshold_px) || problem.threshold_px <= 0) {
    return absl::InvalidArgumentError("threshold must be a positive finite number of pixels");
  }
  RETURN_IF_ERROR(ValidateCamera(problem.camera));
  const Eigen::Vector3d spread = CentredSingularValues(problem.points3d);
  if (!(spread(0) > 0) || spread(1) < kDegenerateSpreadRatio * spread(0)) {
    return absl::InvalidArgumentError("3D points are collinear or coincident");
  }
  return absl::OkStatus();
}

absl::Status ValidateNonCoplanar(const std::vector<Eigen::Vector3d>& points3d) {
  const Eigen::Vector3d spread = CentredSingularValues(points3d);
  if (!(spread(0) > 0) || spread(2) < kDegenerateSpreadRatio * spread(0)) {
    return absl::InvalidArgumentError(
        "3D points are coplanar: the DLT needs points that span three dimensions");
  }
  return absl::OkStatus();
}

}  // namespace neuropose::geometry
