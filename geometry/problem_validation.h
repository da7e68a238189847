// Input checks that every solver runs before touching a problem.
#pragma once

#include "absl/status/status.h"
#include "geometry/types.h"

namespace neuropose::geometry {

// The fewest correspondences a 12-parameter DLT hypothesis is determined by.
inline constexpr int kMinCorrespondences = 6;

// OK when the problem is well formed: matching lengths, at least kMinCorrespondences,
// finite coordinates, a positive finite threshold, an invertible upper-triangular K with
// positive focal lengths, finite distortion with a length OpenCV accepts, and 3D points
// that are not all collinear. Otherwise INVALID_ARGUMENT naming the first problem found.
absl::Status ValidateProblem(const PnPProblem& problem);

// The camera part of ValidateProblem: a finite, invertible upper-triangular K with positive
// focal lengths and K[2][2] = 1, and finite distortion with a length OpenCV accepts.
absl::Status ValidateCamera(const CameraIntrinsics& camera);

// OK when the 3D points span 3D space well enough for the DLT, which has a family of
// spurious solutions on planar scenes. INVALID_ARGUMENT for (near-)coplanar points.
absl::Status ValidateNonCoplanar(const std::vector<Eigen::Vector3d>& points3d);

}  // namespace neuropose::geometry
