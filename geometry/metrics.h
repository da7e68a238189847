// Accuracy measures of the paper's experiments.
#pragma once

#include <vector>

#include "geometry/types.h"

namespace neuropose::geometry {

// Geodesic angle of R_a^T R_b, in degrees, in [0, 180].
double RotationErrorDeg(const Eigen::Matrix3d& R_a, const Eigen::Matrix3d& R_b);

// ||t_a - t_b|| in the problem's units.
double TranslationError(const Eigen::Vector3d& t_a, const Eigen::Vector3d& t_b);

// ||t_a - t_b|| / ||t_b||, with t_b the reference.
double RelativeTranslationError(const Eigen::Vector3d& t_a, const Eigen::Vector3d& t_b);

// Reprojection error in pixels of every correspondence under a pose; +inf behind the camera.
std::vector<double> ReprojectionErrorsPx(const PnPProblem& problem, const Pose& pose);

// The correspondences `pose` reprojects within the problem's threshold, ascending.
std::vector<int> ReprojectionInliers(const PnPProblem& problem, const Pose& pose);

// Area under the ROC curve of separating outliers from inliers by a score (larger = more
// outlier-like), by the Mann-Whitney statistic with ties counted half. 1 is a perfect
// separation, 0.5 chance. Returns 1 when either class is empty.
double InlierOutlierAuc(const std::vector<double>& outlier_scores,
                        const std::vector<bool>& is_outlier);

}  // namespace neuropose::geometry
