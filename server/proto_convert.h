// Between the wire messages of neuropose.v1 and the library's types, with every field checked.
#pragma once

#include <string>

#include "absl/status/statusor.h"
#include "absl/strings/string_view.h"
#include "cost/figures.h"
#include "neuropose/v1/pose_service.pb.h"
#include "proto/request_checks.h"
#include "server/solve_jobs.h"

namespace neuropose::server {

// Fills the pose, inliers, backend and figures of `out` from a finished job (status OK).
void FillResult(const JobOutcome& outcome, double total_ms, v1::PoseResult& out);
v1::TrackState TrackStateToProto(tracking::TrackState state);

// The pose's covariance (row-major) and confidence.
void UncertaintyToProto(const geometry::PoseUncertainty& uncertainty, v1::PoseUncertainty& out);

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
