// One JSON line per event stack's pose, as `neuropose pose` and `neuropose stream --events`
// write them:
//   {"stack", "start_t_us", "t_us", "events", "ok", "backend", "solver",
//    "R", "t", "quaternion", "inliers", "points2d", "confidence", "used",
//    "time_ms", "spose": {"time_ms", "synaptic_ops", "spikes", "neuron_updates"},
//    "pnp": {"time_ms", "hypotheses", "refined", "chip"?},
//    "energy": {"spose_j", "spose_source", "pnp_j", "pnp_source", "total_j"}}
// Without a pose: "ok": false and "error" in place of R, t, quaternion and inliers.
#pragma once

#include <string_view>

#include <nlohmann/json.hpp>

#include "pipeline/stack_pose.h"

namespace neuropose::cli {

nlohmann::json StackPoseToJson(const pipeline::StackPose& pose, std::string_view spose_backend);

}  // namespace neuropose::cli
