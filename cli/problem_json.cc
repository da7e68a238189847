#include "cli/problem_json.h"

#include <limits>

#include "absl/strings/str_cat.h"
#include "base/status_macros.h"
#include "io/json_numbers.h"

namespace neuropose::cli {
namespace {

using nlohmann::json;

absl::Status Invalid(const std::string& message) { return absl::InvalidArgumentError(message); }

}  // namespace

json ParseLine(const std::string& line) {
  return json::parse(line, nullptr, /*allow_exceptions=*/false);
}

absl::StatusOr<geometry::PnPProblem> ParseProblem(const json& doc, double default_threshold_px) {
  // Non-finite numbers cannot be written in JSON; NaN/Inf arrive as nulls or strings and are
  // rejected as non-numbers.
  if (doc.is_discarded()) return Invalid("line is not valid JSON");
  if (!doc.is_object()) return Invalid("line must be a JSON object");
  geometry::PnPProblem problem;
  if (auto it = doc.find("id"); it != doc.end()) {
    if (!it->is_string()) return Invalid("\"id\" must be a string");
    problem.id = it->get<std::string>();
  }
  auto K = doc.find("K");
  if (K == doc.end()) return Invalid("missing \"K\"");
  ASSIGN_OR_RETURN(Eigen::MatrixXd K_rows, io::ReadNumberRows(*K, "K", 3, 3));
  problem.camera.K = K_rows;
  if (auto dist = doc.find("dist"); dist != doc.end()) {
    if (!dist->is_array()) return Invalid("\"dist\" must be an array of numbers");
    for (const json& d : *dist) {
      if (!d.is_number()) return Invalid("\"dist\" must be an array of numbers");
      problem.camera.distortion.push_back(d.get<double>());
    }
  }
  auto points2d = doc.find("points2d");
  auto points3d = doc.find("points3d");
  if (points2d == doc.end()) return Invalid("missing \"points2d\"");
  if (points3d == doc.end()) return Invalid("missing \"points3d\"");
  ASSIGN_OR_RETURN(Eigen::MatrixXd image, io::ReadNumberRows(*points2d, "points2d", -1, 2));
  ASSIGN_OR_RETURN(Eigen::MatrixXd object, io::ReadNumberRows(*points3d, "points3d", -1, 3));
  for (Eigen::Index i = 0; i < image.rows(); ++i) {
    problem.points2d.emplace_back(image.row(i).transpose());
  }
  for (Eigen::Index i = 0; i < object.rows(); ++i) {
    problem.points3d.emplace_back(object.row(i).transpose());
  }
  if (auto weights = doc.find("weights"); weights != doc.end()) {
    if (!weights->is_array()) return Invalid("\"weights\" must be an array of numbers");
    for (const json& w : *weights) {
      if (!w.is_number()) return Invalid("\"weights\" must be an array of numbers");
      problem.weights.push_back(w.get<double>());
    }
  }
  problem.threshold_px = default_threshold_px;
  if (auto threshold = doc.find("threshold"); threshold != doc.end()) {
    if (!threshold->is_number() || !(threshold->get<double>() > 0)) {
      // Also for --server, whose wire format reads 0 as "the daemon's default".
      return Invalid("\"threshold\" must be a positive number of pixels");
    }
    problem.threshold_px = threshold->get<double>();
  }
  return problem;
}

absl::StatusOr<std::optional<int64_t>> FrameTimeOf(const json& doc) {
  if (!doc.is_object()) return std::nullopt;
  auto it = doc.find("t_us");
  if (it == doc.end()) return std::nullopt;
  if (it->is_number_integer() && !it->is_number_unsigned()) return it->get<int64_t>();
  if (it->is_number_unsigned() &&
      it->get<uint64_t>() <= static_cast<uint64_t>(std::numeric_limits<int64_t>::max())) {
    return static_cast<int64_t>(it->get<uint64_t>());
  }
  return Invalid("\"t_us\" must be an integer number of microseconds (int64)");
}

json IdOf(const json& doc) {
  if (doc.is_object()) {
    if (auto it = doc.find("id"); it != doc.end() && it->is_string()) return *it;
  }
  return nullptr;
}

json ResultToJson(const json& id, const backends::SolveResult& result) {
  const Eigen::Quaterniond q(result.pose.R);
  json out = {{"id", id},
              {"ok", true},
              {"backend", result.backend},
              {"R", io::NumberRows(result.pose.R)},
              {"t", {result.pose.t.x(), result.pose.t.y(), result.pose.t.z()}},
              {"quaternion", {q.w(), q.x(), q.y(), q.z()}},
              {"inliers", result.inliers},
              {"hypotheses", result.hypotheses},
              {"refined", result.refined},
              {"time_ms", result.compute_ms}};
  if (result.network) {
    const auto& n = *result.network;
    out["network"] = {{"neurons", n.neurons},
                      {"inverse_iterations", n.inverse_iterations},
                      {"gradient_steps", n.gradient_steps},
                      {"local_optimization_rounds", n.local_optimization_rounds},
                      {"time_steps", n.work.time_steps},
                      {"neuron_updates_active", n.work.neuron_updates_active},
                      {"neuron_updates_inactive", n.work.neuron_updates_inactive},
                      {"synaptic_ops", n.work.synaptic_ops},
                      {"spikes", n.work.spikes}};
  }
  if (result.chip) {
    const auto& c = *result.chip;
    out["chip"] = {{"profile", c.profile},
                   {"source", c.source},
                   {"cores", c.cores},
                   {"problems_per_chip", c.problems_per_chip},
                   {"lanes", c.lanes},
                   {"time_steps", c.time_steps},
                   {"chip_time_s", c.chip_time_s},
                   {"dynamic_energy_j", c.dynamic_energy_j},
                   {"static_energy_j", c.static_energy_j},
                   {"dynamic_power_w", c.dynamic_power_w},
                   {"saturations", c.saturations},
                   {"wraps", c.wraps},
                   {"weight_clips", c.weight_clips}};
  }
  if (result.uncertainty) {
    out["covariance"] = io::NumberRows(result.uncertainty->covariance);
    out["confidence"] = result.uncertainty->confidence;
    out["sigma_px"] = result.uncertainty->sigma_px;
  }
  return out;
}

json ErrorToJson(const json& id, const absl::Status& status) {
  return {{"id", id}, {"ok", false}, {"error", std::string(status.message())}};
}

}  // namespace neuropose::cli
