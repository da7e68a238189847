#include <climits>
#include <string>

#include "absl/strings/str_cat.h"
#include "client/call_state.h"
#include "neuropose/version.h"
#include "proto/request_checks.h"

namespace neuropose::client {
namespace {

// URIs (dns:///..., unix:...) are gRPC's to check; HOST:PORT must have a real port, which
// gRPC would otherwise take modulo 2^16 (99999 became 34463).
absl::Status CheckAddress(const std::string& address) {
  if (address.empty()) return absl::InvalidArgumentError("address: empty (HOST:PORT or a URI)");
  if (address.find(':') == std::string::npos || address.find("://") != std::string::npos ||
      address.rfind("unix:", 0) == 0 || address.rfind("dns:", 0) == 0 ||
      address.rfind("ipv4:", 0) == 0 || address.rfind("ipv6:", 0) == 0) {
    return absl::OkStatus();
  }
  const std::string port = address.substr(address.rfind(':') + 1);
  int value = 0;
  if (port.empty() || port.size() > 5 ||
      port.find_first_not_of("0123456789") != std::string::npos || (value = std::stoi(port)) < 1 ||
      value > 65535) {
    return absl::InvalidArgumentError(
        absl::StrCat("address ", address.substr(0, 256), ": the port must be 1..65535"));
  }
  return absl::OkStatus();
}

// gRPC's own retry policy for the idempotent unary calls: UNAVAILABLE, which a draining daemon
// or a balancer whose replica is gone answers, and CANCELLED, which gRPC 1.51 sends for a call
// that arrived as its server began to shut down (grpc/grpc#41785). A call this client cancels
// itself is never retried.
std::string RetryServiceConfig(int retries) {
  return absl::StrCat(
      R"({"methodConfig": [{"name": [{"service": "neuropose.v1.PoseService", "method": )",
      R"("SolvePnP"}, {"service": "neuropose.v1.PoseService", "method": "ListBackends"}, )",
      R"({"service": "neuropose.v1.PoseService", "method": "ListModels"}], )",
      R"("retryPolicy": {"maxAttempts": )", retries + 1,
      R"(, "initialBackoff": "0.05s", "maxBackoff": "1s", "backoffMultiplier": 2, )",
      R"("retryableStatusCodes": ["UNAVAILABLE", "CANCELLED"]}}]})");
}

// Answers up to the daemon's largest (an event stack's SPose figures stay far below).
constexpr int kMaxReceiveBytes = 64 << 20;

}  // namespace

std::string_view Version() { return NEUROPOSE_VERSION; }

absl::Status FromGrpc(const grpc::Status& status) {
  if (status.ok()) return absl::OkStatus();
  const auto code = static_cast<absl::StatusCode>(status.error_code());
  if (status.error_message().empty()) {
    return absl::Status(code, absl::StrCat(absl::StatusCodeToString(code), " (no message)"));
  }
  return absl::Status(code, status.error_message());
}

void Client::State::Prepare(grpc::ClientContext& context) const {
  context.set_deadline(std::chrono::system_clock::now() + options.deadline);
  if (!options.token.empty()) context.AddMetadata("authorization", "Bearer " + options.token);
  if (!options.client_name.empty()) context.AddMetadata("x-neuropose-client", options.client_name);
}

absl::StatusOr<std::unique_ptr<Client>> Client::Connect(const ConnectOptions& options) {
  if (absl::Status address = CheckAddress(options.address); !address.ok()) return address;
  if (options.retries < 0 || options.retries > 4) {
    return absl::InvalidArgumentError("retries: must be 0..4");
  }
  if (options.deadline.count() <= 0) return absl::InvalidArgumentError("deadline: must be > 0");
  if (options.tls_cert_chain_pem.empty() != options.tls_private_key_pem.empty()) {
    return absl::InvalidArgumentError("tls: a certificate chain and a private key go together");
  }
  if (options.tls_root_certs_pem.empty() &&
      (!options.tls_cert_chain_pem.empty() || !options.tls_server_name.empty())) {
    return absl::InvalidArgumentError("tls: client certificates and a server name need the CA");
  }
  grpc::ChannelArguments arguments;
  arguments.SetMaxReceiveMessageSize(kMaxReceiveBytes);
  if (options.retries > 0) arguments.SetServiceConfigJSON(RetryServiceConfig(options.retries));
  std::shared_ptr<grpc::ChannelCredentials> credentials = grpc::InsecureChannelCredentials();
  if (!options.tls_root_certs_pem.empty()) {
    grpc::SslCredentialsOptions tls;
    tls.pem_root_certs = options.tls_root_certs_pem;
    tls.pem_cert_chain = options.tls_cert_chain_pem;
    tls.pem_private_key = options.tls_private_key_pem;
    credentials = grpc::SslCredentials(tls);
    if (!options.tls_server_name.empty()) {
      arguments.SetSslTargetNameOverride(options.tls_server_name);
    }
  }
  auto state = std::make_unique<State>();
  state->options = options;
  state->channel = grpc::CreateCustomChannel(options.address, credentials, arguments);
  state->poses = v1::PoseService::NewStub(state->channel);
  state->health = grpc::health::v1::Health::NewStub(state->channel);
  return std::unique_ptr<Client>(new Client(std::move(state)));
}

Client::Client(std::unique_ptr<State> state) : state_(std::move(state)) {}
Client::~Client() = default;

absl::StatusOr<Result> Client::Solve(const Problem& problem, const SolveOptions& options) {
  return Solve(ToRequest(problem, options));
}

absl::StatusOr<Result> Client::Solve(const v1::SolveRequest& request) {
  // The daemon's checks, with its wording; the daemon still applies its own point limit.
  const absl::StatusOr<geometry::PnPProblem> checked =
      ProblemFromRequest(request, InputLimits{.max_points = INT_MAX});
  if (!checked.ok()) return checked.status();
  grpc::ClientContext context;
  state_->Prepare(context);
  v1::PoseResult answer;
  const grpc::Status status = state_->poses->SolvePnP(&context, request, &answer);
  if (!status.ok()) return FromGrpc(status);
  Result result = FromProto(std::move(answer));
  if (!result.status.ok()) return result.status;
  return result;
}

absl::StatusOr<v1::ListBackendsResponse> Client::ListBackends() {
  grpc::ClientContext context;
  state_->Prepare(context);
  v1::ListBackendsResponse response;
  const grpc::Status status = state_->poses->ListBackends(&context, {}, &response);
  if (!status.ok()) return FromGrpc(status);
  return response;
}

absl::StatusOr<v1::ListModelsResponse> Client::ListModels() {
  grpc::ClientContext context;
  state_->Prepare(context);
  v1::ListModelsResponse response;
  const grpc::Status status = state_->poses->ListModels(&context, {}, &response);
  if (!status.ok()) return FromGrpc(status);
  return response;
}

absl::StatusOr<ServingStatus> Client::Health(const std::string& service) {
  grpc::ClientContext context;
  state_->Prepare(context);
  grpc::health::v1::HealthCheckRequest request;
  request.set_service(service);
  grpc::health::v1::HealthCheckResponse response;
  const grpc::Status status = state_->health->Check(&context, request, &response);
  if (!status.ok()) return FromGrpc(status);
  switch (response.status()) {
    case grpc::health::v1::HealthCheckResponse::SERVING:
      return ServingStatus::kServing;
    case grpc::health::v1::HealthCheckResponse::NOT_SERVING:
      return ServingStatus::kNotServing;
    default:
      return ServingStatus::kUnknown;
  }
}

std::string_view ServingStatusName(ServingStatus status) {
  switch (status) {
    case ServingStatus::kServing:
      return "SERVING";
    case ServingStatus::kNotServing:
      return "NOT_SERVING";
    case ServingStatus::kUnknown:
      break;
  }
  return "UNKNOWN";
}

absl::StatusOr<std::unique_ptr<PoseStream>> Client::OpenStream(const StreamOptions& options) {
  if (options.stride == 0) return absl::InvalidArgumentError("stride: must be >= 1");
  auto state = std::make_unique<PoseStream::State>();
  state->options = options;
  state_->Prepare(state->context);
  state->call = state_->poses->StreamPoses(&state->context);
  return std::unique_ptr<PoseStream>(new PoseStream(std::move(state)));
}

}  // namespace neuropose::client
