// The `cpu` pose backend: NeuroPnP on the float64 executor.
#pragma once

#include "backends/backend.h"
#include "backends/cpu/cpu_executor.h"
#include "neuropnp/options.h"

namespace neuropose::backends::cpu {

class CpuBackend final : public PoseBackend {
 public:
  explicit CpuBackend(neuropnp::NeuroPnPOptions options, Stepping stepping = Stepping::kFused)
      : options_(options), stepping_(stepping) {}

  std::string_view name() const override { return "cpu"; }
  absl::StatusOr<SolveResult> Solve(const geometry::PnPProblem& problem,
                                    uint64_t seed) const override {
    return SolveUntil(problem, seed, {});
  }
  absl::StatusOr<SolveResult> SolveUntil(const geometry::PnPProblem& problem, uint64_t seed,
                                         const neuropnp::StopCondition& stop) const override;
  const neuropnp::NeuroPnPOptions& options() const { return options_; }

 private:
  neuropnp::NeuroPnPOptions options_;
  Stepping stepping_;
};

}  // namespace neuropose::backends::cpu
