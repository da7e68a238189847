// Gross outliers among points, found robustly (medians): the fits and checks that look at a
// point set's spread leave them out so that one far point does not decide the result.
#pragma once

#include <vector>

#include <Eigen/Core>

namespace neuropose::geometry {

// Points farther than this many median distances from the coordinate-wise median are gross
// outliers for the fits and checks that read a point set's spread (a 2D point at 10^6 px among
// points 100 px apart): left in, one would set the centroid and the scale alone and squeeze every
// other point into rounding.
inline constexpr double kGrossOutlierFactor = 50.0;

// The points without gross outliers; all of them when there is none, or when more than half
// coincide (no median distance to measure by).
template <int Dim>
std::vector<Eigen::Matrix<double, Dim, 1>> WithoutGrossOutliers(
    const std::vector<Eigen::Matrix<double, Dim, 1>>& points);

}  // namespace neuropose::geometry
