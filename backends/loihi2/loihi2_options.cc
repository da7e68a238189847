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

neuropnp::NeuroPnPOptions Loihi2V2Options(const HardwareProfile& profile) {
  neuropnp::NeuroPnPOptions options = neuropnp::V2Options();
  options.norm = profile.neuropnp.norm;
  options.alpha = profile.neuropnp.alpha;
  // The install's |p . p'| is held with 12 fraction bits of M^2 at M = 10 (2.4e-6 of it), so
  // the cpu's 1e-8 never passes; 1e-5 gave the same accuracy on eval loihi with 14% fewer time
  // steps (1e-4 lost accuracy).
  options.outer_tolerance = 1e-5;
  return options;
}

}  // namespace neuropose::backends::loihi2
