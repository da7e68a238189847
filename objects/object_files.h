// The file shapes of a camera and of an object's landmarks (docs/simulate.md, "File shapes"),
// read by the simulator, the trainer and every served model:
//   camera      {"width": W, "height": H, "K": 3x3, "dist": [k1, k2, p1, p2[, k3...]] (optional)}
//   landmarks   {"points3d": [[X, Y, Z], ...]}, or a FRESH file ("landmarks_3d")
#pragma once

#include <string>
#include <vector>

#include <Eigen/Core>
#include <nlohmann/json.hpp>

#include "absl/status/statusor.h"
#include "objects/camera.h"

namespace neuropose::objects {

// INVALID_ARGUMENT naming the field for every shape error.
absl::StatusOr<Camera> ParseCameraJson(const nlohmann::json& doc);
absl::StatusOr<std::vector<Eigen::Vector3d>> ParseLandmarksJson(const nlohmann::json& doc);

// The same, from files; errors name the path.
absl::StatusOr<Camera> LoadCamera(const std::string& path);
absl::StatusOr<std::vector<Eigen::Vector3d>> LoadLandmarks(const std::string& path);

}  // namespace neuropose::objects
