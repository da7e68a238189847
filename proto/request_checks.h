// The checks a SolveRequest passes before any backend sees it: the daemon runs them on every
// request, and the client library runs them before sending, so that both refuse the same
// input in the same words.
#pragma once

#include "absl/status/statusor.h"
#include "geometry/types.h"
#include "neuropose/v1/pose_service.pb.h"

namespace neuropose {

struct InputLimits {
  int max_points = 4096;
  double default_threshold_px = 8.0;
};

// The problem a request describes. INVALID_ARGUMENT naming the field for anything malformed:
// no input, K not 3x3, odd or mismatched point arrays, too many points, non-finite values, an
// id over 256 bytes, and everything geometry::ValidateProblem checks.
absl::StatusOr<geometry::PnPProblem> ProblemFromRequest(const v1::SolveRequest& request,
                                                        const InputLimits& limits);

}  // namespace neuropose
