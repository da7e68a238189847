// The paper's Loihi 2 experiment (Sec. "Power draw and runtime on Loihi 2", Fig. 6): synthetic
// PnP instances with N = 15 integer correspondences, a ground-truth pose close to integral, 3 to
// 6 outliers and eps_in = 1 px, each solved in several trials (solver seeds) by every method.
// Accuracy (inlier/outlier AUC, rotation error) for every method; runtime and power as the chip
// model gives them for a backend that reports chip figures (loihi2: modeled), and as the host
// measures them otherwise (wall time; CPU energy from backends::CpuEnergyMeter, measured
// with RAPL or modeled from CPU time, as its source says).
//
// Runs on one thread: the CPU energy meter is process-wide, so a second solving thread would be
// billed to the solve being metered.
#pragma once

#include <cstdint>
#include <functional>
#include <optional>
#include <string>
#include <vector>

#include "absl/status/statusor.h"
#include "backends/backend.h"
#include "cost/figures.h"
#include "eval/instances.h"
#include "eval/pnp_experiment.h"

namespace neuropose::eval {

// How the integer instances are drawn. The paper gives N, the outlier count and eps_in; the rest
// are our choices, sized like its data (8-bit friendly integers, a camera seeing the whole set).
struct IntegerInstanceSetting {
  int correspondences = 15;
  // 3D points: distinct integer points in {-half_side..half_side}^3 (a cube of side 20), drawn
  // again until the set is clearly non-coplanar (smallest principal std >= half_side / 4).
  int half_side = 10;
  // Camera: K = [[f, 0, cx], [0, f, cy], [0, 0, 1]], all integers, an image of width x height.
  int focal_px = 600;
  int cx = 320;
  int cy = 240;
  int width = 640;
  int height = 480;
  // Ground truth, close to integral: an integer translation (tx, ty in {-max_lateral..
  // max_lateral}, tz in {min_depth..max_depth}) and a rotation by an angle uniform in
  // [0, max_rotation_deg] about a uniformly random axis. The only integral rotations are the 24
  // signed permutations (every instance a special case), and no other rotation maps a generic
  // integer point set onto integers, so the rotation is kept small instead: R X stays within
  // 2 |X| sin(angle / 2) of the integer point X. The pose is redrawn until every point projects
  // into the image.
  int max_lateral = 5;
  int min_depth = 60;
  int max_depth = 80;
  double max_rotation_deg = 10.0;
  // Outliers: a count uniform in {min_outliers..max_outliers}, distinct points, each displaced
  // by an integer pixel offset round(m cos phi, m sin phi), m uniform in [outlier_min_px,
  // outlier_max_px] and phi in [0, 2 pi), redrawn until its length is within [min, max] too.
  int min_outliers = 3;
  int max_outliers = 6;
  int outlier_min_px = 3;
  int outlier_max_px = 10;
  // eps_in, shared by every method. The 2D points are the exact projections rounded to integer
  // pixels (an error <= sqrt(2) / 2 px < 1), so the inliers are exactly the points within
  // eps_in of the truth and the outliers (displaced >= 3 px) are not.
  double threshold_px = 1.0;
};

struct LoihiExperimentConfig {
  IntegerInstanceSetting setting;
  int instances = 20;  // the paper's 20
  int trials = 30;     // the paper's 30: solver seeds per instance
  uint64_t seed = 1;
  // Where the CPU energy meter looks for RAPL counters (tests point it elsewhere).
  std::string powercap_root = "/sys/class/powercap";
  // Optional: called after each (instance, trial), every method solved, with (done, total).
  std::function<void(int64_t, int64_t)> progress;
};

// Instance `index` of the experiment, from a seed derived from (config.seed, index) alone: the
// same instance in every trial and for every method. Its problem's id is "integer/<index>".
// Precondition: the setting passed RunLoihiExperiment's validation (ValidateIntegerSetting).
PnPInstance MakeIntegerInstance(const LoihiExperimentConfig& config, int index);

// The solver seed of (instance, trial); the same for every method.
uint64_t LoihiSolverSeed(const LoihiExperimentConfig& config, int instance, int trial);

// INVALID_ARGUMENT naming the bad field (e.g. more outliers than N - 6 leaves for a sample).
absl::Status ValidateIntegerSetting(const IntegerInstanceSetting& setting);

// One solve of one method.
struct LoihiSolveRecord {
  int instance = 0;
  int trial = 0;
  bool ok = false;
  std::string error;  // the status of a failed solve
  // A failed solve scores AUC 0.5, rotation error 180 deg, translation error ||t_truth||.
  double auc = 0;
  double rotation_error_deg = 0;
  double translation_error = 0;
  // Host side, measured around Solve on this thread (for loihi2: the emulator's cost).
  double wall_s = 0;
  double host_energy_j = 0;  // CpuEnergyMeter over the solve
  double host_cpu_s = 0;
  // The chip model's figures, when the backend gives them.
  std::optional<cost::ChipFigures> chip;
};

// A cost figure (per solve) and its provenance.
struct CostFigure {
  // Across trials of each trial's figure over its successful solves.
  MeanStd value;
  // "modeled" or "measured".
  std::string kind;
  // Where it comes from, in full: the chip model and its profile, the wall clock, or the CPU
  // energy meter's own source string verbatim.
  std::string source;
};

struct LoihiMethodResult {
  std::string method;   // the label
  std::string backend;  // PoseBackend::name()
  // True when the backend gave chip figures: runtime, power and energy are then the chip
  // model's (modeled, `profile`); otherwise the host's measurements.
  bool on_chip = false;
  std::string profile;
  // Accuracy, across trials of each trial's mean over the instances (failures penalized).
  MeanStd auc;
  MeanStd rotation_error_deg;
  MeanStd translation_error;
  // Over all instances x trials solves.
  double median_rotation_error_deg = 0;
  double fraction_rotation_below_1deg = 0;
  // Per solve: chip time, or wall time (s).
  CostFigure runtime_s;
  // Dynamic power, or CPU energy over wall time (W): per trial, its energy over its time.
  CostFigure power_w;
  // Dynamic energy, or CPU energy, per solve (J).
  CostFigure energy_j;
  // The host's own cost of the solves, for every method (for loihi2, of emulating the chip).
  MeanStd host_wall_s;
  std::string host_energy_source;  // CpuEnergyMeter's source, verbatim
  // Chip extras (on_chip only), means per successful solve and totals.
  double mean_cores = 0;
  double mean_lanes = 0;  // hypothesis lanes (backends/loihi2/chip_mapping.h)
  double mean_time_steps = 0;
  double mean_static_energy_j = 0;
  int64_t saturations = 0;
  int64_t wraps = 0;
  int64_t weight_clips = 0;
  int solves = 0;
  int failures = 0;
  std::string first_failure;  // in (instance, trial) order; empty without failures
  // Instance-major: records[instance * trials + trial].
  std::vector<LoihiSolveRecord> records;
};

// What the instances were, for the report.
struct IntegerInstanceSummary {
  int outliers = 0;
  double rotation_deg = 0;  // angle of the ground-truth rotation
  Eigen::Vector3d translation = Eigen::Vector3d::Zero();
};

struct LoihiReport {
  IntegerInstanceSetting setting;
  int instances = 0;
  int trials = 0;
  uint64_t seed = 0;
  std::vector<IntegerInstanceSummary> instance_summaries;
  // In the methods' order.
  std::vector<LoihiMethodResult> methods;
};

// INVALID_ARGUMENT for no methods, a null backend, duplicate labels, instances or trials < 1,
// or a bad setting. Failed solves are not errors: they are counted in the results.
absl::StatusOr<LoihiReport> RunLoihiExperiment(const std::vector<Method>& methods,
                                               const LoihiExperimentConfig& config);

}  // namespace neuropose::eval
