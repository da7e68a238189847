// Loader of FRESH ground truth (Jawaid et al., spacecraft mock-up; see ../shared/data/README.md)
// into an ObjectScene for the validation experiment.
#pragma once

#include <string>

#include "absl/status/statusor.h"
#include "eval/instances.h"

namespace neuropose::eval {

// FRESH's rectified event camera.
inline constexpr int kFreshImageWidth = 800;
inline constexpr int kFreshImageHeight = 720;

// Reads a FRESH annotation file (JSON):
//   landmarks_3d   N x 3, object frame, millimetres
//   intrinsics     3 x 3 K, pixels (no distortion: the camera is rectified)
//   annotations[]  pose: 4 x 4 object -> camera, millimetres; keypoints: N x 2 pixels, the
//                  exact projections of landmarks_3d under pose and K
// and keeps `max_poses` annotations spread evenly over the file (frames floor(k * total /
// count), k = 0..count-1 with count = min(max_poses, total)), in file order. Every annotation
// is validated, not only the kept ones. The scene is named after the file's stem, in "mm", with
// an 800 x 720 image. Poses are kept as stored (not re-orthonormalized) so that the stored
// keypoints stay their exact projections.
// Errors: NOT_FOUND (naming the path) when the file does not exist; INVALID_ARGUMENT when it
// is not JSON or a field is missing or malformed (naming the field, e.g.
// "annotations[3].keypoints"), or when max_poses < 1. Never throws.
absl::StatusOr<ObjectScene> LoadFreshScene(const std::string& path, int max_poses);

}  // namespace neuropose::eval
