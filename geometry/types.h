// Shared value types of the geometry layer: cameras, poses and PnP problems.
#pragma once

#include <string>
#include <vector>

#include <Eigen/Core>
#include <Eigen/Geometry>

namespace neuropose::geometry {

// Pinhole camera with optional OpenCV-model lens distortion.
struct CameraIntrinsics {
  // [[fx, s, cx], [0, fy, cy], [0, 0, 1]] in pixels.
  Eigen::Matrix3d K = Eigen::Matrix3d::Identity();
  // OpenCV distortion coefficients (k1, k2, p1, p2[, k3[, k4, k5, k6[, s1..s4[, tx, ty]]]]);
  // empty means no distortion.
  std::vector<double> distortion;
};

// Rigid transform from object to camera frame: X_cam = R * X_obj + t.
struct Pose {
  Eigen::Matrix3d R = Eigen::Matrix3d::Identity();
  Eigen::Vector3d t = Eigen::Vector3d::Zero();
};

// A pose to try before any hypothesis (a tracker's prediction): a solve starts from it when
// it explains at least `min_inliers` correspondences within the problem's threshold.
struct PoseGuess {
  Pose pose;
  int min_inliers = 6;
};

// One robust PnP instance: N image points (pixels) and the N object points they may show.
struct PnPProblem {
  std::string id;
  CameraIntrinsics camera;
  std::vector<Eigen::Vector2d> points2d;
  std::vector<Eigen::Vector3d> points3d;
  // Inlier threshold on the reprojection error, in pixels.
  double threshold_px = 8.0;
  // Optional prior per correspondence (e.g. a landmark detector's confidence), >= 0, one per
  // point; empty means all alike. NeuroPnP v2's sampler draws in proportion to it
  // (neuropnp/sampling.h); the other solvers ignore it.
  std::vector<double> weights;
};

}  // namespace neuropose::geometry
