#include "geometry/camera.h"

#include <cmath>

#include <opencv2/calib3d.hpp>
#include <opencv2/core/eigen.hpp>

namespace neuropose::geometry {

std::vector<Eigen::Vector2d> PixelsToNormalized(const CameraIntrinsics& camera,
                                                const std::vector<Eigen::Vector2d>& pixels) {
  std::vector<Eigen::Vector2d> normalized;
  normalized.reserve(pixels.size());
  if (camera.distortion.empty()) {
    const Eigen::Matrix3d K_inv = camera.K.inverse();
    for (const auto& x : pixels) {
      const Eigen::Vector3d ray = K_inv * x.homogeneous();
      normalized.emplace_back(ray.hnormalized());
    }
    return normalized;
  }
  std::vector<cv::Point2d> in;
  in.reserve(pixels.size());
  for (const auto& x : pixels) in.emplace_back(x.x(), x.y());
  cv::Mat K_cv;
  cv::eigen2cv(camera.K, K_cv);
  std::vector<cv::Point2d> out;
  cv::undistortPoints(in, out, K_cv, camera.distortion);
  for (const auto& x : out) normalized.emplace_back(x.x, x.y);
  return normalized;
}

std::vector<Eigen::Vector2d> ProjectToPixels(const CameraIntrinsics& camera, const Pose& pose,
                                             const std::vector<Eigen::Vector3d>& points3d) {
  std::vector<Eigen::Vector2d> pixels;
  pixels.reserve(points3d.size());
  if (camera.distortion.empty()) {
    for (const auto& X : points3d) {
      const Eigen::Vector3d x = camera.K * (pose.R * X + pose.t);
      pixels.emplace_back(x.hnormalized());
    }
    return pixels;
  }
  std::vector<cv::Point3d> in;
  in.reserve(points3d.size());
  for (const auto& X : points3d) in.emplace_back(X.x(), X.y(), X.z());
  cv::Mat K_cv, R_cv, rvec;
  cv::eigen2cv(camera.K, K_cv);
  cv::eigen2cv(pose.R, R_cv);
  cv::Rodrigues(R_cv, rvec);
  const cv::Mat tvec = (cv::Mat_<double>(3, 1) << pose.t.x(), pose.t.y(), pose.t.z());
  std::vector<cv::Point2d> out;
  cv::projectPoints(in, rvec, tvec, K_cv, camera.distortion, out);
  for (const auto& x : out) pixels.emplace_back(x.x, x.y);
  return pixels;
}

double GeometricMeanFocal(const CameraIntrinsics& camera) {
  return std::sqrt(camera.K(0, 0) * camera.K(1, 1));
}

}  // namespace neuropose::geometry
