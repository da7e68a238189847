#include "sim/scene_files.h"

#include <algorithm>
#include <cmath>

#include "absl/strings/str_cat.h"
#include "absl/strings/str_split.h"
#include "absl/strings/strip.h"
#include "base/status_macros.h"
#include "io/json_numbers.h"
#include "io/text_file.h"

namespace neuropose::sim {
absl::StatusOr<PoseTrajectory> ParseTrajectoryJsonl(absl::string_view text) {
  std::vector<PoseKeyframe> keyframes;
  int line_number = 0;
  for (absl::string_view line : absl::StrSplit(text, '\n')) {
    ++line_number;
    line = absl::StripAsciiWhitespace(line);
    if (line.empty()) continue;
    const auto error = [&](absl::string_view why) {
      return absl::InvalidArgumentError(absl::StrCat("trajectory line ", line_number, ": ", why));
    };
    const nlohmann::json doc = nlohmann::json::parse(line, nullptr, /*allow_exceptions=*/false);
    if (doc.is_discarded() || !doc.is_object()) return error("not a JSON object");
    if (!doc.contains("t_us") || !doc["t_us"].is_number_integer()) {
      return error("\"t_us\" must be an integer (microseconds)");
    }
    PoseKeyframe keyframe;
    keyframe.t_us = doc["t_us"].get<int64_t>();
    absl::StatusOr<Eigen::Matrix3d> R = io::ReadMatrix3(doc, "R");
    if (!R.ok()) return error(R.status().message());
    keyframe.pose.R = *R;
    if (!doc.contains("t")) return error("no \"t\"");
    absl::StatusOr<Eigen::MatrixXd> t =
        io::ReadNumberRows(nlohmann::json::array({doc["t"]}), "t", 1, 3);
    if (!t.ok()) return error("\"t\" must be an array of 3 numbers");
    keyframe.pose.t = t->row(0).transpose();
    keyframes.push_back(keyframe);
  }
  return PoseTrajectory::Create(std::move(keyframes));
}

nlohmann::json KeyframeToJson(const PoseKeyframe& keyframe) {
  return {{"t_us", keyframe.t_us},
          {"R", io::NumberRows(keyframe.pose.R)},
          {"t", {keyframe.pose.t.x(), keyframe.pose.t.y(), keyframe.pose.t.z()}}};
}

absl::StatusOr<PoseTrajectory> LoadTrajectory(const std::string& path) {
  ASSIGN_OR_RETURN(std::string text, io::ReadTextFile(path));
  absl::StatusOr<PoseTrajectory> trajectory = ParseTrajectoryJsonl(text);
  if (trajectory.ok()) return trajectory;
  return absl::Status(trajectory.status().code(),
                      absl::StrCat(path, ": ", trajectory.status().message()));
}

}  // namespace neuropose::sim
