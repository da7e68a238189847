#include "backends/loihi2/loihi2_options.h"

namespace neuropose::backends::loihi2 {

neuropnp::NeuroPnPOptions Loihi2PaperOptions(const HardwareProfile& profile) {
  const PaperSettings& paper = profile.neuropnp;
  neuropnp::NeuroPnPOptions options;
  options.norm = paper.norm;
  options.inverse_iterations = paper.inverse_iterations;
  options.gradient_steps = paper.gradient_steps;
  options.hypotheses = paper.hypotheses;
  options.alpha = paper.alpha;
  options.beta = paper.beta;
  options.expected_sample_size = paper.expected_sample_size;
  return options;
}

}  // namespace neuropose::backends::loihi2
