// Between the wire messages of neuropose.v1 and the library's types, with every field checked.
#pragma once

#include "absl/status/statusor.h"
#include "geometry/types.h"
#include "neuropose/v1/pose_service.pb.h"
#include "scheduler/access_queue.h"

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
void FillResult(const scheduler::JobOutcome& outcome, double total_ms, v1::PoseResult& out);

void SetStatus(const absl::Status& status, v1::PoseResult& out);

}  // namespace neuropose::server
