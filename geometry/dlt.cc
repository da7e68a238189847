#include "geometry/dlt.h"

#include <limits>

namespace neuropose::geometry {

DltRowPair DltRows(const Eigen::Vector2d& x, const Eigen::Vector3d& X) {
  const Eigen::Vector4d Xh = X.homogeneous();
  DltRowPair A = DltRowPair::Zero();
  A.block<1, 4>(0, 4) = -Xh.transpose();
  A.block<1, 4>(0, 8) = x.y() * Xh.transpose();
  A.block<1, 4>(1, 0) = Xh.transpose();
  A.block<1, 4>(1, 8) = -x.x() * Xh.transpose();
  return A;
}

DltRow DltThirdRow(const Eigen::Vector2d& x, const Eigen::Vector3d& X) {
  const Eigen::Vector4d Xh = X.homogeneous();
  DltRow a = DltRow::Zero();
  a.segment<4>(0) = -x.y() * Xh.transpose();
  a.segment<4>(4) = x.x() * Xh.transpose();
  return a;
}

Matrix12d GatedBlock(const Eigen::Vector2d& x, const Eigen::Vector3d& X) {
  const double u = x.x(), v = x.y();
  const Eigen::Vector4d Xh = X.homogeneous();
  const Eigen::Matrix4d Y = Xh * Xh.transpose();
  Matrix12d Q;
  Q.block<4, 4>(0, 0) = (1 + v * v) * Y;
  Q.block<4, 4>(0, 4) = -u * v * Y;
  Q.block<4, 4>(0, 8) = -u * Y;
  Q.block<4, 4>(4, 0) = -u * v * Y;
  Q.block<4, 4>(4, 4) = (1 + u * u) * Y;
  Q.block<4, 4>(4, 8) = -v * Y;
  Q.block<4, 4>(8, 0) = -u * Y;
  Q.block<4, 4>(8, 4) = -v * Y;
  Q.block<4, 4>(8, 8) = (u * u + v * v) * Y;
  return Q;
}

double AlgebraicResidual(const Eigen::Vector2d& x, const Eigen::Vector3d& X, const Vector12d& p) {
  return (DltRows(x, X) * p).squaredNorm();
}

double SquaredReprojectionResidual(const Eigen::Vector2d& x, const Eigen::Vector3d& X,
                                   const Vector12d& p) {
  const Eigen::Vector3d projected = ToCameraMatrix(p) * X.homogeneous();
  if (!(projected.z() > 0)) return std::numeric_limits<double>::infinity();
  return (projected.hnormalized() - x).squaredNorm();
}

}  // namespace neuropose::geometry
