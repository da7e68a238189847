// How the pose-generation synapse sigma' is laid out on the chip; the executor and the chip
// mapping must agree on it.
#pragma once

namespace neuropose::backends::loihi2 {

enum class SynapseLayout {
  // The paper's: 12N gated theta' neurons and sigma' = alpha [Q'_1 ... Q'_N], each 12x12 block
  // quantized on its own. 16N + 15 neurons.
  kPaperDense,
  // Beyond the paper (neuropnp/network.h): 9N relay neurons per N computing s = Theta X~,
  // c = [x]_x s, t = [x]_x^T c, with u, v and X~ as the weights, quantized once. 13N + 15 neurons.
  kFactored,
};

}  // namespace neuropose::backends::loihi2
