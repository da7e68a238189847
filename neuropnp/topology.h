// The structure of NeuroPnP for N correspondences, written once: its neuron groups, in the
// order a chip places them, and every synapse between them. The work model (network.h), the
// Loihi 2 chip mapping and both executors read it, as Lava's ProcessModels read the Process
// they run; a new group or connection is added here and nowhere else.
//
// Groups (placement order) and their sizes:
//   sampling z          N      Bernoulli neurons; z_i opens the gates of correspondence i
//   theta               12     the pose parameters p
//   pose relays         12N    paper: theta'_{i,d} = z_i theta_d
//                       9N     factored: s = Theta X~, c = [x]_x s, t = [x]_x^T c per i
//   lambda              1      the Lagrange multiplier of ||theta|| = M
//   verification rows   2N     a_r . p, two rows per correspondence
//   depths              N      P3 . X_i (only with reprojection verification: its cheiral sign
//                              and its depth-weighted threshold)
//   residuals           N      residual and threshold per correspondence
//   inlier counter      1
//   chi                 1      orchestration: invokes and suppresses the other groups
// so 16N + 15 neurons in the paper's layout, 13N + 15 factored, N more with the depths.
//
// Synapses (sender -> receivers; "data" marks a weight that is the problem's data, which a chip
// stores once per weight slice):
//   z_i -> its relays: the 12 theta'_{i,*} (paper) or its 3 s (factored)
//   theta_d -> theta'_{*,d} (paper) or s[*, d / 4] (factored, data X~); -> lambda (Pi);
//             -> every row (data A_i); theta_8..11 -> every depth (data X~)
//   paper: theta'_{i,e} -> every theta_d (data: sigma' = alpha Q'_i, a dense 12 x 12 block)
//   factored: s_a -> the two c_b, b != a; c_a -> the two t_b, b != a (data u, v, except the
//             exact +-1 of s_1 -> c_0, s_0 -> c_1, c_1 -> t_0, c_0 -> t_1); t_a -> the four
//             theta of row a (data alpha X~)
//   lambda -> every theta (Sigma')
//   the two rows of i -> residual i; depth i -> residual i; residual i -> the counter
//   chi -> every other neuron
// The counter only drives the host, which polls it. In all: 211N + 38 synapses (paper) or
// 79N + 38 (factored) at one weight slice, 5N more with the depths.
// The v2 network (options.h) has the same neurons and one more synapse per z_i, z_i -> chi (its
// k-winners-take-all count, sampling.h); its gradient steps do not use lambda (network.h), which
// only takes ||theta||^2 at an install.
#pragma once

#include <array>
#include <cstdint>
#include <span>
#include <string>

#include "neuropnp/options.h"

namespace neuropose::neuropnp {

// The 12 entries of the camera matrix P that theta holds.
inline constexpr int kPoseParameters = 12;

// How the pose-generation synapse sigma' is laid out.
enum class SynapseLayout {
  // The paper's: 12N gated theta' neurons and sigma' = alpha [Q'_1 ... Q'_N], each 12 x 12 block
  // a weight matrix of its own.
  kPaperDense,
  // Beyond the paper: 9N relays per N with u, v and X~ as the weights (network.h says why).
  kFactored,
};

enum class GroupId {
  kSampling,
  kTheta,
  kPoseRelays,
  kLambda,
  kRows,
  kDepths,
  kResiduals,
  kCounter,
  kChi,
};
inline constexpr int kGroupCount = 9;

struct NeuronGroup {
  GroupId id = GroupId::kSampling;
  const char* name = "";
  int begin = 0;  // index of its first neuron; neurons are numbered group after group
  int size = 0;   // 0 for a group this network does not have (the depths, without them)
  int end() const { return begin + size; }
  bool Holds(int neuron) const { return neuron >= begin && neuron < end(); }
};

// Neurons per layer of the paper's eq. "scaling" (the work model's unit of activity).
struct NeuronCounts {
  int sampling = 0;
  int pose_generation = 0;  // theta, the relays, lambda
  int verification = 0;     // rows, depths, residuals, counter
  int orchestration = 0;
  int total() const { return sampling + pose_generation + verification + orchestration; }
};

// Synapses a phase of the schedule uses: every one counts one synaptic operation per message;
// the `data` ones are stored (and read) once per weight slice on a chip.
struct SynapseUse {
  int64_t synapses = 0;
  int64_t data = 0;
  SynapseUse& operator+=(const SynapseUse& other) {
    synapses += other.synapses;
    data += other.data;
    return *this;
  }
};

class Topology {
 public:
  // N >= 1 correspondences. The depths exist with Verification::kReprojection.
  Topology(int correspondences, SynapseLayout layout, Verification verification,
           NetworkVersion network = NetworkVersion::kPaper);

  // Neurons of a network this size, without building it (for capacity checks on huge N):
  // PerCorrespondenceNeurons(...) * N + kFixedNeurons.
  static constexpr int kFixedNeurons = kPoseParameters + 3;  // theta, lambda, counter, chi
  static int PerCorrespondenceNeurons(SynapseLayout layout, Verification verification);
  static int64_t NeuronCount(int64_t correspondences, SynapseLayout layout,
                             Verification verification);

