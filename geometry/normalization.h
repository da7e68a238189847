// Isotropic preconditioning of DLT data (Hartley & Zisserman, "Multiple View Geometry", 2nd
// ed., Sec. 4.4): centroid to the origin, mean distance sqrt(2) in 2D and sqrt(3) in 3D.
// NeuroPnP's gradient dynamics converge only when Q's eigenvalues are O(1) (DESIGN.md Sec. 2).
#pragma once

#include <vector>

#include <Eigen/Core>

#include "absl/status/statusor.h"
#include "geometry/gross_outliers.h"
#include "geometry/types.h"

namespace neuropose::geometry {

// y = scale * (x - centroid), in homogeneous form Matrix() * [x; 1].
template <int Dim>
struct IsotropicSimilarity {
  using Vector = Eigen::Matrix<double, Dim, 1>;
  using Matrix = Eigen::Matrix<double, Dim + 1, Dim + 1>;

  Vector centroid = Vector::Zero();
  double scale = 1.0;

  Vector Apply(const Vector& x) const { return scale * (x - centroid); }
  Matrix AsMatrix() const {
    Matrix T = Matrix::Identity();
    T.template topLeftCorner<Dim, Dim>() *= scale;
    T.template topRightCorner<Dim, 1>() = -scale * centroid;
    return T;
  }
};
using Similarity2d = IsotropicSimilarity<2>;
using Similarity3d = IsotropicSimilarity<3>;

// The similarity that maps points to mean distance sqrt(Dim) from the origin, fitted to the
// points without gross outliers (so, for data without any, Hartley's fit exactly).
// Precondition: not all points coincide.
template <int Dim>
IsotropicSimilarity<Dim> FitIsotropic(const std::vector<Eigen::Matrix<double, Dim, 1>>& points);

// A problem's correspondences in preconditioned DLT coordinates.
struct NormalizedCorrespondences {
  std::vector<Eigen::Vector2d> image;   // image.Apply(K^-1 x), undistorted
  std::vector<Eigen::Vector3d> object;  // object.Apply(X)
  Similarity2d image_transform;
  Similarity3d object_transform;
  // Pixels per unit of `image` coordinates: converts pixel thresholds.
  double pixels_per_unit = 1.0;
};

// Preconditions a validated problem. INVALID_ARGUMENT when the image points coincide.
absl::StatusOr<NormalizedCorrespondences> NormalizeCorrespondences(const PnPProblem& problem);

}  // namespace neuropose::geometry
