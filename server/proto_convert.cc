#include "server/proto_convert.h"

#include <cmath>
#include <cstdint>

#include "absl/strings/str_cat.h"
#include "base/status_macros.h"
#include "geometry/problem_validation.h"

namespace neuropose::server {
namespace {

absl::Status Invalid(const std::string& message) { return absl::InvalidArgumentError(message); }

template <typename Repeated>
bool AllFinite(const Repeated& values) {
  for (double v : values) {
    if (!std::isfinite(v)) return false;
  }
  return true;
}

}  // namespace

absl::StatusOr<geometry::PnPProblem> ProblemFromRequest(const v1::SolveRequest& request,
                                                        const InputLimits& limits) {
  if (request.id().size() > 256) return Invalid("id: longer than 256 bytes");
  if (request.input_case() != v1::SolveRequest::kCorrespondences) {
    return Invalid("no input: set correspondences");
  }
  const v1::Correspondences& in = request.correspondences();
  const v1::Camera& camera = in.camera();
  if (camera.k_size() != 9) {
    return Invalid(absl::StrCat("camera.k: needs 9 values (3x3 row-major), got ", camera.k_size()));
  }
  if (!AllFinite(camera.k())) return Invalid("camera.k: values must be finite");
  if (camera.distortion_size() > 14) return Invalid("camera.distortion: more than 14 values");
  if (!AllFinite(camera.distortion())) return Invalid("camera.distortion: values must be finite");
  if (in.points2d_size() % 2 != 0) return Invalid("points2d: needs (u, v) pairs");
  if (in.points3d_size() % 3 != 0) return Invalid("points3d: needs (X, Y, Z) triples");
  const int n = in.points2d_size() / 2;
  if (n != in.points3d_size() / 3) {
    return Invalid(absl::StrCat("points2d has ", n, " points, points3d ", in.points3d_size() / 3));
  }
  if (n > limits.max_points) {
    return Invalid(
        absl::StrCat(n, " correspondences: more than this daemon's limit of ", limits.max_points));
  }
  if (!AllFinite(in.points2d()) || !AllFinite(in.points3d())) {
    return Invalid("points: coordinates must be finite");
  }
  if (!std::isfinite(in.threshold_px()) || in.threshold_px() < 0) {
    return Invalid("threshold_px: must be >= 0 (0 for the daemon's default)");
  }
  geometry::PnPProblem problem;
  problem.id = request.id();
  for (int r = 0; r < 3; ++r) {
    for (int c = 0; c < 3; ++c) problem.camera.K(r, c) = camera.k(3 * r + c);
  }
  problem.camera.distortion.assign(camera.distortion().begin(), camera.distortion().end());
  problem.points2d.reserve(n);
  problem.points3d.reserve(n);
  for (int i = 0; i < n; ++i) {
    problem.points2d.emplace_back(in.points2d(2 * i), in.points2d(2 * i + 1));
    problem.points3d.emplace_back(in.points3d(3 * i), in.points3d(3 * i + 1),
                                  in.points3d(3 * i + 2));
  }
  problem.threshold_px = in.threshold_px() > 0 ? in.threshold_px() : limits.default_threshold_px;
  problem.weights.assign(in.weights().begin(), in.weights().end());
  RETURN_IF_ERROR(geometry::ValidateProblem(problem));
  return problem;
}

void EnergyToProto(const cost::Energy& energy, v1::Energy& out) {
  out.set_joules(energy.joules);
  out.set_source(energy.source);
  out.set_detail(energy.detail);
}

void ChipFiguresToProto(const cost::ChipFigures& c, v1::ChipFigures& chip) {
  chip.set_profile(c.profile);
  chip.set_cores(static_cast<uint32_t>(c.cores));
  chip.set_problems_per_chip(static_cast<uint32_t>(c.problems_per_chip));
  chip.set_time_steps(static_cast<uint64_t>(c.time_steps));
  chip.set_chip_time_s(c.chip_time_s);
  chip.set_dynamic_energy_j(c.dynamic_energy_j);
  chip.set_static_energy_j(c.static_energy_j);
  chip.set_dynamic_power_w(c.dynamic_power_w);
  chip.set_saturations(static_cast<uint64_t>(c.saturations));
  chip.set_wraps(static_cast<uint64_t>(c.wraps));
  chip.set_weight_clips(static_cast<uint64_t>(c.weight_clips));
  chip.set_jobs_on_chip(static_cast<uint32_t>(c.jobs_on_chip));
  chip.set_lanes(static_cast<uint32_t>(c.lanes));
}

void SetStatus(const absl::Status& status, v1::PoseResult& out) {
  out.mutable_status()->set_code(static_cast<int>(status.code()));
  out.mutable_status()->set_message(ValidUtf8(status.message()));
}

std::string ValidUtf8(absl::string_view text) {
  std::string out;
  out.reserve(text.size());
  const auto byte = [&](size_t i) { return static_cast<uint8_t>(text[i]); };
  const auto continuation = [&](size_t i, uint8_t lo, uint8_t hi) {
    return i < text.size() && byte(i) >= lo && byte(i) <= hi;
  };
  size_t i = 0;
  while (i < text.size()) {
    const uint8_t b = byte(i);
    // The length of the well-formed sequence starting here (Unicode 15, table 3-7), or 0.
    size_t n = 0;
    if (b < 0x80) {
      n = 1;
    } else if (b >= 0xC2 && b <= 0xDF) {
      n = continuation(i + 1, 0x80, 0xBF) ? 2 : 0;
    } else if (b >= 0xE0 && b <= 0xEF) {
      const uint8_t lo = b == 0xE0 ? 0xA0 : 0x80;
      const uint8_t hi = b == 0xED ? 0x9F : 0xBF;  // no surrogates
      n = continuation(i + 1, lo, hi) && continuation(i + 2, 0x80, 0xBF) ? 3 : 0;
    } else if (b >= 0xF0 && b <= 0xF4) {
      const uint8_t lo = b == 0xF0 ? 0x90 : 0x80;
      const uint8_t hi = b == 0xF4 ? 0x8F : 0xBF;  // at most U+10FFFF
      n = continuation(i + 1, lo, hi) && continuation(i + 2, 0x80, 0xBF) &&
                  continuation(i + 3, 0x80, 0xBF)
              ? 4
              : 0;
    }
    if (n == 0) {
      out.push_back('?');
      ++i;
    } else {
      out.append(text.data() + i, n);
      i += n;
    }
  }
  return out;
}

void FillResult(const JobOutcome& outcome, double total_ms, v1::PoseResult& out) {
  out.set_backend(outcome.pool);
  out.set_fallback(outcome.fallback);
  out.set_fallback_reason(outcome.fallback_reason);
  v1::Timing& timing = *out.mutable_timing();
  timing.set_queue_ms(outcome.queue_ms);
  timing.set_compute_ms(outcome.compute_ms);
  timing.set_total_ms(total_ms);
  SetStatus(outcome.result.status(), out);
  if (!outcome.result.ok()) return;
  const backends::SolveResult& result = *outcome.result;
  v1::Pose& pose = *out.mutable_pose();
  for (int r = 0; r < 3; ++r) {
    for (int c = 0; c < 3; ++c) pose.add_rotation(result.pose.R(r, c));
  }
  for (int i = 0; i < 3; ++i) pose.add_translation(result.pose.t(i));
  const Eigen::Quaterniond q(result.pose.R);
  pose.mutable_quaternion()->set_w(q.w());
  pose.mutable_quaternion()->set_x(q.x());
  pose.mutable_quaternion()->set_y(q.y());
  pose.mutable_quaternion()->set_z(q.z());
  for (int index : result.inliers) out.add_inliers(static_cast<uint32_t>(index));
  EnergyToProto(outcome.energy, *out.mutable_energy());
  v1::BackendFigures& figures = *out.mutable_figures();
  figures.set_hypotheses(static_cast<uint32_t>(result.hypotheses));
  figures.set_refined(result.refined);
  if (result.network) {
    const backends::NetworkFigures& n = *result.network;
    v1::NetworkFigures& net = *figures.mutable_network();
    net.set_neurons(static_cast<uint32_t>(n.neurons));
    net.set_inverse_iterations(static_cast<uint64_t>(n.inverse_iterations));
    net.set_gradient_steps(static_cast<uint64_t>(n.gradient_steps));
    net.set_local_optimization_rounds(static_cast<uint32_t>(n.local_optimization_rounds));
    net.set_time_steps(static_cast<uint64_t>(n.work.time_steps));
    net.set_neuron_updates_active(static_cast<uint64_t>(n.work.neuron_updates_active));
    net.set_neuron_updates_inactive(static_cast<uint64_t>(n.work.neuron_updates_inactive));
    net.set_synaptic_ops(static_cast<uint64_t>(n.work.synaptic_ops));
    net.set_spikes(static_cast<uint64_t>(n.work.spikes));
  }
  if (result.chip) ChipFiguresToProto(*result.chip, *figures.mutable_chip());
}

}  // namespace neuropose::server
