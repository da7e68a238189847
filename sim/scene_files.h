// The simulator's file shapes (docs/simulate.md, "File shapes"), relied on by the SPose step:
//   camera      {"width": W, "height": H, "K": 3x3, "dist": [k1, k2, p1, p2[, k3...]] (optional)}
//   landmarks   {"points3d": [[X, Y, Z], ...]}, or a FRESH file ("landmarks_3d")
//   trajectory  JSON Lines, one keyframe a line: {"t_us": int, "R": 3x3, "t": [3]}, object to
//               camera, times strictly increasing
//   truth       JSON Lines, one line per stack end time (TruthToJson)
#pragma once

#include <string>
#include <vector>

#include <Eigen/Core>
#include <nlohmann/json.hpp>

#include "absl/status/statusor.h"
#include "absl/strings/string_view.h"
#include "sim/pose_trajectory.h"
#include "sim/scene.h"

namespace neuropose::sim {

// INVALID_ARGUMENT naming the field for every shape error.
absl::StatusOr<SimCamera> ParseCameraJson(const nlohmann::json& doc);
absl::StatusOr<std::vector<Eigen::Vector3d>> ParseLandmarksJson(const nlohmann::json& doc);
// Blank lines are skipped; errors name the line.
absl::StatusOr<PoseTrajectory> ParseTrajectoryJsonl(absl::string_view text);
nlohmann::json KeyframeToJson(const PoseKeyframe& keyframe);

// The same, from files; errors name the path.
absl::StatusOr<SimCamera> LoadCamera(const std::string& path);
absl::StatusOr<std::vector<Eigen::Vector3d>> LoadLandmarks(const std::string& path);
absl::StatusOr<PoseTrajectory> LoadTrajectory(const std::string& path);

}  // namespace neuropose::sim
