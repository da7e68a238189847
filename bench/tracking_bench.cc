// tracking_bench [SEQUENCES]: tracking against independent solves on the same frames (issue 16's
// tracking target). Held-out smooth sequences (eval/tracking_sequence.h: N 25 of a 1 m cube
// at ≈ 4 m, f 800 px, 1 px noise, 30% outliers, 3 px threshold, turning 30°/s ± 50% for 3 s)
// at 30 and 200 frames/s; for each backend, the median compute time per frame of both ways,
// their ratio, the mean rotation error and the share of frames tracked. One thread, in
// process: the backends' time, not the daemon's. Not a Google Benchmark: it reports ratios
// across whole sequences.
#include <algorithm>
#include <cstdio>
#include <cstdlib>
#include <memory>
#include <optional>
#include <string>
#include <vector>

#include "backends/registry.h"
#include "backends/tracked_solve.h"
#include "eval/tracking_sequence.h"
#include "geometry/metrics.h"
#include "tracking/pose_tracker.h"

namespace {

using namespace neuropose;

struct Tally {
  std::vector<double> compute_ms;
  double rotation_error_sum = 0;
  int posed = 0, tracked = 0, frames = 0;
  void Add(const absl::StatusOr<backends::SolveResult>& result, const geometry::Pose& truth) {
    ++frames;
    if (!result.ok()) return;
    compute_ms.push_back(result->compute_ms);
    rotation_error_sum += geometry::RotationErrorDeg(result->pose.R, truth.R);
    ++posed;
    tracked += result->from_guess;
  }
  double Median() {
    if (compute_ms.empty()) return 0;
    std::nth_element(compute_ms.begin(), compute_ms.begin() + compute_ms.size() / 2,
                     compute_ms.end());
    return compute_ms[compute_ms.size() / 2];
  }
  double MeanError() const { return posed ? rotation_error_sum / posed : 0; }
};

}  // namespace

int main(int argc, char** argv) {
  const int sequences = argc > 1 ? std::max(1, std::atoi(argv[1])) : 5;
  backends::BackendConfig config;
  config.neuropnp = neuropnp::V2Options();  // the daemon's cpu default
  std::printf(
      "backend      fps  frames  independent_p50_ms  tracked_p50_ms  speedup  "
      "independent_rot_deg  tracked_rot_deg  tracked_share  answered_ind/trk\n");
  for (const std::string backend_name :
       {"cpu", "loihi2", "opencv-epnp", "opencv-p3p", "opencv-usac", "opengv"}) {
    std::unique_ptr<backends::PoseBackend> backend = *backends::MakeBackend(backend_name, config);
    for (const double fps : {30.0, 200.0}) {
      Tally independent, tracked;
      for (int s = 0; s < sequences; ++s) {
        // Seeds 9000 and up: none of the tests' sequences.
        const std::vector<eval::SequenceFrame> frames =
            eval::SmoothSequence({.frames_per_s = fps}, 9000 + static_cast<uint64_t>(s));
        tracking::PoseTracker tracker;
        for (const eval::SequenceFrame& frame : frames) {
          const geometry::PnPProblem& problem = frame.instance.problem;
          independent.Add(backend->Solve(problem, 1), frame.instance.truth);
          tracked.Add(backends::SolveTracked(*backend, tracker, problem, 1, frame.t_us).result,
                      frame.instance.truth);
        }
      }
      const double independent_ms = independent.Median(), tracked_ms = tracked.Median();
      std::printf("%-12s %4.0f  %6d  %18.3f  %14.3f  %6.1fx  %19.3f  %15.3f  %12.1f%%  %d/%d\n",
                  backend_name.c_str(), fps, tracked.frames, independent_ms, tracked_ms,
                  tracked_ms > 0 ? independent_ms / tracked_ms : 0.0, independent.MeanError(),
                  tracked.MeanError(), 100.0 * tracked.tracked / std::max(1, tracked.frames),
                  independent.posed, tracked.posed);
      std::fflush(stdout);
    }
  }
  return 0;
}
