// The CLI's JSON Lines shapes, relied on by other tools:
//   in:  {"id": "...", "K": [[fx,0,cx],[0,fy,cy],[0,0,1]], "dist": [k1,k2,p1,p2,k3] (optional),
//         "points2d": [[u,v],...], "points3d": [[X,Y,Z],...], "threshold": px (optional),
//         "t_us": the frame's time in microseconds (optional; --track predicts for it)}
//   out: {"id", "ok": true, "backend", "R": 3x3, "t": [3], "quaternion": [w,x,y,z],
//         "inliers": [...], "hypotheses", "refined", "time_ms", "network": {...}}
//     or {"id", "ok": false, "error": "..."}
#pragma once

#include <cstdint>
#include <optional>
#include <string>

#include <nlohmann/json.hpp>

#include "absl/status/statusor.h"
#include "backends/backend.h"
#include "geometry/types.h"

namespace neuropose::cli {

// Parses one input line into a document; a line that is not JSON is discarded
// (is_discarded()), never an exception.
nlohmann::json ParseLine(const std::string& line);

// The problem a parsed line describes. INVALID_ARGUMENT with the offending field for malformed
// input. `default_threshold_px` applies when the line has no "threshold".
absl::StatusOr<geometry::PnPProblem> ParseProblem(const nlohmann::json& doc,
                                                  double default_threshold_px);

// The line's "t_us" (nullopt when absent). INVALID_ARGUMENT unless an integer of int64 range.
absl::StatusOr<std::optional<int64_t>> FrameTimeOf(const nlohmann::json& doc);

// The id of a parsed line if it has a string id, else null; never fails.
nlohmann::json IdOf(const nlohmann::json& doc);

nlohmann::json ResultToJson(const nlohmann::json& id, const backends::SolveResult& result);
nlohmann::json ErrorToJson(const nlohmann::json& id, const absl::Status& status);

}  // namespace neuropose::cli
