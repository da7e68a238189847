// How far to trust a pose fitted to 2D-3D correspondences: the first-order (Gauss-Newton)
// covariance of the pose's error from the reprojection Jacobian at its inliers, scaled by a
// noise level estimated from their residuals.
//
// Convention (the README's, the wire's and the JSON lines'): the error is the 6-vector
// e = [δ; τ] with
//   R_true = exp([δ]×) · R_est   (δ a rotation vector in radians, perturbing on the left,
//                                 i.e. in the camera frame)
//   t_true = t_est + τ           (τ in the unit of points3d)
// and the covariance is c(ν) σ² (JᵀJ)⁻¹, J = ∂(reprojection residuals)/∂e at e = 0,
// σ² = Σ‖r_i‖² / ν over the n inliers (pixels²), ν = 2n − 6 residual degrees of freedom.
// For Gaussian pixel noise and the maximum-likelihood pose, σ²(JᵀJ)⁻¹ is the Cramér-Rao
// bound with σ estimated; eᵀ(σ²(JᵀJ)⁻¹)⁻¹e / 6 then follows F(6, ν), not χ²(6)/6, whose tail
// is heavier for the few inliers of a PnP problem. c(ν) = 6 F⁻¹(0.95; 6, ν) / χ²⁻¹(0.95; 6)
// (1.27 at ν = 18, 1.11 at ν = 40, → 1) makes the χ²(6) 95% region of the covariance cover
// 95% of poses under that law. docs/results.md measures how closely it does.
#pragma once

#include <vector>

#include <Eigen/Core>

#include "absl/status/statusor.h"
#include "geometry/se3.h"
#include "geometry/types.h"

namespace neuropose::geometry {

using Matrix6d = Eigen::Matrix<double, 6, 6>;

struct PoseUncertainty {
  Matrix6d covariance = Matrix6d::Zero();  // [δ; τ], see above
  double sigma_px = 0;                     // the noise estimate
  int inliers = 0;                         // n
  // One number for people and for cuts, in [0, 1]: the share of correspondences the pose
  // explains times exp(−σ_θ / 5°), σ_θ the rotation's standard deviation (the square root of
  // the trace of the rotation block). 1 is a pose explaining every point to a fraction of a
  // degree; a pose from a handful of inliers, or one that rotates freely, tends to 0.
  double confidence = 0;
};

// The 95% bound of χ²(6): a pose whose error e has eᵀ Σ⁻¹ e above it is outside its
// covariance's 95% region.
inline constexpr double kChiSquare6Bound95 = 12.5916;

// FAILED_PRECONDITION with fewer than 4 inliers (no residual degree of freedom left) or a
// Jacobian without full rank (points on a line through the camera, all at one pixel).
absl::StatusOr<PoseUncertainty> EstimatePoseUncertainty(const PnPProblem& problem, const Pose& pose,
                                                        const std::vector<int>& inliers);

// The p-quantile of the F(d1, d2) distribution (bisection on its CDF, the regularized
// incomplete beta function).
double FQuantile(double p, int d1, int d2);

// c(ν) above.
double EstimatedNoiseInflation(int residual_dof);

// e = [δ; τ] of `estimate` against `truth`, in the convention above.
Vector6d PoseError(const Pose& truth, const Pose& estimate);

// eᵀ Σ⁻¹ e; infinity when Σ is singular.
double SquaredMahalanobis(const Vector6d& error, const Matrix6d& covariance);

}  // namespace neuropose::geometry
