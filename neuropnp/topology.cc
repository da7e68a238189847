#include "neuropnp/topology.h"

#include <algorithm>

#include "absl/strings/str_cat.h"

namespace neuropose::neuropnp {

int Topology::PerCorrespondenceNeurons(SynapseLayout layout, Verification verification) {
  // z, the relays, two rows, a residual, and a depth when there are depths.
  const int relays = layout == SynapseLayout::kFactored ? 9 : kPoseParameters;
  return 1 + relays + 2 + 1 + (verification == Verification::kReprojection ? 1 : 0);
}

int64_t Topology::NeuronCount(int64_t correspondences, SynapseLayout layout,
                              Verification verification) {
  return PerCorrespondenceNeurons(layout, verification) * correspondences + kFixedNeurons;
}

Topology::Topology(int correspondences, SynapseLayout layout, Verification verification,
                   NetworkVersion network)
    : n_(correspondences), layout_(layout), network_(network) {
  const int depths = verification == Verification::kReprojection ? n_ : 0;
  const std::array<std::pair<const char*, int>, kGroupCount> sizes = {{
      {"sampling", n_},
      {"theta", kPoseParameters},
      {layout == SynapseLayout::kFactored ? "relays" : "theta'", relays_per_correspondence() * n_},
      {"lambda", 1},
      {"verification rows", 2 * n_},
      {"depths", depths},
      {"residuals", n_},
      {"inlier counter", 1},
      {"chi", 1},
  }};
  int begin = 0;
  for (size_t g = 0; g < groups_.size(); ++g) {
    groups_[g] = NeuronGroup{.id = static_cast<GroupId>(g),
                             .name = sizes[g].first,
                             .begin = begin,
                             .size = sizes[g].second};
    begin += sizes[g].second;
  }
  const NeuronGroup& theta = group(GroupId::kTheta);
  const NeuronGroup& relays = group(GroupId::kPoseRelays);
  const NeuronGroup& lambda = group(GroupId::kLambda);
  const auto pose_groups = {GroupId::kTheta, GroupId::kPoseRelays, GroupId::kLambda};
  if (network == NetworkVersion::kV2) {  // no lambda-theta loop: theta into the relays only
    gradient_always_ = CountFrom(theta.begin, theta.end(), {GroupId::kPoseRelays});
  } else {
    gradient_always_ = CountFrom(theta.begin, theta.end(), pose_groups);
    gradient_always_ += CountFrom(lambda.begin, lambda.end(), pose_groups);
  }
  // Correspondence 0 stands for every one: their relays are wired alike.
  gradient_per_gate_ =
      CountFrom(relays.begin, relays.begin + relays_per_correspondence(), pose_groups);
  sampling_per_gate_ = CountFrom(0, 1, {GroupId::kPoseRelays});
  verification_always_ = CountFrom(theta.begin, theta.end(), {GroupId::kRows, GroupId::kDepths});
  verification_always_ +=
      CountFrom(group(GroupId::kRows).begin, group(GroupId::kDepths).end(), {GroupId::kResiduals});
}

int Topology::relays_per_correspondence() const {
  return layout_ == SynapseLayout::kFactored ? 9 : kPoseParameters;
}

int Topology::hops_per_gradient_step() const { return layout_ == SynapseLayout::kFactored ? 4 : 2; }

const NeuronGroup& Topology::GroupOf(int neuron) const {
  for (const NeuronGroup& g : groups_) {
    if (g.Holds(neuron)) return g;
  }
  return groups_.back();  // past the end: chi, the last neuron
}

NeuronCounts Topology::counts() const {
  auto size = [&](GroupId id) { return group(id).size; };
  return {.sampling = size(GroupId::kSampling),
          .pose_generation =
              size(GroupId::kTheta) + size(GroupId::kPoseRelays) + size(GroupId::kLambda),
          .verification = size(GroupId::kRows) + size(GroupId::kDepths) +
                          size(GroupId::kResiduals) + size(GroupId::kCounter),
          .orchestration = size(GroupId::kChi)};
}

std::string Topology::NeuronName(int i) const {
  const NeuronGroup& g = GroupOf(i);
  const int k = i - g.begin;
  switch (g.id) {
    case GroupId::kSampling:
      return absl::StrCat("z[", k, "]");
    case GroupId::kTheta:
      return absl::StrCat("theta[", k, "]");
    case GroupId::kPoseRelays:
      if (layout_ == SynapseLayout::kFactored) {
        static constexpr const char* kRelay[] = {"s", "s", "s", "c", "c", "c", "t", "t", "t"};
        return absl::StrCat(kRelay[k % 9], "[", k / 9, ",", k % 3, "]");
      }
      return absl::StrCat("theta'[", k / kPoseParameters, ",", k % kPoseParameters, "]");
    case GroupId::kLambda:
      return "lambda";
    case GroupId::kRows:
      return absl::StrCat("row[", k, "]");
    case GroupId::kDepths:
      return absl::StrCat("depth[", k, "]");
    case GroupId::kResiduals:
      return absl::StrCat("residual[", k, "]");
    case GroupId::kCounter:
      return "inlier counter";
    case GroupId::kChi:
      return "chi";
  }
  return "?";
}

SynapseUse Topology::CountFrom(int begin, int end, std::initializer_list<GroupId> into) const {
  SynapseUse use;
  for (int s = begin; s < end; ++s) {
    ForEachTarget(s, [&](int t, bool data) {
      const GroupId target = GroupOf(t).id;
      if (std::find(into.begin(), into.end(), target) == into.end()) return;
      ++use.synapses;
      use.data += data ? 1 : 0;
    });
  }
  return use;
}

}  // namespace neuropose::neuropnp
