#include "backends/registry.h"

#include "absl/strings/str_cat.h"
#include "absl/strings/str_join.h"
#include "backends/cpu/cpu_backend.h"
#include "backends/loihi2/loihi2_backend.h"
#include "backends/opencv/opencv_ransac_backend.h"
#include "backends/opengv/opengv_backend.h"

namespace neuropose::backends {

std::vector<std::string> BackendNames() {
  return {"cpu", "loihi2", "opencv-epnp", "opencv-lm", "opencv-p3p", "opencv-usac", "opengv"};
}

bool IsNetworkBackend(std::string_view name) { return name == "cpu" || name == "loihi2"; }

absl::StatusOr<std::unique_ptr<PoseBackend>> MakeBackend(std::string_view name,
                                                         const BackendConfig& config) {
  if (name == "cpu") {
    neuropnp::NeuroPnPOptions options = config.neuropnp;
    options.refine_with_epnp = config.refine_with_epnp;
    return std::make_unique<cpu::CpuBackend>(options);
  }
  if (name == "loihi2") {
    neuropnp::NeuroPnPOptions options = config.loihi2;
    options.refine_with_epnp = config.refine_with_epnp;
    return std::make_unique<loihi2::Loihi2Backend>(options, loihi2::DefaultLoihi2Profile(),
                                                   config.loihi2_layout, config.loihi2_lanes);
  }
  const opencv::RansacSettings settings{.iterations = config.ransac_iterations,
                                        .confidence = config.ransac_confidence,
                                        .refine_with_epnp = config.refine_with_epnp};
  if (name == "opencv-epnp") {
    return std::make_unique<opencv::OpencvRansacBackend>(opencv::MinimalSolver::kEpnp, settings);
  }
  if (name == "opencv-lm") {
    return std::make_unique<opencv::OpencvRansacBackend>(opencv::MinimalSolver::kIterativeLm,
                                                         settings);
  }
  if (name == "opencv-p3p") {
    return std::make_unique<opencv::OpencvRansacBackend>(opencv::MinimalSolver::kP3p, settings);
  }
  if (name == "opencv-usac") {
    return std::make_unique<opencv::OpencvRansacBackend>(opencv::MinimalSolver::kUsacMagsac,
                                                         settings);
  }
  if (name == "opengv") {
    return std::make_unique<opengv::OpengvBackend>(
        opengv::OpengvSettings{.iterations = config.ransac_iterations,
                               .confidence = config.ransac_confidence,
                               .refine = config.refine_with_epnp});
  }
  return absl::InvalidArgumentError(absl::StrCat(
      "unknown backend '", std::string(name), "'; known: ", absl::StrJoin(BackendNames(), ", ")));
}

}  // namespace neuropose::backends
