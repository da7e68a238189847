// Pixel <-> normalized camera coordinates and projection, with OpenCV's distortion model.
#pragma once

#include <vector>

#include <Eigen/Core>

#include "geometry/types.h"

namespace neuropose::geometry {

// K^-1 [u, v, 1] with lens distortion removed (cv::undistortPoints) when the camera has any.
// Precondition: the camera passed ValidateProblem.
std::vector<Eigen::Vector2d> PixelsToNormalized(const CameraIntrinsics& camera,
                                                const std::vector<Eigen::Vector2d>& pixels);

// Pixel positions of object points under a pose, distortion included.
std::vector<Eigen::Vector2d> ProjectToPixels(const CameraIntrinsics& camera, const Pose& pose,
                                             const std::vector<Eigen::Vector3d>& points3d);

// sqrt(fx * fy): converts a pixel distance into normalized-coordinate units.
double GeometricMeanFocal(const CameraIntrinsics& camera);

}  // namespace neuropose::geometry
