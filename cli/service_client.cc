#include "cli/service_client.h"

#include <cstdlib>

#include "absl/flags/declare.h"
#include "absl/flags/flag.h"
#include "absl/strings/match.h"
#include "absl/strings/str_cat.h"
#include "base/status_macros.h"
#include "io/text_file.h"

ABSL_FLAG(std::string, server, "",
          "neuroposed address HOST:PORT (solve, stream, health, backends)");
ABSL_FLAG(std::string, token, "", "Bearer token for neuroposed (default: $NEUROPOSE_TOKEN)");
ABSL_FLAG(std::string, client, "", "Client name sent to a daemon without tokens (fair share)");
ABSL_FLAG(std::string, tls_ca, "", "PEM CA that signed the daemon's certificate: turns TLS on");
ABSL_FLAG(std::string, tls_cert, "", "PEM client certificate, for mutual TLS");
ABSL_FLAG(std::string, tls_key, "", "PEM client key, for mutual TLS");
ABSL_FLAG(std::string, tls_server_name, "", "Name to verify the daemon's certificate against");
ABSL_FLAG(int, priority, 0, "Queue priority: 1 is the most urgent; 0 = the daemon's default");
ABSL_FLAG(bool, fallback, false, "Let the daemon run on cpu when the backend is busy or absent");
ABSL_FLAG(int, deadline_ms, 60000, "Deadline of each call to the daemon");
ABSL_FLAG(
    int, retries, 2,
    "Retries of a unary call that fails UNAVAILABLE or CANCELLED (a replica drained or died), with "
    "backoff, within its deadline; 0..4. Streams are not retried: their errors say which "
    "frames went unanswered");
ABSL_DECLARE_FLAG(bool, track);
ABSL_DECLARE_FLAG(std::string, backend);
ABSL_DECLARE_FLAG(uint64_t, seed);
ABSL_DECLARE_FLAG(std::string, network);

