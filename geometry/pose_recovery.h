// From a DLT solution p (in preconditioned coordinates) back to a rigid pose.
#pragma once

#include "absl/status/statusor.h"
#include "geometry/dlt.h"
#include "geometry/normalization.h"
#include "geometry/types.h"

namespace neuropose::geometry {

// Undoes the preconditioning (P = T2^-1 P_hat T3 ~ [R | t]), fixes the sign so that most
// object points lie in front of the camera (cheirality), projects the left 3x3 block onto
// SO(3) by SVD (det +1) and divides t by the block's mean singular value.
// INVALID_ARGUMENT when p is not finite or its left block vanishes.
absl::StatusOr<Pose> RecoverPose(const Vector12d& p_normalized,
                                 const NormalizedCorrespondences& data);

// The sign of p for which the majority of the (normalized) object points have positive
// depth: +1 or -1.
double CheiralSign(const Vector12d& p, const std::vector<Eigen::Vector3d>& object);

}  // namespace neuropose::geometry
