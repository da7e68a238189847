#include "cli/stack_pose_json.h"

#include <string>

#include "cli/problem_json.h"

namespace neuropose::cli {

nlohmann::json StackPoseToJson(const pipeline::StackPose& pose, std::string_view spose_backend) {
  nlohmann::json points = nlohmann::json::array(), confidence = nlohmann::json::array();
  for (const spose::DecodedLandmark& l : pose.landmarks) {
    points.push_back({l.point.x(), l.point.y()});
    confidence.push_back(l.confidence);
  }
  nlohmann::json out = {{"stack", pose.stack},   {"start_t_us", pose.start_t_us},
                        {"t_us", pose.t_us},     {"events", pose.events},
                        {"ok", pose.solve.ok()}, {"backend", std::string(spose_backend)}};
  if (pose.solve.ok()) {
    // The solve's own fields (R, t, quaternion, inliers, ...) as `neuropose solve` writes them.
    const nlohmann::json solved = ResultToJson(nullptr, *pose.solve);
    out["solver"] = pose.solve->backend;
    for (const char* key : {"R", "t", "quaternion", "inliers"}) out[key] = solved[key];
    // "confidence" of a stack line is SPose's, per landmark; the pose's is "pose_confidence".
    for (const char* key : {"covariance", "sigma_px"}) {
      if (solved.contains(key)) out[key] = solved[key];
    }
    if (solved.contains("confidence")) out["pose_confidence"] = solved["confidence"];
    nlohmann::json pnp = {{"time_ms", pose.solve->compute_ms},
                          {"hypotheses", pose.solve->hypotheses},
                          {"refined", pose.solve->refined}};
    if (solved.contains("chip")) pnp["chip"] = solved["chip"];
    if (solved.contains("network")) pnp["network"] = solved["network"];
    out["pnp"] = pnp;
  } else {
    out["error"] = std::string(pose.solve.status().message());
  }
  out["points2d"] = points;
  out["confidence"] = confidence;
  out["used"] = pose.used;
  out["time_ms"] = pose.spose_ms + pose.pnp_ms;
  const cost::WorkCounts& w = pose.spose.work;
  out["spose"] = {{"time_ms", pose.spose_ms},
                  {"synaptic_ops", w.synaptic_ops},
                  {"spikes", w.spikes},
                  {"neuron_updates", w.neuron_updates_active + w.neuron_updates_inactive}};
  if (pose.spose.chip) {
    const cost::ChipFigures& c = *pose.spose.chip;
    out["spose"]["chip"] = {{"profile", c.profile},
                            {"source", c.source},
                            {"cores", c.cores},
                            {"chips", c.chips},
                            {"time_steps", c.time_steps},
                            {"chip_time_s", c.chip_time_s},
                            {"dynamic_energy_j", c.dynamic_energy_j},
                            {"static_energy_j", c.static_energy_j},
                            {"saturations", c.saturations},
                            {"wraps", c.wraps}};
  }
  out["energy"] = {{"spose_j", pose.spose_energy.joules},
                   {"spose_source", cost::SourceAndDetail(pose.spose_energy)},
                   {"pnp_j", pose.pnp_energy.joules},
                   {"pnp_source", cost::SourceAndDetail(pose.pnp_energy)},
                   {"total_j", pose.spose_energy.joules + pose.pnp_energy.joules}};
  return out;
}

}  // namespace neuropose::cli
