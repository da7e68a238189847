#include "geometry/gross_outliers.h"

#include <algorithm>
#include <cmath>
#include <cstddef>

namespace neuropose::geometry {

namespace {

double Median(std::vector<double> values) {
  const auto middle = values.begin() + static_cast<std::ptrdiff_t>(values.size() / 2);
  std::nth_element(values.begin(), middle, values.end());
  return *middle;
}

}  // namespace

template <int Dim>
std::vector<Eigen::Matrix<double, Dim, 1>> WithoutGrossOutliers(
    const std::vector<Eigen::Matrix<double, Dim, 1>>& points) {
  if (points.size() < 3) return points;
  Eigen::Matrix<double, Dim, 1> median;
  for (int d = 0; d < Dim; ++d) {
    std::vector<double> coordinate;
    coordinate.reserve(points.size());
    for (const auto& x : points) coordinate.push_back(x(d));
    median(d) = Median(std::move(coordinate));
  }
  std::vector<double> distances;
  distances.reserve(points.size());
  for (const auto& x : points) distances.push_back((x - median).norm());
  const double bound = kGrossOutlierFactor * Median(distances);
  if (!(bound > 0) || !std::isfinite(bound)) return points;
  std::vector<Eigen::Matrix<double, Dim, 1>> kept;
  kept.reserve(points.size());
  for (size_t i = 0; i < points.size(); ++i) {
    if (distances[i] <= bound) kept.push_back(points[i]);
  }
  return kept;
}

template std::vector<Eigen::Vector2d> WithoutGrossOutliers<2>(const std::vector<Eigen::Vector2d>&);
template std::vector<Eigen::Vector3d> WithoutGrossOutliers<3>(const std::vector<Eigen::Vector3d>&);

}  // namespace neuropose::geometry
