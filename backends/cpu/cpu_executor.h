// The `cpu` executor: NeuroPnP stepped in float64, the faithful emulation of the paper's Lava
// simulation.
#pragma once

#include <random>

#include "neuropnp/executor.h"
#include "neuropnp/network.h"

namespace neuropose::backends::cpu {

enum class Stepping {
  // Every neuron of the pose-generation layer stepped, theta' (12N) included, with sigma' as a
  // dense 12 x 12N synapse: the network as described. For tests and small problems.
  kNeuronByNeuron,
  // The same arithmetic with the open theta' contributions pre-summed into one 12 x 12 synapse
  // (Q_z = sum of the open Q'_i) and 8 hypotheses stepped per SIMD lane group. Work counts are
  // those of the described network either way.
  kFused,
};

class CpuExecutor final : public neuropnp::Executor {
 public:
  // `network` must outlive the executor.
  explicit CpuExecutor(const neuropnp::NeuroPnPNetwork& network,
                       Stepping stepping = Stepping::kFused);

  std::string_view name() const override { return "cpu"; }
  const neuropnp::Topology& topology() const override { return topology_; }
  std::vector<uint8_t> Sample() override;
  int preferred_batch() const override;
  std::vector<neuropnp::PoseHypothesis> GeneratePoses(
      std::span<const neuropnp::PoseRequest> requests) override;
  neuropnp::Verdict Verify(const geometry::Vector12d& p) override;

  // The default p_0: M (1, ..., 1) / sqrt(12).
  geometry::Vector12d DefaultStart() const;

 private:
  std::vector<neuropnp::PoseHypothesis> GenerateFused(
      std::span<const neuropnp::PoseRequest> requests);
  neuropnp::PoseHypothesis GenerateNeuronByNeuron(const neuropnp::PoseRequest& request);
  std::vector<neuropnp::PoseHypothesis> GenerateFusedV2(
      std::span<const neuropnp::PoseRequest> requests);
  neuropnp::PoseHypothesis GenerateNeuronByNeuronV2(const neuropnp::PoseRequest& request);
  bool v2() const;

  const neuropnp::NeuroPnPNetwork& network_;
  neuropnp::Topology topology_;
  Stepping stepping_;
  std::mt19937_64 rng_;
};

}  // namespace neuropose::backends::cpu
