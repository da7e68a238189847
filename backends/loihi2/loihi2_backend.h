// The `loihi2` pose backend: NeuroPnP mapped onto an emulated Loihi 2 chip, stepped by the
// bit-accurate executor, priced by the energy and latency model.
#pragma once

#include "backends/loihi2/hardware_profile.h"
#include "backends/network_backend.h"
#include "neuropnp/options.h"
#include "neuropnp/topology.h"

namespace neuropose::backends::loihi2 {

class Loihi2Backend final : public NetworkBackend {
 public:
  // `profile` must outlive the backend. `lanes`: hypothesis lanes (chip_mapping.h) the solve is
  // priced on; 0 = as many as fit the chip with the problem (at most L), 1 = the paper's
  // sequential schedule, which leaves the spare cores to other problems (the daemon packs them).
  Loihi2Backend(neuropnp::NeuroPnPOptions options, const HardwareProfile& profile,
                neuropnp::SynapseLayout layout = neuropnp::SynapseLayout::kFactored, int lanes = 1)
      : options_(options), profile_(profile), layout_(layout), lanes_(lanes) {}

  std::string_view name() const override { return "loihi2"; }

 private:
  // INVALID_ARGUMENT for bad input, or for options it does not model (a shift mu != 0,
  // the spectral step, adaptive hypotheses on more than one lane); RESOURCE_EXHAUSTED,
  // naming the limit, when the network (its lanes) does not fit one chip. A guess is verified
  // and refit on the chip, priced as one more verification and the refit's rounds.
  absl::StatusOr<SolveResult> Run(const geometry::PnPProblem& problem, uint64_t seed,
                                  const neuropnp::StopCondition& stop,
                                  const geometry::PoseGuess* guess) const override;

  neuropnp::NeuroPnPOptions options_;
  const HardwareProfile& profile_;
  neuropnp::SynapseLayout layout_;
  int lanes_;
};

}  // namespace neuropose::backends::loihi2
