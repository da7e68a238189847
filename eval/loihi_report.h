// Presentation of a LoihiReport: a plain-text table, JSON, and the paper's Fig. 6 (accuracy,
// power and runtime per method) as a PNG. Every runtime, power and energy carries its kind,
// "modeled" or "measured", and its source.
#pragma once

#include <string>

#include <nlohmann/json.hpp>

#include "absl/status/status.h"
#include "eval/loihi_experiment.h"

namespace neuropose::eval {

// A header naming the protocol, one line per method (AUC, rotation error, median rotation
// error, translation error, runtime, power and energy per solve with their kinds, failures),
// then each method's sources in full and the chip model's extras.
std::string FormatLoihiTable(const LoihiReport& report);

// {"experiment": "loihi", "config": {instances, trials, seed, setting: {...}},
//  "instances": [{outliers, rotation_deg, translation}],
//  "methods": [{method, backend, on_chip, profile, auc: {mean, std}, rotation_error_deg,
//   translation_error, median_rotation_error_deg, fraction_rotation_below_1deg,
//   runtime_s / power_w / energy_j: {mean, std, kind, source}, host: {wall_s, energy_source},
//   chip (on_chip only): {cores, time_steps, static_energy_j, saturations, wraps, weight_clips},
//   solves, failures, first_failure}]}. Non-finite numbers become null.
nlohmann::json LoihiReportToJson(const LoihiReport& report);

// Three panels side by side: AUC per method (linear), power per method and runtime per solve
// per method (log scales), bars with ±std error bars, each value printed under its bar with its
// kind; the sources in a footer. 1500 px wide, always PNG. INVALID_ARGUMENT for a report without
// methods; UNAVAILABLE when the file cannot be written (e.g. a missing directory).
absl::Status WriteLoihiPlotPng(const LoihiReport& report, const std::string& path);

}  // namespace neuropose::eval
