// The CLI's side of neuroposed: a client (client/) from the --server/--tls*/--token flags, and
// the conversions between the CLI's JSON Lines and the library's types.
#pragma once

#include <memory>
#include <string>

#include <nlohmann/json.hpp>

#include "absl/status/statusor.h"
#include "geometry/types.h"
#include "neuropose/client.h"
#include "neuropose/v1/pose_service.pb.h"

namespace neuropose::cli {

// A client of --server, with TLS when --tls_ca is set (mutual TLS with --tls_cert/--tls_key),
// the --token (or $NEUROPOSE_TOKEN), --client, --retries and --deadline_ms flags.
// INVALID_ARGUMENT when --server is empty or malformed or the TLS files cannot be read.
absl::StatusOr<std::unique_ptr<client::Client>> ConnectFromFlags();

// The --backend/--network/--priority/--fallback/--seed/--track flags.
client::SolveOptions SolveOptionsFromFlags();

// A problem parsed by the CLI (problem_json.h), as the client library sends it.
client::Problem ToClientProblem(const geometry::PnPProblem& problem);

// A result line with the offline solve's keys, plus "queue_ms", "total_ms", "energy" and
// "fallback"; {"id", "ok": false, "error", "code"} for a failed frame. Results of event
// stacks add "model", "stack", "start_t_us", "t_us", "events" and, once SPose ran, "points2d",
// "confidence", "used" and "spose".
nlohmann::json ResultLine(const v1::PoseResult& result);

}  // namespace neuropose::cli
