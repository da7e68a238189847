// Presentation of an ExperimentReport: a plain-text table, JSON, and the paper's figure (AUC,
// rotation error and translation error against the outlier percentage) as a PNG.
#pragma once

#include <string>

#include <nlohmann/json.hpp>

#include "absl/status/status.h"
#include "eval/pnp_experiment.h"

namespace neuropose::eval {

// One block per object, one line per (method, eta): AUC, rotation error (deg), translation
// error (object unit) and relative translation error as mean ± std across runs, median
// rotation error, fraction of solves under 1 deg, mean ms per solve, and failures/solves.
std::string FormatTable(const ExperimentReport& report);

// {"config": {...}, "rows": [{object, setting, length_unit, method, backend, outlier_ratio,
//  auc: {mean, std}, ..., per_run: [{auc, rotation_error_deg, ...}]}]}. Non-finite numbers
// become null (JSON has none).
nlohmann::json ReportToJson(const ExperimentReport& report, const ExperimentConfig& config);

// Draws one row of three panels (AUC, rotation error, translation error vs outliers %) per
// object, a line per method with ±std error bars, and a legend; 1500 px wide. Always PNG,
// whatever the extension. INVALID_ARGUMENT for an empty report; UNAVAILABLE when the file
// cannot be written (e.g. a missing directory).
absl::Status WritePlotPng(const ExperimentReport& report, const std::string& path);

}  // namespace neuropose::eval
