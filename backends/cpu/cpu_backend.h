// The `cpu` pose backend: NeuroPnP on the float64 executor.
#pragma once

#include "backends/cpu/cpu_executor.h"
#include "backends/network_backend.h"
#include "neuropnp/options.h"

namespace neuropose::backends::cpu {

class CpuBackend final : public NetworkBackend {
 public:
  explicit CpuBackend(neuropnp::NeuroPnPOptions options, Stepping stepping = Stepping::kFused)
      : options_(options), stepping_(stepping) {}

  std::string_view name() const override { return "cpu"; }
  const neuropnp::NeuroPnPOptions& options() const { return options_; }

 private:
  absl::StatusOr<SolveResult> Run(const geometry::PnPProblem& problem, uint64_t seed,
                                  const neuropnp::StopCondition& stop,
                                  const geometry::PoseGuess* guess) const override;

  neuropnp::NeuroPnPOptions options_;
  Stepping stepping_;
};

}  // namespace neuropose::backends::cpu
