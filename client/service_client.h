// The CLI's side of neuroposed: a channel from the --server/--tls*/--token flags, and the
// conversions between the CLI's JSON Lines and the wire messages.
#pragma once

#include <memory>
#include <string>

#include <grpcpp/grpcpp.h>
#include <nlohmann/json.hpp>

#include "absl/status/statusor.h"
#include "geometry/types.h"
#include "neuropose/v1/pose_service.pb.h"

namespace neuropose::client {

// A channel to --server, with TLS when --tls_ca is set (mutual TLS with --tls_cert/--tls_key).
// INVALID_ARGUMENT when --server is empty or the TLS files cannot be read.
absl::StatusOr<std::shared_ptr<grpc::Channel>> ChannelFromFlags();
// OK for a gRPC target URI or a HOST:PORT whose port is 1..65535; else INVALID_ARGUMENT.
absl::Status CheckServerAddress(const std::string& server);

// Sets the call's deadline (--deadline_ms), bearer token (--token or $NEUROPOSE_TOKEN) and
// client name (--client).
void PrepareContext(grpc::ClientContext& context);

// The --backend/--priority/--fallback/--seed flags as request options.
v1::SolveOptions OptionsFromFlags();

// A request from a problem and the --backend/--priority/--fallback/--seed flags.
v1::SolveRequest RequestFromProblem(const geometry::PnPProblem& problem);

// A result line with the offline solve's keys, plus "queue_ms", "total_ms", "energy" and
// "fallback"; {"id", "ok": false, "error", "code"} for a failed frame. Results of event
// stacks add "model", "stack", "start_t_us", "t_us", "events" and, once SPose ran, "points2d",
// "confidence", "used" and "spose".
nlohmann::json ResultLine(const v1::PoseResult& result);

}  // namespace neuropose::client
