#include "geometry/pose_recovery.h"

#include <Eigen/SVD>

namespace neuropose::geometry {

double CheiralSign(const Vector12d& p, const std::vector<Eigen::Vector3d>& object) {
  const Eigen::Vector4d depth_row = p.segment<4>(8);
  int in_front = 0;
  for (const auto& X : object) in_front += depth_row.dot(X.homogeneous()) > 0 ? 1 : -1;
  return in_front >= 0 ? 1.0 : -1.0;
}

absl::StatusOr<Pose> RecoverPose(const Vector12d& p_normalized,
                                 const NormalizedCorrespondences& data) {
  if (!p_normalized.allFinite()) return absl::InvalidArgumentError("DLT solution is not finite");
  const double sign = CheiralSign(p_normalized, data.object);
  const Matrix34d P = data.image_transform.AsMatrix().inverse() *
                      (sign * ToCameraMatrix(p_normalized)) * data.object_transform.AsMatrix();
  const Eigen::Matrix3d M = P.leftCols<3>();
  Eigen::JacobiSVD<Eigen::Matrix3d> svd(M, Eigen::ComputeFullU | Eigen::ComputeFullV);
  const double scale = svd.singularValues().mean();
  if (!(scale > 0)) return absl::InvalidArgumentError("DLT solution has a degenerate rotation");
  Eigen::Matrix3d D = Eigen::Matrix3d::Identity();
  D(2, 2) = (svd.matrixU() * svd.matrixV().transpose()).determinant() < 0 ? -1 : 1;
  Pose pose;
  pose.R = svd.matrixU() * D * svd.matrixV().transpose();
  pose.t = P.col(3) / scale;
  return pose;
}

}  // namespace neuropose::geometry