  int correspondences() const { return n_; }
  SynapseLayout layout() const { return layout_; }
  NetworkVersion network() const { return network_; }
  bool has_depths() const { return group(GroupId::kDepths).size > 0; }
  // 12 theta' or 9 relays (s, c, t) per correspondence.
  int relays_per_correspondence() const;
  // Synaptic hops, hence time steps, of one gradient step: theta -> theta' -> theta (2), or
  // theta -> s -> c -> t -> theta (4).
  int hops_per_gradient_step() const;

  // Every group, in placement order, empty ones included.
  std::span<const NeuronGroup> groups() const { return groups_; }
  const NeuronGroup& group(GroupId id) const { return groups_[static_cast<size_t>(id)]; }
  const NeuronGroup& GroupOf(int neuron) const;
  int neurons() const { return groups_.back().end(); }
  NeuronCounts counts() const;
  // E.g. "theta[0]", "theta'[3,7]", "s[2,1]", "chi".
  std::string NeuronName(int neuron) const;

  // Calls receive(target, data) for every synapse out of `sender` (the list in the header
  // comment). Cost: the sender's fan-out.
  template <typename Receive>
  void ForEachTarget(int sender, Receive&& receive) const;

  // What each phase of the schedule sends, counted from ForEachTarget at construction.
  // One gradient step: the part every step sends, and what each open gate adds.
  SynapseUse gradient_step_always() const { return gradient_always_; }
  SynapseUse gradient_step_per_gate() const { return gradient_per_gate_; }
  // A sampling neuron that fires, into its relays.
  SynapseUse sampling_per_gate() const { return sampling_per_gate_; }
  // Verification: theta into the rows and depths, and those into the residuals (the counter's
  // input, one per inlier, comes on top).
  SynapseUse verification_always() const { return verification_always_; }

 private:
  template <typename Receive>
  void ForEachFactoredTarget(int sender, Receive&& receive) const;
  // Sums the synapses out of the senders in [begin, end) whose target lies in one of `into`.
  SynapseUse CountFrom(int begin, int end, std::initializer_list<GroupId> into) const;

  int n_;
  SynapseLayout layout_;
  NetworkVersion network_;
  std::array<NeuronGroup, kGroupCount> groups_;
  SynapseUse gradient_always_, gradient_per_gate_, sampling_per_gate_, verification_always_;
};

template <typename Receive>
void Topology::ForEachTarget(int s, Receive&& receive) const {
  const NeuronGroup& theta = group(GroupId::kTheta);
  const NeuronGroup& relays = group(GroupId::kPoseRelays);
  const int lambda = group(GroupId::kLambda).begin;
  const int rows = group(GroupId::kRows).begin;
  const NeuronGroup& depths = group(GroupId::kDepths);
  const int residuals = group(GroupId::kResiduals).begin;
  const int counter = group(GroupId::kCounter).begin;
  const int chi = group(GroupId::kChi).begin;
  const bool factored = layout_ == SynapseLayout::kFactored;
  if (s < theta.begin) {  // z_i opens its relays
    const int count = factored ? 3 : kPoseParameters;
    for (int r = 0; r < count; ++r)
      receive(relays.begin + relays_per_correspondence() * s + r, false);
    if (network_ == NetworkVersion::kV2) receive(chi, false);
  } else if (theta.Holds(s)) {
    const int d = s - theta.begin;
    if (factored) {
      for (int i = 0; i < n_; ++i) receive(relays.begin + 9 * i + d / 4, true);
    } else {
      for (int i = 0; i < n_; ++i) receive(relays.begin + kPoseParameters * i + d, false);
    }
    receive(lambda, false);
    for (int r = 0; r < 2 * n_; ++r) receive(rows + r, true);
    if (d >= 8 && depths.size > 0) {  // P's third row (theta_8..11) meets X~ in the depths
      for (int i = 0; i < n_; ++i) receive(depths.begin + i, true);
    }
  } else if (relays.Holds(s)) {
    if (factored) {
      ForEachFactoredTarget(s, receive);
    } else {
      for (int d = 0; d < kPoseParameters; ++d) receive(theta.begin + d, true);
    }
  } else if (s == lambda) {  // Sigma'
    for (int d = 0; d < kPoseParameters; ++d) receive(theta.begin + d, false);
  } else if (s < depths.begin) {  // the rows of correspondence i -> its residual
    receive(residuals + (s - rows) / 2, false);
  } else if (depths.Holds(s)) {
    receive(residuals + (s - depths.begin), false);
  } else if (s < counter) {
    receive(counter, false);
  } else if (s == chi) {
    for (int t = 0; t < chi; ++t) receive(t, false);
  }
}

template <typename Receive>
void Topology::ForEachFactoredTarget(int s, Receive&& receive) const {
  const NeuronGroup& relays = group(GroupId::kPoseRelays);
  const int i = (s - relays.begin) / 9, j = (s - relays.begin) % 9;
  const int base = relays.begin + 9 * i;
  if (j < 6) {  // s_a -> c_b and c_a -> t_b for b != a; a + b == 1 is an exact +-1
    const int next = j < 3 ? 3 : 6, a = j % 3;
    for (int b = 0; b < 3; ++b) {
      if (b != a) receive(base + next + b, a + b != 1);
    }
    return;
  }
  const int theta = group(GroupId::kTheta).begin;
  for (int c = 0; c < 4; ++c) receive(theta + 4 * (j - 6) + c, true);
}

}  // namespace neuropose::neuropnp