namespace neuropose::cli {
namespace {

nlohmann::json Matrix(const google::protobuf::RepeatedField<double>& values, int rows, int cols) {
  nlohmann::json out = nlohmann::json::array();
  for (int r = 0; r < rows; ++r) {
    nlohmann::json row = nlohmann::json::array();
    for (int c = 0; c < cols && r * cols + c < values.size(); ++c) {
      row.push_back(values.Get(r * cols + c));
    }
    out.push_back(row);
  }
  return out;
}

}  // namespace

absl::StatusOr<std::unique_ptr<client::Client>> ConnectFromFlags() {
  client::ConnectOptions options;
  options.address = absl::GetFlag(FLAGS_server);
  if (options.address.empty()) return absl::InvalidArgumentError("--server HOST:PORT is required");
  options.retries = absl::GetFlag(FLAGS_retries);
  if (options.retries < 0 || options.retries > 4) {
    return absl::InvalidArgumentError("--retries must be 0..4");
  }
  options.deadline = std::chrono::milliseconds(absl::GetFlag(FLAGS_deadline_ms));
  options.token = absl::GetFlag(FLAGS_token);
  if (options.token.empty()) {
    if (const char* env = std::getenv("NEUROPOSE_TOKEN")) options.token = env;
  }
  options.client_name = absl::GetFlag(FLAGS_client);
  const std::string ca = absl::GetFlag(FLAGS_tls_ca);
  const std::string cert = absl::GetFlag(FLAGS_tls_cert);
  const std::string key = absl::GetFlag(FLAGS_tls_key);
  if (ca.empty() && !cert.empty()) return absl::InvalidArgumentError("--tls_cert needs --tls_ca");
  if (cert.empty() != key.empty()) {
    return absl::InvalidArgumentError("--tls_cert and --tls_key go together");
  }
  if (!ca.empty()) {
    ASSIGN_OR_RETURN(options.tls_root_certs_pem, io::ReadTextFile(ca));
    options.tls_server_name = absl::GetFlag(FLAGS_tls_server_name);
  }
  if (!cert.empty()) {
    ASSIGN_OR_RETURN(options.tls_cert_chain_pem, io::ReadTextFile(cert));
    ASSIGN_OR_RETURN(options.tls_private_key_pem, io::ReadTextFile(key));
  }
  absl::StatusOr<std::unique_ptr<client::Client>> connected = client::Client::Connect(options);
  if (!connected.ok() && absl::StartsWith(connected.status().message(), "address ")) {
    // The library names its option; the CLI's users know the flag.
    return absl::InvalidArgumentError(
        absl::StrCat("--server ", connected.status().message().substr(8)));
  }
  return connected;
}

client::SolveOptions SolveOptionsFromFlags() {
  return {.backend = absl::GetFlag(FLAGS_backend),
          // Empty leaves the choice to the daemon's pool (v2 on cpu).
          .network = absl::GetFlag(FLAGS_network),
          .priority = static_cast<uint32_t>(std::max(0, absl::GetFlag(FLAGS_priority))),
          .fallback_to_cpu = absl::GetFlag(FLAGS_fallback),
          .seed = absl::GetFlag(FLAGS_seed),
          .track = absl::GetFlag(FLAGS_track)};
}

client::Problem ToClientProblem(const geometry::PnPProblem& problem) {
  return {.id = problem.id,
          .K = problem.camera.K,
          .distortion = problem.camera.distortion,
          .points3d = problem.points3d,
          .points2d = problem.points2d,
          .threshold_px = problem.threshold_px,
          .weights = problem.weights};
}

// Event input's fields, as `neuropose pose` names them.
void AddStackFields(const v1::PoseResult& result, nlohmann::json& out) {
  if (!result.has_stack()) return;
  const v1::StackInfo& s = result.stack();
  out["model"] = s.model();
  out["stack"] = s.index();
  out["start_t_us"] = s.start_t_us();
  out["t_us"] = s.end_t_us();
  out["events"] = s.events();
  if (!result.has_spose()) return;
  const v1::SPoseFigures& f = result.spose();
  nlohmann::json points = nlohmann::json::array();
  for (int i = 0; i + 1 < f.points2d_size(); i += 2) {
    points.push_back({f.points2d(i), f.points2d(i + 1)});
  }
  out["points2d"] = points;
  out["confidence"] = std::vector<double>(f.confidence().begin(), f.confidence().end());
  out["used"] = std::vector<uint32_t>(f.used().begin(), f.used().end());
  nlohmann::json spose = {{"time_ms", f.compute_ms()},
                          {"synaptic_ops", f.synaptic_ops()},
                          {"spikes", f.spikes()},
                          {"neuron_updates", f.neuron_updates()},
                          {"energy",
                           {{"joules", f.energy().joules()},
                            {"source", f.energy().source()},
                            {"detail", f.energy().detail()}}}};
  if (f.has_chip()) {
    const v1::ChipFigures& c = f.chip();
    spose["chip"] = {{"profile", c.profile()},
                     {"source", "modeled"},
                     {"cores", c.cores()},
                     {"chips", f.chips()},
                     {"time_steps", c.time_steps()},
                     {"chip_time_s", c.chip_time_s()},
                     {"dynamic_energy_j", c.dynamic_energy_j()},
                     {"static_energy_j", c.static_energy_j()},
                     {"saturations", c.saturations()},
                     {"wraps", c.wraps()}};
  }
  out["spose"] = spose;
}

nlohmann::json ResultLine(const v1::PoseResult& result) {
  nlohmann::json id = result.id().empty() ? nlohmann::json(nullptr) : nlohmann::json(result.id());
  if (result.status().code() != 0) {
    nlohmann::json failed = {{"id", id},
                             {"sequence", result.sequence()},
                             {"ok", false},
                             {"code", result.status().code()},
                             {"error", result.status().message()}};
    AddStackFields(result, failed);
    if (result.track() != v1::TRACK_STATE_UNSPECIFIED) {
      failed["track"] = v1::TrackState_Name(result.track());
      failed["hypotheses"] = result.figures().hypotheses();
      failed["confidence"] = 0.0;  // no pose, nothing to trust
    }
    return failed;
  }
  const v1::Pose& pose = result.pose();
  nlohmann::json out = {
      {"id", id},
      {"sequence", result.sequence()},
      {"ok", true},
      {"backend", result.backend()},
      {"R", Matrix(pose.rotation(), 3, 3)},
      {"t",
       nlohmann::json(std::vector<double>(pose.translation().begin(), pose.translation().end()))},
      {"quaternion",
       {pose.quaternion().w(), pose.quaternion().x(), pose.quaternion().y(),
        pose.quaternion().z()}},
      {"inliers", std::vector<uint32_t>(result.inliers().begin(), result.inliers().end())},
      {"hypotheses", result.figures().hypotheses()},
      {"refined", result.figures().refined()},
      {"time_ms", result.timing().compute_ms()},
      {"queue_ms", result.timing().queue_ms()},
      {"total_ms", result.timing().total_ms()},
      {"energy",
       {{"joules", result.energy().joules()},
        {"source", result.energy().source()},
        {"detail", result.energy().detail()}}}};
  if (result.fallback()) {
    out["fallback"] = {{"requested_backend", result.requested_backend()},
                       {"reason", result.fallback_reason()}};
  }
  if (result.has_uncertainty() && result.uncertainty().covariance_size() == 36) {
    out["covariance"] = Matrix(result.uncertainty().covariance(), 6, 6);
    // A stack's line already has SPose's "confidence" per landmark.
    out[result.has_stack() ? "pose_confidence" : "confidence"] = result.uncertainty().confidence();
    out["sigma_px"] = result.uncertainty().sigma_px();
  }
  if (result.track() != v1::TRACK_STATE_UNSPECIFIED) {
    out["track"] = v1::TrackState_Name(result.track());
  }
  if (result.figures().has_network()) {
    const v1::NetworkFigures& n = result.figures().network();
    out["network"] = {{"neurons", n.neurons()},
                      {"inverse_iterations", n.inverse_iterations()},
                      {"gradient_steps", n.gradient_steps()},
                      {"local_optimization_rounds", n.local_optimization_rounds()},
                      {"time_steps", n.time_steps()},
                      {"neuron_updates_active", n.neuron_updates_active()},
                      {"neuron_updates_inactive", n.neuron_updates_inactive()},
                      {"synaptic_ops", n.synaptic_ops()},
                      {"spikes", n.spikes()}};
  }
  if (result.figures().has_chip()) {
    const v1::ChipFigures& c = result.figures().chip();
    out["chip"] = {{"profile", c.profile()},
                   {"source", "modeled"},
                   {"cores", c.cores()},
                   {"problems_per_chip", c.problems_per_chip()},
                   {"lanes", c.lanes()},
                   {"time_steps", c.time_steps()},
                   {"chip_time_s", c.chip_time_s()},
                   {"dynamic_energy_j", c.dynamic_energy_j()},
                   {"static_energy_j", c.static_energy_j()},
                   {"dynamic_power_w", c.dynamic_power_w()},
                   {"saturations", c.saturations()},
                   {"wraps", c.wraps()},
                   {"weight_clips", c.weight_clips()},
                   {"jobs_on_chip", c.jobs_on_chip()}};
  }
  AddStackFields(result, out);
  return out;
}

}  // namespace neuropose::cli
