// An executor steps a NeuroPnPNetwork (a "ProcessModel" in Lava's terms). The float64 CPU
// emulation and the Loihi 2 model implement this interface; the orchestration in solver.h runs
// the paper's schedule on any of them.
#pragma once

#include <cstdint>
#include <optional>
#include <span>
#include <string_view>
#include <vector>

#include "cost/work_counts.h"
#include "geometry/dlt.h"
#include "neuropnp/network.h"
#include "neuropnp/topology.h"

namespace neuropose::neuropnp {

// One run of the pose-generation layer: K inverse iterations under a fixed gating mask.
struct PoseRequest {
  // z: gates[i] != 0 opens the relays (theta') of correspondence i.
  std::vector<uint8_t> gates;
  // Initial p_0 (norm M); none means the executor's default start.
  std::optional<geometry::Vector12d> warm_start;
};

struct PoseHypothesis {
  // The installed p after the last inverse iteration, ||p|| = M.
  geometry::Vector12d p = geometry::Vector12d::Zero();
  int gated = 0;
  int inverse_iterations = 0;
  int64_t gradient_steps = 0;
  cost::WorkCounts work;
};

struct Verdict {
  std::vector<int> inliers;  // ascending indices
  // Truncated residual sum over all correspondences (lower is better); breaks inlier ties.
  double truncated_cost = 0;
  cost::WorkCounts work;
};

class Executor {
 public:
  virtual ~Executor() = default;
  virtual std::string_view name() const = 0;
  // The network's structure as this executor lays it out; work is booked against it.
  virtual const Topology& topology() const = 0;
  // Fires the sampling layer once: the next z.
  virtual std::vector<uint8_t> Sample() = 0;
  // How many independent requests GeneratePoses handles best at once.
  virtual int preferred_batch() const { return 1; }
  // Runs pose generation for each request independently; results in request order.
  virtual std::vector<PoseHypothesis> GeneratePoses(std::span<const PoseRequest> requests) = 0;
  // Runs the verification layer on p.
  virtual Verdict Verify(const geometry::Vector12d& p) = 0;
};

}  // namespace neuropose::neuropnp
