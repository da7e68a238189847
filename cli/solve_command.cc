// neuropose solve: JSON Lines problems in, one JSON line per problem out, in order.
#include <fstream>
#include <iostream>
#include <optional>
#include <string>

#include "absl/flags/declare.h"
#include "absl/flags/flag.h"
#include "backends/tracked_solve.h"
#include "cli/backend_flags.h"
#include "cli/commands.h"
#include "cli/problem_json.h"
#include "io/line_reader.h"
#include "tracking/pose_tracker.h"

ABSL_FLAG(std::string, backend, "cpu", "Backend: cpu, loihi2, opencv-epnp or opencv-lm");
ABSL_FLAG(uint64_t, seed, 0, "Seed of the hypothesis sampling; same seed, same result");
ABSL_FLAG(double, threshold, 8.0, "Inlier threshold in pixels for lines without \"threshold\"");
ABSL_FLAG(std::string, input, "", "Read problems from this file instead of stdin");
ABSL_FLAG(bool, track, false,
          "stream (and offline solve): track one object across the lines, solving each from the "
          "pose predicted for its \"t_us\" first; lines add \"track\"");
ABSL_DECLARE_FLAG(std::string, server);

namespace neuropose::cli {
namespace {

// An offline track, as a tracked stream of the daemon keeps it (server/pose_service.cc).
struct Track {
  tracking::PoseTracker tracker;
  tracking::TrackedFrameChecks checks;
};

// One line of `solve --track`: printed, with "track"; false when it has no pose.
bool SolveTracked(const backends::PoseBackend& backend, const nlohmann::json& doc,
                  const absl::StatusOr<geometry::PnPProblem>& problem, uint64_t seed,
                  Track& track) {
  const nlohmann::json id = IdOf(doc);
  absl::StatusOr<std::optional<int64_t>> t_us = FrameTimeOf(doc);
  absl::Status admitted = !problem.ok() ? problem.status() : t_us.status();
  if (admitted.ok()) admitted = track.checks.Check(problem->points3d, *t_us);
  if (!admitted.ok()) {
    std::cout << ErrorToJson(id, admitted).dump() << "\n";  // refused: the track is untouched
    return false;
  }
  const backends::TrackedSolve solved =
      backends::SolveTracked(backend, track.tracker, *problem, seed, *t_us);
  const absl::StatusOr<backends::SolveResult>& result = solved.result;
  nlohmann::json line = result.ok() ? ResultToJson(id, *result) : ErrorToJson(id, result.status());
  line["track"] = std::string(tracking::TrackStateName(solved.state));
  if (!result.ok()) line["confidence"] = 0.0;
  std::cout << line.dump() << "\n";
  return result.ok();
}

}  // namespace

int RunSolve(const std::vector<std::string>& args) {
  if (!args.empty()) {
    std::cerr << "neuropose solve: unexpected argument '" << args.front() << "'\n";
    return kExitUsage;
  }
  if (!absl::GetFlag(FLAGS_server).empty()) return RunRemoteSolve();
  absl::StatusOr<backends::BackendConfig> config = BackendConfigFromFlags("v2");
  if (!config.ok()) {
    std::cerr << "neuropose solve: " << config.status().message() << "\n";
    return kExitUsage;
  }
  absl::StatusOr<std::unique_ptr<backends::PoseBackend>> backend =
      backends::MakeBackend(absl::GetFlag(FLAGS_backend), *config);
  if (!backend.ok()) {
    std::cerr << "neuropose solve: " << backend.status().message() << "\n";
    return kExitUsage;
  }
  const std::string input_path = absl::GetFlag(FLAGS_input);
  std::unique_ptr<std::ifstream> file;
  if (!input_path.empty()) {
    absl::StatusOr<std::unique_ptr<std::ifstream>> opened = io::OpenInputFile(input_path);
    if (!opened.ok()) {
      std::cerr << "neuropose solve: " << opened.status().message() << "\n";
      return kExitUsage;
    }
    file = *std::move(opened);
  }
  io::LineReader lines(input_path.empty() ? std::cin : *file);
  const double threshold = absl::GetFlag(FLAGS_threshold);
  const uint64_t seed = absl::GetFlag(FLAGS_seed);
  std::optional<Track> track;
  if (absl::GetFlag(FLAGS_track)) track.emplace();
  int failures = 0;
  std::string line;
  while (lines.Next(line)) {
    if (line.find_first_not_of(" \t\r") == std::string::npos) continue;
    const nlohmann::json doc = ParseLine(line);
    const nlohmann::json id = IdOf(doc);
    absl::StatusOr<geometry::PnPProblem> problem = ParseProblem(doc, threshold);
    if (!track) {
      absl::StatusOr<backends::SolveResult> result =
          problem.ok() ? (*backend)->Solve(*problem, seed) : problem.status();
      if (result.ok()) {
        std::cout << ResultToJson(id, *result).dump() << "\n";
      } else {
        ++failures;
        std::cout << ErrorToJson(id, result.status()).dump() << "\n";
      }
    } else if (!SolveTracked(**backend, doc, problem, seed, *track)) {
      ++failures;
    }
    std::cout.flush();
  }
  if (!lines.status().ok()) {
    std::cerr << "neuropose solve: " << lines.status().message() << "\n";
    return kExitUsage;
  }
  return failures == 0 ? kExitOk : kExitSomeFailed;
}

}  // namespace neuropose::cli
