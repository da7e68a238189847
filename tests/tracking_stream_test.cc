// Tracked streams (SolveOptions.track) against a real neuroposed on loopback: frames of one
// moving object are tracked, bad frames get in-band errors and the stream goes on, two
// streams' tracks never touch, and event stacks are tracked too.
#include <fstream>
#include <sstream>
#include <thread>
#include <vector>

#include <nlohmann/json.hpp>

#include "absl/strings/str_cat.h"
#include "eval/tracking_sequence.h"
#include "geometry/metrics.h"
#include "neuropose/client.h"
#include "tests/daemon_harness.h"
#include "tests/temp_path.h"
#include "tests/test_spose_model.h"

namespace neuropose::client {
namespace {

using namespace test_support;

Problem ProblemOf(const eval::SequenceFrame& frame) {
  const geometry::PnPProblem& p = frame.instance.problem;
  return {.id = p.id,
          .K = p.camera.K,
          .points3d = p.points3d,
          .points2d = p.points2d,
          .threshold_px = p.threshold_px,
          .t_us = frame.t_us};
}

std::unique_ptr<Client> ConnectTo(const Daemon& daemon) {
  absl::StatusOr<std::unique_ptr<Client>> client = Client::Connect(
      {.address = daemon.address(), .deadline = std::chrono::milliseconds(Scaled(60000))});
  EXPECT_TRUE(client.ok()) << client.status();
  return client.ok() ? *std::move(client) : nullptr;
}

// Sends `problems` on a tracked stream of `backend`, each once the last is answered (a robot
// at camera rate, whose solves are faster than its frames come), and returns every answer.
std::vector<Result> RunStream(Client& client, const std::string& backend,
                              const std::vector<Problem>& problems, bool track = true) {
  absl::StatusOr<std::unique_ptr<PoseStream>> stream =
      client.OpenStream({.solve = {.backend = backend, .seed = 1, .track = track}});
  EXPECT_TRUE(stream.ok()) << stream.status();
  if (!stream.ok()) return {};
  std::vector<Result> answers;
  for (const Problem& problem : problems) {
    EXPECT_TRUE((*stream)->Send(problem).ok());
    std::optional<Result> answer = (*stream)->Read();
    EXPECT_TRUE(answer.has_value());
    if (!answer) break;
    answers.push_back(*std::move(answer));
  }
  EXPECT_TRUE((*stream)->CloseSend().ok());
  EXPECT_FALSE((*stream)->Read().has_value());
  EXPECT_TRUE((*stream)->Finish().ok());
  return answers;
}

int CountState(const std::vector<Result>& answers, v1::TrackState state) {
  int n = 0;
  for (const Result& answer : answers) n += answer.track == state;
  return n;
}

TEST(TrackingStreamTest, TracksOneObjectOnEveryKindOfBackend) {
  auto daemon = StartDaemon(TestConfig());
  ASSERT_NE(daemon, nullptr);
  auto client = ConnectTo(*daemon);
  const std::vector<eval::SequenceFrame> frames = eval::SmoothSequence({.duration_s = 1.0}, 41);
  std::vector<Problem> problems;
  for (const eval::SequenceFrame& frame : frames) problems.push_back(ProblemOf(frame));
  for (const std::string backend : {"cpu", "opencv-epnp"}) {
    const std::vector<Result> answers = RunStream(*client, backend, problems);
    ASSERT_EQ(answers.size(), frames.size()) << backend;
    EXPECT_EQ(answers.front().track, v1::ACQUIRED) << backend;
    EXPECT_GE(CountState(answers, v1::TRACKING), static_cast<int>(0.8 * frames.size())) << backend;
    for (size_t k = 0; k < answers.size(); ++k) {
      ASSERT_TRUE(answers[k].status.ok()) << backend << " " << k << ": " << answers[k].status;
      EXPECT_LT(geometry::RotationErrorDeg(answers[k].rotation, frames[k].instance.truth.R), 2.0)
          << backend << " frame " << k;
      if (answers[k].track == v1::TRACKING) {
        EXPECT_EQ(answers[k].hypotheses, 1);
      }
      ASSERT_TRUE(answers[k].covariance.has_value());
      EXPECT_GT(answers[k].confidence, 0);
      EXPECT_LE(answers[k].confidence, 1);
    }
  }
  // Without track the stream is as before: no track state.
  const std::vector<Result> plain = RunStream(*client, "opencv-epnp", problems, false);
  ASSERT_EQ(plain.size(), frames.size());
  EXPECT_EQ(CountState(plain, v1::TRACK_STATE_UNSPECIFIED), static_cast<int>(frames.size()));
}

// Frames sent at once, to a pool of 2 workers, are solved one after another from the track
// as frames sent in lockstep are: the same states and the same poses, frame by frame.
TEST(TrackingStreamTest, FramesSentAtOnceAreTrackedAsInLockstep) {
  DaemonConfig config = TestConfig();
  config.backends = {{.name = "cpu", .workers = 2, .settings = "v2"}};
  auto daemon = StartDaemon(config);
  ASSERT_NE(daemon, nullptr);
  auto client = ConnectTo(*daemon);
  const std::vector<eval::SequenceFrame> frames = eval::SmoothSequence({.duration_s = 0.6}, 45);
  std::vector<Problem> problems;
  for (const eval::SequenceFrame& frame : frames) problems.push_back(ProblemOf(frame));
  const std::vector<Result> lockstep = RunStream(*client, "cpu", problems);

  absl::StatusOr<std::unique_ptr<PoseStream>> stream =
      client->OpenStream({.solve = {.backend = "cpu", .seed = 1, .track = true}});
  ASSERT_TRUE(stream.ok()) << stream.status();
  std::thread sender([&] {
    for (const Problem& problem : problems) EXPECT_TRUE((*stream)->Send(problem).ok());
    EXPECT_TRUE((*stream)->CloseSend().ok());
  });
  std::vector<Result> at_once;
  while (std::optional<Result> answer = (*stream)->Read()) at_once.push_back(*std::move(answer));
  sender.join();
  EXPECT_TRUE((*stream)->Finish().ok());
  ASSERT_EQ(lockstep.size(), problems.size());
  ASSERT_EQ(at_once.size(), problems.size());
  for (size_t k = 0; k < problems.size(); ++k) {
    ASSERT_TRUE(at_once[k].status.ok()) << k << ": " << at_once[k].status;
    EXPECT_EQ(at_once[k].track, lockstep[k].track) << "frame " << k;
    EXPECT_EQ(at_once[k].hypotheses, lockstep[k].hypotheses) << "frame " << k;
    EXPECT_LT(geometry::RotationErrorDeg(at_once[k].rotation, lockstep[k].rotation), 1e-9)
        << "frame " << k;
  }
  EXPECT_GE(CountState(at_once, v1::TRACKING), static_cast<int>(0.8 * problems.size()));
}

TEST(TrackingStreamTest, BadFramesGetInBandErrorsAndTheTrackGoesOn) {
  auto daemon = StartDaemon(TestConfig());
  ASSERT_NE(daemon, nullptr);
  auto client = ConnectTo(*daemon);
  const std::vector<eval::SequenceFrame> frames = eval::SmoothSequence({.duration_s = 0.5}, 43);
  const std::vector<eval::SequenceFrame> other = eval::SmoothSequence({.duration_s = 0.5}, 44);
  std::vector<Problem> problems;
  for (int k = 0; k < 4; ++k) problems.push_back(ProblemOf(frames[k]));
  Problem back = ProblemOf(frames[4]);
  back.t_us = frames[1].t_us;  // time went back
  Problem untimed = ProblemOf(frames[4]);
  untimed.t_us.reset();
  Problem another_object = ProblemOf(other[4]);
  problems.insert(problems.end(), {back, untimed, another_object});
  for (size_t k = 4; k < frames.size(); ++k) problems.push_back(ProblemOf(frames[k]));

  const std::vector<Result> answers = RunStream(*client, "opencv-epnp", problems);
  ASSERT_EQ(answers.size(), problems.size());
  EXPECT_EQ(answers[4].status.code(), absl::StatusCode::kInvalidArgument);
  EXPECT_NE(answers[4].status.message().find("does not follow"), absl::string_view::npos);
  EXPECT_EQ(answers[5].status.code(), absl::StatusCode::kInvalidArgument);
  EXPECT_NE(answers[5].status.message().find("t_us"), absl::string_view::npos);
  EXPECT_EQ(answers[6].status.code(), absl::StatusCode::kFailedPrecondition);
  EXPECT_NE(answers[6].status.message().find("tracked object"), absl::string_view::npos);
  for (size_t k = 7; k < answers.size(); ++k) {
    EXPECT_TRUE(answers[k].status.ok()) << k << ": " << answers[k].status;
    EXPECT_EQ(answers[k].track, v1::TRACKING) << k;
  }

  // An untracked frame on a tracked stream, and tracking asked of SolvePnP.
  absl::StatusOr<std::unique_ptr<PoseStream>> stream =
      client->OpenStream({.solve = {.backend = "opencv-epnp", .track = true}});
  ASSERT_TRUE(stream.ok());
  ASSERT_TRUE((*stream)->Send(ProblemOf(frames[0])).ok());
  v1::PoseFrame untracked;
  *untracked.mutable_request() = ToRequest(ProblemOf(frames[1]), {.backend = "opencv-epnp"});
  ASSERT_TRUE((*stream)->Send(untracked).ok());
  ASSERT_TRUE((*stream)->CloseSend().ok());
  std::optional<Result> first = (*stream)->Read();
  std::optional<Result> second = (*stream)->Read();
  ASSERT_TRUE(first && second);
  EXPECT_TRUE(first->status.ok());
  EXPECT_EQ(second->status.code(), absl::StatusCode::kFailedPrecondition);
  EXPECT_TRUE((*stream)->Finish().ok());
  absl::StatusOr<Result> unary =
      client->Solve(ProblemOf(frames[0]), {.backend = "opencv-epnp", .track = true});
  EXPECT_EQ(unary.status().code(), absl::StatusCode::kInvalidArgument);
  EXPECT_NE(unary.status().message().find("StreamPoses"), absl::string_view::npos);
}

TEST(TrackingStreamTest, TwoStreamsTracksNeverTouch) {
  DaemonConfig config = TestConfig();
  config.backends = {{.name = "opencv-epnp", .workers = 2}};
  auto daemon = StartDaemon(config);
  ASSERT_NE(daemon, nullptr);
  auto client = ConnectTo(*daemon);
  const std::vector<eval::SequenceFrame> a = eval::SmoothSequence({.duration_s = 1.0}, 51);
  const std::vector<eval::SequenceFrame> b =
      eval::SmoothSequence({.duration_s = 1.0, .turn_deg_per_s = 60}, 52);
  std::vector<Problem> pa, pb;
  for (const auto& frame : a) pa.push_back(ProblemOf(frame));
  for (const auto& frame : b) pb.push_back(ProblemOf(frame));
  std::vector<Result> ra, rb;
  std::thread other([&] { rb = RunStream(*client, "opencv-epnp", pb); });
  ra = RunStream(*client, "opencv-epnp", pa);
  other.join();
  ASSERT_EQ(ra.size(), a.size());
  ASSERT_EQ(rb.size(), b.size());
  for (const auto& [answers, frames] : {std::pair{&ra, &a}, std::pair{&rb, &b}}) {
    EXPECT_GE(CountState(*answers, v1::TRACKING), static_cast<int>(0.8 * frames->size()));
    for (size_t k = 0; k < answers->size(); ++k) {
      ASSERT_TRUE((*answers)[k].status.ok()) << (*answers)[k].status;
      EXPECT_LT(geometry::RotationErrorDeg((*answers)[k].rotation, (*frames)[k].instance.truth.R),
                2.0);
    }
  }
}

TEST(TrackingStreamTest, EventStacksAreTracked) {
  const std::string models = ProcessTempPath("tracking_stream_test_models");
  std::filesystem::remove_all(models);
  WriteTestModel(models);
  DaemonConfig config = TestConfig();
  config.models_dir = models;
  auto daemon = StartDaemon(config);
  ASSERT_NE(daemon, nullptr);
  auto client = ConnectTo(*daemon);
  std::vector<Event> events;
  for (const events::CdEvent& e : SceneEvents()) {
    events.push_back({.t_us = e.t_us, .x = e.x, .y = e.y, .on = e.polarity != 0});
  }
  // The scene again after a second without events: the stacks between are empty, and the
  // track hears of them after the stacks before them, which are still being solved.
  const int64_t gap_us = events.back().t_us - events.front().t_us + 1'000'000;
  const size_t scene_events = events.size();
  for (size_t i = 0; i < scene_events; ++i) {
    Event again = events[i];
    again.t_us += gap_us;
    events.push_back(again);
  }
  auto stream =
      *client->OpenStream({.solve = {.backend = "cpu", .track = true}, .model = "testnet"});
  std::thread writer([&] {
    EXPECT_TRUE(stream->SendEvents(events).ok());
    EXPECT_TRUE(stream->CloseSend().ok());
  });
  std::vector<Result> answers;
  while (std::optional<Result> answer = stream->Read()) answers.push_back(*std::move(answer));
  writer.join();
  EXPECT_TRUE(stream->Finish().ok());
  ASSERT_FALSE(answers.empty());
  int empty = 0;
  for (const Result& answer : answers) {
    // The test model is untrained: what matters is that every stack says where its pose
    // came from, and that only a stack without a pose is LOST.
    EXPECT_NE(answer.track, v1::TRACK_STATE_UNSPECIFIED);
    EXPECT_EQ(answer.track == v1::LOST, !answer.status.ok()) << answer.status;
    empty += answer.status.message().find("had no events") != absl::string_view::npos;
  }
  EXPECT_GE(empty, 1) << "the second without events gave no empty stack";
  std::filesystem::remove_all(models);
}

// The JSON Lines of a sequence as `neuropose solve` and `stream` read them, with "t_us".
std::string SequenceLines(const std::vector<eval::SequenceFrame>& frames) {
  std::string out;
  for (const eval::SequenceFrame& frame : frames) {
    const geometry::PnPProblem& p = frame.instance.problem;
    nlohmann::json points2d = nlohmann::json::array(), points3d = nlohmann::json::array();
    for (const auto& x : p.points2d) points2d.push_back({x.x(), x.y()});
    for (const auto& X : p.points3d) points3d.push_back({X.x(), X.y(), X.z()});
    const Eigen::Matrix3d& K = p.camera.K;
    nlohmann::json line = {
        {"id", p.id},
        {"K",
         {{K(0, 0), K(0, 1), K(0, 2)}, {K(1, 0), K(1, 1), K(1, 2)}, {K(2, 0), K(2, 1), K(2, 2)}}},
        {"points2d", points2d},
        {"points3d", points3d},
        {"threshold", p.threshold_px},
        {"t_us", frame.t_us}};
    out += line.dump() + "\n";
  }
  return out;
}

std::vector<nlohmann::json> JsonLines(const std::string& out) {
  std::vector<nlohmann::json> lines;
  std::istringstream in(out);
  for (std::string line; std::getline(in, line);) {
    if (!line.empty()) lines.push_back(nlohmann::json::parse(line));
  }
  return lines;
}

// The contract of `neuropose stream --track` (issue 16) and its offline twin `solve --track`.
TEST(TrackingStreamTest, CliLinesCarryTrackHypothesesConfidenceAndCovariance) {
  auto daemon = StartDaemon(TestConfig());
  ASSERT_NE(daemon, nullptr);
  const std::vector<eval::SequenceFrame> frames = eval::SmoothSequence({.duration_s = 0.5}, 61);
  const std::string input = ProcessTempPath("tracking_cli_input.jsonl");
  std::ofstream(input) << SequenceLines(frames);
  {
    // A frame whose time is not an integer, with a good problem otherwise.
    nlohmann::json bad = nlohmann::json::parse(SequenceLines({frames.back()}));
    bad["t_us"] = 1.5;
    bad["id"] = "bad-time";
    std::ofstream(input, std::ios::app) << bad.dump() << "\n";
  }
  for (const std::string& command :
       {absl::StrCat("stream --server ", daemon->address(), " --backend opencv-epnp"),
        std::string("solve --backend opencv-epnp")}) {
    const CommandRun run =
        RunCommand(absl::StrCat(NEUROPOSE_CLI, " ", command, " --track --input ", input));
    EXPECT_EQ(run.exit_code, 3) << command << ": the last line is malformed";
    // The stream prints its refusal of the malformed line when it is refused, among the
    // answers: the answers themselves come in order.
    std::vector<nlohmann::json> lines, refused;
    for (nlohmann::json& line : JsonLines(run.out)) {
      (line.contains("track") ? lines : refused).push_back(std::move(line));
    }
    ASSERT_EQ(lines.size(), frames.size()) << command << "\n" << run.out;
    ASSERT_EQ(refused.size(), 1u) << command;
    EXPECT_NE(refused[0].value("error", "").find("t_us"), std::string::npos) << refused[0];
    int tracking = 0;
    for (size_t k = 0; k < frames.size(); ++k) {
      const nlohmann::json& line = lines[k];
      ASSERT_TRUE(line.value("ok", false)) << line.dump();
      EXPECT_EQ(line.value("id", ""), frames[k].instance.problem.id);
      const std::string track = line.value("track", "");
      if (k == 0) {
        EXPECT_EQ(track, "ACQUIRED") << command;
      }
      EXPECT_TRUE(track == "ACQUIRED" || track == "TRACKING") << line.dump();
      tracking += track == "TRACKING";
      EXPECT_TRUE(line.contains("hypotheses"));
      EXPECT_GE(line.value("confidence", -1.0), 0);
      EXPECT_LE(line.value("confidence", 2.0), 1);
      ASSERT_TRUE(line.contains("covariance"));
      EXPECT_EQ(line["covariance"].size(), 6u);
    }
    EXPECT_GE(tracking, static_cast<int>(0.8 * frames.size())) << command;
  }
  std::filesystem::remove(input);
}

}  // namespace
}  // namespace neuropose::client
