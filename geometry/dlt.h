// The DLT linear system for PnP. The parameter vector p = vec(P) stacks the rows of the
// 3x4 camera matrix P: p = [P(0,:), P(1,:), P(2,:)]^T, and x ~ P [X; 1].
#pragma once

#include <Eigen/Core>
#include <Eigen/Geometry>

namespace neuropose::geometry {

using Vector12d = Eigen::Matrix<double, 12, 1>;
using Matrix12d = Eigen::Matrix<double, 12, 12>;
using Matrix34d = Eigen::Matrix<double, 3, 4>;
using DltRowPair = Eigen::Matrix<double, 2, 12>;
using DltRow = Eigen::Matrix<double, 1, 12>;

// The paper's A_i (eq. "monomials"): rows v*P3.X - P2.X and P1.X - u*P3.X of [x]_x P X = 0.
DltRowPair DltRows(const Eigen::Vector2d& x, const Eigen::Vector3d& X);

// The third row of [x]_x P X = 0, u*P2.X - v*P1.X: dependent on the other two for exact data.
DltRow DltThirdRow(const Eigen::Vector2d& x, const Eigen::Vector3d& X);

// The paper's gated block Q'_i (eq. "Q_prime") in closed form: the sum of a a^T over all three
// rows of [x]_x P X = 0, with blocks (1+v^2)Y, -uvY, -uY, (1+u^2)Y, -vY, (u^2+v^2)Y for
// Y = [X;1][X;1]^T. (The paper prints "(i + u^2)"; the derivation gives 1 + u^2.)
Matrix12d GatedBlock(const Eigen::Vector2d& x, const Eigen::Vector3d& X);

// The paper's verification residual r_i = ||A_i p||^2 over the two rows of DltRows.
double AlgebraicResidual(const Eigen::Vector2d& x, const Eigen::Vector3d& X, const Vector12d& p);

// Squared distance between x and the projection of X under P, or +inf behind the camera.
double SquaredReprojectionResidual(const Eigen::Vector2d& x, const Eigen::Vector3d& X,
                                   const Vector12d& p);

inline Matrix34d ToCameraMatrix(const Vector12d& p) {
  Matrix34d P;
  P.row(0) = p.segment<4>(0).transpose();
  P.row(1) = p.segment<4>(4).transpose();
  P.row(2) = p.segment<4>(8).transpose();
  return P;
}

inline Vector12d ToParameterVector(const Matrix34d& P) {
  Vector12d p;
  p << P.row(0).transpose(), P.row(1).transpose(), P.row(2).transpose();
  return p;
}

}  // namespace neuropose::geometry
