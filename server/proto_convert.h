// Between the wire messages of neuropose.v1 and the library's types, with every field checked.
#pragma once

#include <string>

#include "absl/status/statusor.h"
#include "absl/strings/string_view.h"
#include "cost/figures.h"
#include "geometry/types.h"
#include "neuropose/v1/pose_service.pb.h"
#include "server/solve_jobs.h"

namespace neuropose::server {

struct InputLimits {
  int max_points = 4096;
  double default_threshold_px = 8.0;
};

// The problem a request describes. INVALID_ARGUMENT naming the field for anything malformed:
// no input, K not 3x3, odd or mismatched point arrays, too many points, non-finite values, an
// id over 256 bytes, and everything geometry::ValidateProblem checks.
absl::StatusOr<geometry::PnPProblem> ProblemFromRequest(const v1::SolveRequest& request,
                                                        const InputLimits& limits);

// Fills the pose, inliers, backend and figures of `out` from a finished job (status OK).
void FillResult(const JobOutcome& outcome, double total_ms, v1::PoseResult& out);

// The one conversion of each cost type to the wire (chips' `chips` travels beside, in
// SPoseFigures, and the report-only breakdown stays behind).
void EnergyToProto(const cost::Energy& energy, v1::Energy& out);
void ChipFiguresToProto(const cost::ChipFigures& chip, v1::ChipFigures& out);

// The status, its message made valid UTF-8 (ValidUtf8): a message can quote what a client sent
// (a RAW header line), and a proto3 string that is not UTF-8 makes the whole PoseResult
// unparseable for every client.
void SetStatus(const absl::Status& status, v1::PoseResult& out);

// `text` with every byte that is not part of a well-formed UTF-8 sequence replaced by '?'.
std::string ValidUtf8(absl::string_view text);

}  // namespace neuropose::server
