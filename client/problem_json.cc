#include "client/problem_json.h"

#include "absl/strings/str_cat.h"

namespace neuropose::client {
namespace {

using nlohmann::json;

absl::Status Invalid(const std::string& message) { return absl::InvalidArgumentError(message); }

// Reads a list of fixed-length numeric rows.
template <int Dim>
absl::Status ReadRows(const json& value, const std::string& field,
                      std::vector<Eigen::Matrix<double, Dim, 1>>& out) {
  if (!value.is_array()) return Invalid(absl::StrCat("\"", field, "\" must be an array"));
  for (size_t i = 0; i < value.size(); ++i) {
    const json& row = value[i];
    if (!row.is_array() || row.size() != Dim) {
      return Invalid(
          absl::StrCat("\"", field, "\"[", i, "] must be an array of ", Dim, " numbers"));
    }
    Eigen::Matrix<double, Dim, 1> v;
    for (int d = 0; d < Dim; ++d) {
      if (!row[static_cast<size_t>(d)].is_number()) {
        return Invalid(absl::StrCat("\"", field, "\"[", i, "] must hold numbers"));
      }
      v(d) = row[static_cast<size_t>(d)].get<double>();
    }
    out.push_back(v);
  }
  return absl::OkStatus();
}

json MatrixToJson(const Eigen::Matrix3d& M) {
  json rows = json::array();
  for (int r = 0; r < 3; ++r) rows.push_back({M(r, 0), M(r, 1), M(r, 2)});
  return rows;
}

}  // namespace

absl::StatusOr<geometry::PnPProblem> ParseProblem(const std::string& line,
                                                  double default_threshold_px) {
  // Non-finite numbers cannot be written in JSON; NaN/Inf arrive as nulls or strings and are
  // rejected as non-numbers.
  const json doc = json::parse(line, nullptr, /*allow_exceptions=*/false);
  if (doc.is_discarded()) return Invalid("line is not valid JSON");
  if (!doc.is_object()) return Invalid("line must be a JSON object");
  geometry::PnPProblem problem;
  if (auto it = doc.find("id"); it != doc.end()) {
    if (!it->is_string()) return Invalid("\"id\" must be a string");
    problem.id = it->get<std::string>();
  }
  auto K = doc.find("K");
  if (K == doc.end()) return Invalid("missing \"K\"");
  std::vector<Eigen::Vector3d> K_rows;
  if (absl::Status s = ReadRows<3>(*K, "K", K_rows); !s.ok()) return s;
  if (K_rows.size() != 3) return Invalid("\"K\" must be 3x3");
  for (int r = 0; r < 3; ++r) problem.camera.K.row(r) = K_rows[static_cast<size_t>(r)].transpose();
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
  if (absl::Status s = ReadRows<2>(*points2d, "points2d", problem.points2d); !s.ok()) return s;
  if (absl::Status s = ReadRows<3>(*points3d, "points3d", problem.points3d); !s.ok()) return s;
  problem.threshold_px = default_threshold_px;
  if (auto threshold = doc.find("threshold"); threshold != doc.end()) {
    if (!threshold->is_number()) return Invalid("\"threshold\" must be a number of pixels");
    problem.threshold_px = threshold->get<double>();
  }
  return problem;
}

json ExtractId(const std::string& line) {
  const json doc = json::parse(line, nullptr, /*allow_exceptions=*/false);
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
              {"R", MatrixToJson(result.pose.R)},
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
  return out;
}

json ErrorToJson(const json& id, const absl::Status& status) {
  return {{"id", id}, {"ok", false}, {"error", std::string(status.message())}};
}

}  // namespace neuropose::client
