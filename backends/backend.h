// The one interface through which callers (the CLI, the evaluation, the daemon) reach a
// pose backend. Backends are stateless between calls and safe to call from several threads.
#pragma once

#include <chrono>
#include <cstdint>
#include <optional>
#include <string>
#include <string_view>
#include <vector>

#include "absl/status/statusor.h"
#include "backends/host_meters.h"
#include "geometry/types.h"
#include "neuropnp/stop_condition.h"
#include "neuropnp/work_counts.h"

namespace neuropose::backends {

// Figures of a backend that runs a neuromorphic network.
struct NetworkFigures {
  int neurons = 0;
  int64_t inverse_iterations = 0;
  int64_t gradient_steps = 0;
  int local_optimization_rounds = 0;
  neuropnp::WorkCounts work;
};

// Figures of a backend that models a neuromorphic chip. Every time and energy here is modeled
// (see `source`) from the work counts and the named hardware profile's constants.
struct ChipFigures {
  std::string profile;
  std::string source = "modeled";
  int cores = 0;
  // Networks of this size that fit one chip together (the daemon's queue can pack them).
  int problems_per_chip = 0;
  // Hypothesis lanes the solve was priced on (copies of the network working at once).
  int lanes = 1;
  // Jobs that shared the chip in this run (the daemon packs small ones); static energy is this
  // job's share.
  int jobs_on_chip = 1;
  int64_t time_steps = 0;
  double chip_time_s = 0;
  double dynamic_energy_j = 0;
  double static_energy_j = 0;
  double dynamic_power_w = 0;
  // Times the integer datapath clipped or wrapped (state saturations, accumulator wraps,
  // weight clips).
  int64_t saturations = 0;
  int64_t wraps = 0;
  int64_t weight_clips = 0;
};

struct SolveResult {
  std::string backend;
  geometry::Pose pose;
  // Inliers of the winning hypothesis, ascending indices into the problem's points.
  std::vector<int> inliers;
  // Hypothesize-and-verify rounds run; 0 when the backend does not report it (OpenCV).
  int hypotheses = 0;
  // True when the final pose came from the EPnP refinement on the inliers.
  bool refined = false;
  // Wall time of Solve, milliseconds.
  double compute_ms = 0;
  std::optional<NetworkFigures> network;
  std::optional<ChipFigures> chip;
};

class PoseBackend {
 public:
  virtual ~PoseBackend() = default;
  virtual std::string_view name() const = 0;
  // INVALID_ARGUMENT for a malformed problem; NOT_FOUND when no pose explains any point.
  virtual absl::StatusOr<SolveResult> Solve(const geometry::PnPProblem& problem,
                                            uint64_t seed) const = 0;
  // Solve, giving up with DEADLINE_EXCEEDED or CANCELLED once `stop` says so, checked at
  // bounded intervals (the daemon's queue passes its job's deadline and cancellation). The
  // default does not check: a backend whose solve is bounded and short (OpenCV's RANSAC).
  virtual absl::StatusOr<SolveResult> SolveUntil(const geometry::PnPProblem& problem, uint64_t seed,
                                                 const neuropnp::StopCondition& /*stop*/) const {
    return Solve(problem, seed);
  }
};

}  // namespace neuropose::backends
