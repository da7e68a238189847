#include "geometry/normalization.h"

#include <cmath>

#include "geometry/camera.h"

namespace neuropose::geometry {

template <int Dim>
IsotropicSimilarity<Dim> FitIsotropic(const std::vector<Eigen::Matrix<double, Dim, 1>>& all) {
  const std::vector<Eigen::Matrix<double, Dim, 1>> points = WithoutGrossOutliers<Dim>(all);
  IsotropicSimilarity<Dim> similarity;
  for (const auto& x : points) similarity.centroid += x;
  similarity.centroid /= static_cast<double>(points.size());
  double mean_distance = 0;
  for (const auto& x : points) mean_distance += (x - similarity.centroid).norm();
  mean_distance /= static_cast<double>(points.size());
  similarity.scale = mean_distance > 0 ? std::sqrt(static_cast<double>(Dim)) / mean_distance : 0;
  return similarity;
}

template IsotropicSimilarity<2> FitIsotropic<2>(const std::vector<Eigen::Vector2d>&);
template IsotropicSimilarity<3> FitIsotropic<3>(const std::vector<Eigen::Vector3d>&);

absl::StatusOr<NormalizedCorrespondences> NormalizeCorrespondences(const PnPProblem& problem) {
  NormalizedCorrespondences out;
  const std::vector<Eigen::Vector2d> rays = PixelsToNormalized(problem.camera, problem.points2d);
  out.image_transform = FitIsotropic<2>(rays);
  out.object_transform = FitIsotropic<3>(problem.points3d);
  if (!(out.image_transform.scale > 0) || !std::isfinite(out.image_transform.scale)) {
    return absl::InvalidArgumentError("image points coincide: nothing to estimate a pose from");
  }
  if (!(out.object_transform.scale > 0) || !std::isfinite(out.object_transform.scale)) {
    return absl::InvalidArgumentError("3D points coincide");
  }
  out.image.reserve(rays.size());
  out.object.reserve(rays.size());
  for (const auto& x : rays) out.image.push_back(out.image_transform.Apply(x));
  for (const auto& X : problem.points3d) out.object.push_back(out.object_transform.Apply(X));
  out.pixels_per_unit = GeometricMeanFocal(problem.camera) / out.image_transform.scale;
  return out;
}

}  // namespace neuropose::geometry
