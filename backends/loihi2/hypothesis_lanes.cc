#include "backends/loihi2/hypothesis_lanes.h"

#include <algorithm>

namespace neuropose::backends::loihi2 {

cost::WorkCounts LanedWork(const neuropnp::NeuroPnPResult& result, int lanes,
                           int neurons_per_lane) {
  cost::WorkCounts work = result.work;
  if (lanes <= 1) return work;
  const std::vector<int64_t>& steps = result.hypothesis_steps;
  int64_t in_rounds = 0, laned = 0;
  for (size_t begin = 0; begin < steps.size(); begin += static_cast<size_t>(lanes)) {
    const size_t end = std::min(steps.size(), begin + static_cast<size_t>(lanes));
    int64_t longest = 0;
    for (size_t h = begin; h < end; ++h) {
      in_rounds += steps[h];
      longest = std::max(longest, steps[h]);
    }
    laned += longest;
  }
  const int64_t serial = work.time_steps - in_rounds;
  work.time_steps = laned + serial;
  work.neuron_updates_inactive =
      work.time_steps * lanes * int64_t{neurons_per_lane} - work.neuron_updates_active;
  return work;
}

}  // namespace neuropose::backends::loihi2
