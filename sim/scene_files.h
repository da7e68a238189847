// The simulator's own file shapes (docs/simulate.md, "File shapes"; cameras and landmarks are
// objects/object_files.h):
//   trajectory  JSON Lines, one keyframe a line: {"t_us": int, "R": 3x3, "t": [3]}, object to
//               camera, times strictly increasing
//   truth       JSON Lines, one line per stack end time (TruthToJson)
#pragma once

#include <string>

#include <nlohmann/json.hpp>

#include "absl/status/statusor.h"
#include "absl/strings/string_view.h"
#include "sim/pose_trajectory.h"

namespace neuropose::sim {

// Blank lines are skipped; errors name the line.
absl::StatusOr<PoseTrajectory> ParseTrajectoryJsonl(absl::string_view text);
nlohmann::json KeyframeToJson(const PoseKeyframe& keyframe);

// The same, from a file; errors name the path.
absl::StatusOr<PoseTrajectory> LoadTrajectory(const std::string& path);

}  // namespace neuropose::sim
