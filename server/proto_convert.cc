#include "server/proto_convert.h"

#include <cstdint>

namespace neuropose::server {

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

v1::TrackState TrackStateToProto(tracking::TrackState state) {
  switch (state) {
    case tracking::TrackState::kAcquired:
      return v1::ACQUIRED;
    case tracking::TrackState::kTracking:
      return v1::TRACKING;
    case tracking::TrackState::kLost:
      return v1::LOST;
  }
  return v1::LOST;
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
  if (outcome.track) out.set_track(TrackStateToProto(*outcome.track));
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
  if (result.uncertainty) UncertaintyToProto(*result.uncertainty, *out.mutable_uncertainty());
}

void UncertaintyToProto(const geometry::PoseUncertainty& uncertainty, v1::PoseUncertainty& out) {
  for (int r = 0; r < 6; ++r) {
    for (int c = 0; c < 6; ++c) out.add_covariance(uncertainty.covariance(r, c));
  }
  out.set_sigma_px(uncertainty.sigma_px);
  out.set_confidence(uncertainty.confidence);
}

}  // namespace neuropose::server
