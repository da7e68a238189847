// The NeuroPnP hyper-parameters of the paper's Loihi 2 run, from a hardware profile's
// "neuropnp" section (backends/loihi2/profiles/loihi2.json).
#pragma once

#include "backends/loihi2/hardware_profile.h"
#include "neuropnp/options.h"

namespace neuropose::backends::loihi2 {

// The paper's Loihi settings (sec. "Hyperparameter settings"): M 10, K 10, G 50, L 100,
// alpha 0.005, beta 0.1, sampling 6 of N on average. Everything else keeps the defaults of
// neuropnp::NeuroPnPOptions (every beyond-paper option off, the EPnP refinement on). The
// fixed-point exponents alpha_exp and beta_exp live in profile.datapath.
neuropnp::NeuroPnPOptions Loihi2PaperOptions(
    const HardwareProfile& profile = DefaultLoihi2Profile());

// The v2 network (neuropnp::V2Options) at the profile's M and alpha: alpha sets the scale of the
// pose-generation weights, and each hypothesis' step is a gain on it (loihi2_executor.h); the
// halting tolerance fits the datapath's resolution.
neuropnp::NeuroPnPOptions Loihi2V2Options(const HardwareProfile& profile = DefaultLoihi2Profile());

}  // namespace neuropose::backends::loihi2
