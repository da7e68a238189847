#include "backends/registry.h"

#include "absl/strings/str_cat.h"
#include "absl/strings/str_join.h"
#include "backends/cpu/cpu_backend.h"
#include "backends/host_meters.h"
#include "backends/loihi2/loihi2_backend.h"
#include "backends/opencv/opencv_ransac_backend.h"
#include "backends/opengv/opengv_backend.h"
#include "geometry/epnp_refinement.h"

namespace neuropose::backends {
namespace {

// The stages every backend's result goes through, the same for all: the optional ML polish,
// then the pose's uncertainty (geometry/pose_covariance.h), after the backend's own timing.
class WithFinalStages final : public PoseBackend {
 public:
  WithFinalStages(std::unique_ptr<PoseBackend> backend, bool polish)
      : backend_(std::move(backend)), polish_(polish) {}
  std::string_view name() const override { return backend_->name(); }
  absl::StatusOr<SolveResult> Solve(const geometry::PnPProblem& problem,
                                    uint64_t seed) const override {
    return Finished(problem, backend_->Solve(problem, seed));
  }
  absl::StatusOr<SolveResult> SolveUntil(const geometry::PnPProblem& problem, uint64_t seed,
                                         const neuropnp::StopCondition& stop) const override {
    return Finished(problem, backend_->SolveUntil(problem, seed, stop));
  }
  absl::StatusOr<SolveResult> SolveFromGuess(const geometry::PnPProblem& problem, uint64_t seed,
                                             const neuropnp::StopCondition& stop,
                                             const geometry::PoseGuess& guess) const override {
    return Finished(problem, backend_->SolveFromGuess(problem, seed, stop, guess));
  }

 private:
  absl::StatusOr<SolveResult> Finished(const geometry::PnPProblem& problem,
                                       absl::StatusOr<SolveResult> result) const {
    if (!result.ok()) return result;
    if (polish_) {
      const Stopwatch stopwatch;
      absl::StatusOr<geometry::Pose> polished =
          geometry::RefineWithLm(problem, result->inliers, result->pose);
      if (polished.ok()) result->pose = *polished;
      result->compute_ms += stopwatch.ElapsedMs();
    }
    absl::StatusOr<geometry::PoseUncertainty> uncertainty =
        geometry::EstimatePoseUncertainty(problem, result->pose, result->inliers);
    if (uncertainty.ok()) result->uncertainty = *uncertainty;
    return result;
  }

  std::unique_ptr<PoseBackend> backend_;
  bool polish_;
};

absl::StatusOr<std::unique_ptr<PoseBackend>> MakeBareBackend(std::string_view name,
                                                             const BackendConfig& config);

}  // namespace

std::vector<std::string> BackendNames() {
  return {"cpu", "loihi2", "opencv-epnp", "opencv-lm", "opencv-p3p", "opencv-usac", "opengv"};
}

bool IsNetworkBackend(std::string_view name) { return name == "cpu" || name == "loihi2"; }

absl::StatusOr<std::unique_ptr<PoseBackend>> MakeBackend(std::string_view name,
                                                         const BackendConfig& config) {
  absl::StatusOr<std::unique_ptr<PoseBackend>> backend = MakeBareBackend(name, config);
  if (!backend.ok()) return backend.status();
  return std::make_unique<WithFinalStages>(*std::move(backend), config.polish_pose);
}

namespace {

absl::StatusOr<std::unique_ptr<PoseBackend>> MakeBareBackend(std::string_view name,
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

}  // namespace
}  // namespace neuropose::backends
