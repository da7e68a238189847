// NeuroPnP's structure (neuropnp/topology.h): the closed forms its header states, the work model
// read off it, and the chip mapping that places it.
#include "neuropnp/topology.h"

#include <gtest/gtest.h>

#include "backends/loihi2/chip_mapping.h"
#include "backends/loihi2/hardware_profile.h"
#include "neuropnp/network.h"

namespace neuropose::neuropnp {
namespace {

using backends::loihi2::ChipMapping;
using backends::loihi2::DefaultLoihi2Profile;
using backends::loihi2::HardwareProfile;

struct Counted {
  int64_t synapses = 0;
  int64_t data = 0;
};

Counted CountEverySynapse(const Topology& topology) {
  Counted counted;
  for (int s = 0; s < topology.neurons(); ++s) {
    topology.ForEachTarget(s, [&](int target, bool data) {
      EXPECT_GE(target, 0);
      EXPECT_LT(target, topology.neurons());
      ++counted.synapses;
      counted.data += data ? 1 : 0;
    });
  }
  return counted;
}

TEST(TopologyTest, NeuronAndSynapseCountsAreTheHeadersClosedForms) {
  for (int n : {1, 6, 25, 100}) {
    const Topology paper(n, SynapseLayout::kPaperDense, Verification::kAlgebraic);
    const Topology factored(n, SynapseLayout::kFactored, Verification::kAlgebraic);
    const Topology paper_depths(n, SynapseLayout::kPaperDense, Verification::kReprojection);
    const Topology factored_depths(n, SynapseLayout::kFactored, Verification::kReprojection);
    EXPECT_EQ(paper.neurons(), 16 * n + 15);
    EXPECT_EQ(factored.neurons(), 13 * n + 15);
    EXPECT_EQ(paper_depths.neurons(), 17 * n + 15);
    EXPECT_EQ(factored_depths.neurons(), 14 * n + 15);
    EXPECT_EQ(CountEverySynapse(paper).synapses, 211 * n + 38);
    EXPECT_EQ(CountEverySynapse(factored).synapses, 79 * n + 38);
    // The depths: theta_8..11 into each (4N) and each into its residual (N); chi reaches them.
    EXPECT_EQ(CountEverySynapse(paper_depths).synapses, 211 * n + 38 + 6 * n);
    EXPECT_EQ(CountEverySynapse(factored_depths).synapses, 79 * n + 38 + 6 * n);
    for (const Topology* t : {&paper, &factored, &paper_depths, &factored_depths}) {
      EXPECT_EQ(t->neurons(), Topology::NeuronCount(n, t->layout(),
                                                    t->has_depths() ? Verification::kReprojection
                                                                    : Verification::kAlgebraic));
      EXPECT_EQ(t->counts().total(), t->neurons());
    }
  }
}

TEST(TopologyTest, GroupsTileTheNeuronsInPlacementOrder) {
  const Topology topology(7, SynapseLayout::kFactored, Verification::kReprojection);
  int next = 0;
  for (const NeuronGroup& group : topology.groups()) {
    EXPECT_EQ(group.begin, next) << group.name;
    next = group.end();
  }
  EXPECT_EQ(next, topology.neurons());
  EXPECT_EQ(topology.NeuronName(0), "z[0]");
  EXPECT_EQ(topology.NeuronName(7), "theta[0]");
  EXPECT_EQ(topology.NeuronName(19), "s[0,0]");
  EXPECT_EQ(topology.NeuronName(topology.group(GroupId::kDepths).begin), "depth[0]");
  EXPECT_EQ(topology.NeuronName(topology.neurons() - 1), "chi");
  EXPECT_EQ(std::string(topology.GroupOf(topology.group(GroupId::kRows).begin + 3).name),
            "verification rows");
}

// The work model's per-step figures, read off the topology, are the ones the header derives.
TEST(TopologyTest, WorkModelReadsTheSynapsesOffTheTopology) {
  const int n = 18, gated = 5;
  const Topology paper(n, SynapseLayout::kPaperDense, Verification::kAlgebraic);
  const Topology factored(n, SynapseLayout::kFactored, Verification::kAlgebraic);
  // theta -> theta' (12N), open theta' -> theta (144 |z|), lambda <-> theta (24).
  const cost::WorkCounts dense_step = GradientStepWork(paper, gated);
  EXPECT_EQ(dense_step.synaptic_ops, 12 * n + 144 * gated + 24);
  EXPECT_EQ(dense_step.spikes, 12 + 12 * gated + 1);
  EXPECT_EQ(dense_step.time_steps, 2);
  // theta -> s (12N), s -> c, c -> t and t -> theta (24 |z|), lambda <-> theta (24).
  const cost::WorkCounts factored_step = GradientStepWork(factored, gated);
  EXPECT_EQ(factored_step.synaptic_ops, 12 * n + 24 * gated + 24);
  EXPECT_EQ(factored_step.spikes, 12 + 9 * gated + 1);
  EXPECT_EQ(factored_step.time_steps, 4);
  // Data weights: sigma' (144 per gate); factored X~ (12N), u and v (8 per gate), alpha X~ (12).
  EXPECT_EQ(paper.gradient_step_always().data, 0);
  EXPECT_EQ(paper.gradient_step_per_gate().data, 144);
  EXPECT_EQ(factored.gradient_step_always().data, 12 * n);
  EXPECT_EQ(factored.gradient_step_per_gate().data, 20);
  // z_i opens 12 theta' or 3 s relays.
  EXPECT_EQ(SamplingWork(paper, gated).synaptic_ops, n + 12 * gated);
  EXPECT_EQ(SamplingWork(factored, gated).synaptic_ops, n + 3 * gated);
  // theta -> rows (24N), rows -> residuals (2N), residuals -> counter (the inliers).
  EXPECT_EQ(VerificationWork(paper, 9).synaptic_ops, 24 * n + 2 * n + 9);
  EXPECT_EQ(paper.verification_always().data, 24 * n);
  const Topology depths(n, SynapseLayout::kPaperDense, Verification::kReprojection);
  EXPECT_EQ(VerificationWork(depths, 9).synaptic_ops, 24 * n + 2 * n + 4 * n + n + 9);
  EXPECT_EQ(depths.verification_always().data, 24 * n + 4 * n);
  // Every step's inactive updates are the rest of the network.
  EXPECT_EQ(dense_step.neuron_updates_active + dense_step.neuron_updates_inactive,
            2 * int64_t{paper.neurons()});
}

TEST(TopologyTest, TheChipMappingPlacesEveryGroupTheTopologyHas) {
  HardwareProfile profile = DefaultLoihi2Profile();
  profile.datapath.weight_slices = 1;
  const int n = 15;
  const absl::StatusOr<ChipMapping> algebraic = backends::loihi2::MapNeuroPnP(
      Topology(n, SynapseLayout::kFactored, Verification::kAlgebraic), profile);
  const absl::StatusOr<ChipMapping> depths = backends::loihi2::MapNeuroPnP(
      Topology(n, SynapseLayout::kFactored, Verification::kReprojection), profile);
  ASSERT_TRUE(algebraic.ok()) << algebraic.status();
  ASSERT_TRUE(depths.ok()) << depths.status();
  EXPECT_EQ(algebraic->cores, 8);
  EXPECT_EQ(depths->cores, 9);
  EXPECT_EQ(depths->neurons, 14 * n + 15);
  EXPECT_EQ(depths->synapses, 79 * n + 38 + 6 * n);
}

// The search for the largest network divides the chip's neurons by the layout's own count per
// correspondence: 13 for the factored layout (it once divided by 16 for every layout).
TEST(TopologyTest, LargestFittingNetworkIsBoundByTheLayoutsNeuronsPerCorrespondence) {
  HardwareProfile profile = DefaultLoihi2Profile();
  profile.datapath.weight_slices = 1;
  const int n = 60;
  // Neurons bind, nothing else does.
  profile.chip.neurons_per_chip = 13 * n + 15;
  profile.chip.neurons_per_core = profile.chip.neurons_per_chip;
  profile.chip.cores_per_chip = 64;
  profile.chip.synapses_per_core = 1 << 30;
  profile.chip.synapses_per_chip = int64_t{1} << 40;
  profile.chip.fan_in_per_neuron = 1 << 30;
  EXPECT_EQ(backends::loihi2::LargestFittingCorrespondences(profile, SynapseLayout::kFactored), n);
  EXPECT_EQ(backends::loihi2::LargestFittingCorrespondences(profile, SynapseLayout::kPaperDense),
            (13 * n) / 16);
}

}  // namespace
}  // namespace neuropose::neuropnp
