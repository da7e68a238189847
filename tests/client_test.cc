// The C++ client library (client/, <neuropose/client.h>) against a real neuroposed on loopback:
// poses, typed errors with the daemon's own words, streams in order, cancellation, listings,
// tokens and TLS.
#include "neuropose/client.h"

#include <google/protobuf/util/message_differencer.h>

#include "geometry/metrics.h"
#include "neuropose/version.h"
#include "tests/daemon_harness.h"
#include "tests/temp_path.h"
#include "tests/test_certificates.h"
#include "tests/test_spose_model.h"

namespace neuropose::client {
namespace {

using namespace test_support;

// The problem a wire request describes, as a robot would fill it in.
Problem ProblemOf(const v1::SolveRequest& request) {
  const v1::Correspondences& in = request.correspondences();
  Problem problem;
  problem.id = request.id();
  for (int r = 0; r < 3; ++r) {
    for (int c = 0; c < 3; ++c) problem.K(r, c) = in.camera().k(3 * r + c);
  }
  problem.distortion.assign(in.camera().distortion().begin(), in.camera().distortion().end());
  for (int i = 0; i + 1 < in.points2d_size(); i += 2) {
    problem.points2d.emplace_back(in.points2d(i), in.points2d(i + 1));
  }
  for (int i = 0; i + 2 < in.points3d_size(); i += 3) {
    problem.points3d.emplace_back(in.points3d(i), in.points3d(i + 1), in.points3d(i + 2));
  }
  problem.threshold_px = in.threshold_px();
  return problem;
}

std::unique_ptr<Client> ConnectTo(const std::string& address, ConnectOptions options = {}) {
  options.address = address;
  options.deadline = std::chrono::milliseconds(Scaled(30000));
  absl::StatusOr<std::unique_ptr<Client>> client = Client::Connect(options);
  EXPECT_TRUE(client.ok()) << client.status();
  return client.ok() ? *std::move(client) : nullptr;
}

TEST(ClientTest, SolvesAProblemWithPoseInliersAndEnergy) {
  auto daemon = StartDaemon(TestConfig());
  ASSERT_NE(daemon, nullptr);
  auto client = ConnectTo(daemon->address());
  for (const std::string backend : {"cpu", "loihi2", "opencv-epnp"}) {
    const Frame frame = SceneFrames(1, backend)[0];
    const Problem problem = ProblemOf(frame.request);
    // What the library sends is what the robot filled in.
    EXPECT_TRUE(google::protobuf::util::MessageDifferencer::Equals(
        ToRequest(problem, {.backend = backend, .seed = 1}).correspondences(),
        frame.request.correspondences()));
    const absl::StatusOr<Result> result = client->Solve(problem, {.backend = backend, .seed = 1});
    ASSERT_TRUE(result.ok()) << backend << ": " << result.status();
    EXPECT_EQ(result->backend, backend);
    EXPECT_EQ(result->id, "frame-0");
    EXPECT_LT(geometry::RotationErrorDeg(result->rotation, frame.truth.R), 5.0) << backend;
    EXPECT_LT(geometry::RelativeTranslationError(result->translation, frame.truth.t), 0.1)
        << backend;
    EXPECT_GE(result->inliers.size(), 6u);
    EXPECT_EQ(result->inliers.size(), static_cast<size_t>(result->message.inliers_size()));
    EXPECT_GT(result->energy.joules, 0);
    // Modeled on this machine (CPU time x a per-core power, or the chip model), and it says so.
    EXPECT_TRUE(result->energy.source == "modeled" || result->energy.source == "measured");
    EXPECT_FALSE(result->energy.detail.empty());
    EXPECT_GE(result->total_ms, result->compute_ms);
    ASSERT_TRUE(result->covariance.has_value()) << backend;
    EXPECT_GT(result->covariance->determinant(), 0) << backend;
    EXPECT_LT((*result->covariance - result->covariance->transpose()).norm(), 1e-12);
    EXPECT_GT(result->confidence, 0);
    EXPECT_LE(result->confidence, 1);
    // The same answer as the backend gives in process: the library adds nothing.
    ExpectSameAsInProcess(frame.request, result->message);
  }
}

// Each malformed request: the library refuses it unsent, with the code and message the daemon
// gives for the same bytes.
TEST(ClientTest, RefusesMalformedProblemsBeforeSendingInTheDaemonsWords) {
  auto daemon = StartDaemon(TestConfig());
  ASSERT_NE(daemon, nullptr);
  auto stub = StubFor(*daemon);
  auto client = ConnectTo(daemon->address());
  // Nothing listens here: a request that reached the network would fail UNAVAILABLE.
  auto nowhere = ConnectTo("127.0.0.1:1", {.retries = 0});
  const v1::SolveRequest good = SceneFrames(1, "cpu")[0].request;
  std::vector<std::pair<std::string, v1::SolveRequest>> bad;
  auto variant = [&](const std::string& what, auto&& change) {
    v1::SolveRequest request = good;
    change(request);
    bad.emplace_back(what, request);
  };
  variant("NaN pixel",
          [](v1::SolveRequest& r) { r.mutable_correspondences()->set_points2d(3, std::nan("")); });
  variant("odd pixels", [](v1::SolveRequest& r) {
    r.mutable_correspondences()->mutable_points2d()->RemoveLast();
  });
  variant("one 3D point fewer", [](v1::SolveRequest& r) {
    for (int i = 0; i < 3; ++i) r.mutable_correspondences()->mutable_points3d()->RemoveLast();
  });
  variant("five points", [](v1::SolveRequest& r) {
    auto& c = *r.mutable_correspondences();
    c.mutable_points2d()->Truncate(10);
    c.mutable_points3d()->Truncate(15);
  });
  variant("K of 8 values", [](v1::SolveRequest& r) {
    r.mutable_correspondences()->mutable_camera()->mutable_k()->RemoveLast();
  });
  variant("negative threshold",
          [](v1::SolveRequest& r) { r.mutable_correspondences()->set_threshold_px(-1); });
  variant("weights of the wrong length",
          [](v1::SolveRequest& r) { r.mutable_correspondences()->add_weights(1.0); });
  variant("collinear 3D points", [](v1::SolveRequest& r) {
    auto& p = *r.mutable_correspondences()->mutable_points3d();
    for (int i = 0; i < p.size(); i += 3) p.Set(i + 1, 0), p.Set(i + 2, 0);
  });
  variant("an id of 300 bytes", [](v1::SolveRequest& r) { r.set_id(std::string(300, 'x')); });
  for (const auto& [what, request] : bad) {
    v1::PoseResult ignored;
    const grpc::Status daemon_says = Solve(*stub, request, &ignored);
    ASSERT_EQ(daemon_says.error_code(), grpc::StatusCode::INVALID_ARGUMENT) << what;
    for (Client* c : {client.get(), nowhere.get()}) {
      const absl::StatusOr<Result> refused = c->Solve(request);
      ASSERT_FALSE(refused.ok()) << what;
      EXPECT_EQ(refused.status().code(), absl::StatusCode::kInvalidArgument) << what;
      EXPECT_EQ(std::string(refused.status().message()), daemon_says.error_message()) << what;
    }
  }
  // The Eigen-level call checks the same way.
  Problem nan_problem = ProblemOf(good);
  nan_problem.points3d[2].z() = std::numeric_limits<double>::infinity();
  EXPECT_EQ(nowhere->Solve(nan_problem).status().code(), absl::StatusCode::kInvalidArgument);
}

TEST(ClientTest, DaemonErrorsKeepTheirCodeAndMessage) {
  DaemonConfig config = TestConfig();
  config.tokens = {{.token = "robot-secret-0123456789", .client = "robot", .weight = 1}};
  auto daemon = StartDaemon(config);
  ASSERT_NE(daemon, nullptr);
  const Problem problem = ProblemOf(SceneFrames(1, "cpu")[0].request);
  auto anonymous = ConnectTo(daemon->address());
  const absl::StatusOr<Result> refused = anonymous->Solve(problem);
  EXPECT_EQ(refused.status().code(), absl::StatusCode::kUnauthenticated);
  EXPECT_FALSE(refused.status().message().empty());
  auto robot = ConnectTo(daemon->address(), {.token = "robot-secret-0123456789"});
  EXPECT_TRUE(robot->Solve(problem).ok());
  const absl::StatusOr<Result> unknown = robot->Solve(problem, {.backend = "abacus"});
  ASSERT_FALSE(unknown.ok());
  // What the daemon says of the same request, word for word.
  auto stub = StubFor(*daemon);
  grpc::ClientContext context;
  SetDeadline(context);
  context.AddMetadata("authorization", "Bearer robot-secret-0123456789");
  v1::PoseResult ignored;
  const grpc::Status daemon_says =
      stub->SolvePnP(&context, ToRequest(problem, {.backend = "abacus"}), &ignored);
  EXPECT_EQ(static_cast<int>(unknown.status().code()), daemon_says.error_code());
  EXPECT_EQ(std::string(unknown.status().message()), daemon_says.error_message());
  EXPECT_EQ(robot->Solve(problem, {.backend = "opencv-epnp", .network = "v2"}).status().code(),
            absl::StatusCode::kInvalidArgument);
  // A daemon that is not there.
  auto nowhere = ConnectTo("127.0.0.1:1", {.retries = 0});
  EXPECT_EQ(nowhere->Solve(problem).status().code(), absl::StatusCode::kUnavailable);
  EXPECT_EQ(nowhere->ListBackends().status().code(), absl::StatusCode::kUnavailable);
}

TEST(ClientTest, ConnectRefusesMalformedOptions) {
  const auto code = [](const ConnectOptions& options) {
    return Client::Connect(options).status().code();
  };
  constexpr auto kInvalid = absl::StatusCode::kInvalidArgument;
  EXPECT_EQ(code({}), kInvalid);
  EXPECT_EQ(code({.address = "127.0.0.1:0"}), kInvalid);
  EXPECT_EQ(code({.address = "127.0.0.1:99999"}), kInvalid);
  EXPECT_EQ(code({.address = "127.0.0.1:port"}), kInvalid);
  EXPECT_EQ(code({.address = "127.0.0.1:50051", .retries = 5}), kInvalid);
  EXPECT_EQ(code({.address = "127.0.0.1:50051", .deadline = std::chrono::milliseconds(0)}),
            kInvalid);
  EXPECT_EQ(code({.address = "127.0.0.1:50051", .tls_cert_chain_pem = "x"}), kInvalid);
  EXPECT_EQ(
      code({.address = "127.0.0.1:50051", .tls_root_certs_pem = "x", .tls_cert_chain_pem = "x"}),
      kInvalid);
  EXPECT_TRUE(Client::Connect({.address = "127.0.0.1:50051"}).ok());
  EXPECT_TRUE(Client::Connect({.address = "dns:///localhost:50051"}).ok());
}

TEST(ClientTest, StreamAnswersEveryFrameInOrderAndRefusesBadOnesUnsent) {
  auto daemon = StartDaemon(TestConfig());
  ASSERT_NE(daemon, nullptr);
  auto client = ConnectTo(daemon->address());
  absl::StatusOr<std::unique_ptr<PoseStream>> stream =
      client->OpenStream({.solve = {.backend = "opencv-epnp", .seed = 1}});
  ASSERT_TRUE(stream.ok()) << stream.status();
  const std::vector<Frame> frames = SceneFrames(12, "opencv-epnp");
  std::vector<uint64_t> sent;
  std::thread writer([&] {
    for (size_t i = 0; i < frames.size(); ++i) {
      Problem problem = ProblemOf(frames[i].request);
      if (i == 4) problem.points2d.pop_back();  // refused here; the stream goes on
      absl::StatusOr<uint64_t> sequence = (*stream)->Send(problem);
      EXPECT_EQ(sequence.ok(), i != 4) << i << ": " << sequence.status();
      if (sequence.ok()) sent.push_back(*sequence);
    }
    EXPECT_TRUE((*stream)->CloseSend().ok());
  });
  std::vector<Result> answers;
  while (std::optional<Result> answer = (*stream)->Read()) answers.push_back(*std::move(answer));
  writer.join();
  EXPECT_TRUE((*stream)->Finish().ok());
  ASSERT_EQ(answers.size(), 11u);
  for (size_t k = 0; k < answers.size(); ++k) {
    EXPECT_EQ(answers[k].sequence, k + 1);
    EXPECT_EQ(answers[k].sequence, sent[k]);
    const size_t frame = k < 4 ? k : k + 1;
    EXPECT_TRUE(answers[k].status.ok()) << answers[k].status;
    EXPECT_EQ(answers[k].id, frames[frame].request.id());
    EXPECT_LT(geometry::RotationErrorDeg(answers[k].rotation, frames[frame].truth.R), 5.0);
  }
  // Closed: sending again says so instead of blocking.
  EXPECT_EQ((*stream)->Send(ProblemOf(frames[0].request)).status().code(),
            absl::StatusCode::kFailedPrecondition);
}

TEST(ClientTest, StreamFrameErrorsComeInBandAndTheStreamGoesOn) {
  auto daemon = StartDaemon(TestConfig());
  ASSERT_NE(daemon, nullptr);
  auto client = ConnectTo(daemon->address());
  auto stream = *client->OpenStream({.solve = {.backend = "abacus"}});
  const Problem problem = ProblemOf(SceneFrames(1, "cpu")[0].request);
  ASSERT_TRUE(stream->Send(problem).ok());
  ASSERT_TRUE(stream->CloseSend().ok());
  std::optional<Result> answer = stream->Read();
  ASSERT_TRUE(answer.has_value());
  EXPECT_FALSE(answer->status.ok());
  EXPECT_NE(answer->status.message().find("abacus"), absl::string_view::npos) << answer->status;
  EXPECT_FALSE(stream->Read().has_value());
  EXPECT_TRUE(stream->Finish().ok());
}

TEST(ClientTest, CancelEndsAStreamFromAnotherThread) {
  auto daemon = StartDaemon(SlowCpuConfig());
  ASSERT_NE(daemon, nullptr);
  auto client = ConnectTo(daemon->address());
  auto stream = *client->OpenStream({.solve = {.backend = "cpu", .network = "paper"}});
  for (const Frame& frame : SceneFrames(6, "cpu")) {
    ASSERT_TRUE(stream->Send(ProblemOf(frame.request)).ok());
  }
  std::thread canceller([&] { stream->Cancel(); });
  int answered = 0;
  while (stream->Read().has_value()) ++answered;
  canceller.join();
  EXPECT_LE(answered, 6);  // the stream was never half-closed: only the cancel ended it
  EXPECT_EQ(stream->Finish().code(), absl::StatusCode::kCancelled);
  // The daemon is still there for others.
  EXPECT_TRUE(client->Solve(ProblemOf(SceneFrames(1, "cpu")[0].request), {.backend = "cpu"}).ok());
}

// Finish from the reading thread while another thread still sends: it waits for the Send in
// progress, half-closes, drops what was not read, and later Sends say the stream is closed.
TEST(ClientTest, FinishWhileAnotherThreadSendsIsSafe) {
  auto daemon = StartDaemon(TestConfig());
  ASSERT_NE(daemon, nullptr);
  auto client = ConnectTo(daemon->address());
  auto stream = *client->OpenStream({.solve = {.backend = "opencv-epnp"}});
  const std::vector<Frame> frames = SceneFrames(4, "opencv-epnp");
  std::atomic<int> refused{0};
  std::thread writer([&] {
    // Few enough that the daemon's answers fit the transport's windows unread: a Send blocked
    // by flow control would hold Finish up until the answers are read (client.h).
    for (int i = 0; i < 40; ++i) {
      if (!stream->Send(ProblemOf(frames[i % 4].request)).ok()) ++refused;
    }
  });
  for (int k = 0; k < 3; ++k) ASSERT_TRUE(stream->Read().has_value());
  EXPECT_TRUE(stream->Finish().ok());
  writer.join();
  EXPECT_FALSE(stream->Read().has_value());
  EXPECT_TRUE(stream->Finish().ok());  // the same status again
  EXPECT_EQ(stream->Send(ProblemOf(frames[0].request)).status().code(),
            absl::StatusCode::kFailedPrecondition);
}

TEST(ClientTest, EventStreamGivesAPosePerStack) {
  const std::string models = ProcessTempPath("client_test_models");
  std::filesystem::remove_all(models);
  WriteTestModel(models);
  DaemonConfig config = TestConfig();
  config.models_dir = models;
  auto daemon = StartDaemon(config);
  ASSERT_NE(daemon, nullptr);
  auto client = ConnectTo(daemon->address());
  const absl::StatusOr<v1::ListModelsResponse> listed = client->ListModels();
  ASSERT_TRUE(listed.ok()) << listed.status();
  ASSERT_EQ(listed->models_size(), 1);
  EXPECT_EQ(listed->models(0).name(), "testnet");
  std::vector<Event> events;
  for (const events::CdEvent& e : SceneEvents()) {
    events.push_back({.t_us = e.t_us, .x = e.x, .y = e.y, .on = e.polarity != 0});
  }
  auto stream = *client->OpenStream({.solve = {.backend = "cpu"}, .model = "testnet"});
  std::thread writer([&] {
    // In pieces, as a camera driver hands them over.
    for (size_t begin = 0; begin < events.size(); begin += 5000) {
      const size_t n = std::min<size_t>(5000, events.size() - begin);
      EXPECT_TRUE(stream->SendEvents(std::span(events).subspan(begin, n)).ok());
    }
    EXPECT_TRUE(stream->CloseSend().ok());
  });
  std::vector<Result> answers;
  while (std::optional<Result> answer = stream->Read()) answers.push_back(*std::move(answer));
  writer.join();
  EXPECT_TRUE(stream->Finish().ok());
  ASSERT_FALSE(answers.empty());
  for (size_t k = 0; k < answers.size(); ++k) {
    ASSERT_TRUE(answers[k].message.has_stack());
    EXPECT_EQ(answers[k].message.stack().index(), k);
    EXPECT_EQ(answers[k].message.stack().model(), "testnet");
  }
  std::filesystem::remove_all(models);
}

TEST(ClientTest, ListingsHealthAndVersion) {
  auto daemon = StartDaemon(TestConfig());
  ASSERT_NE(daemon, nullptr);
  auto client = ConnectTo(daemon->address());
  EXPECT_EQ(Version(), NEUROPOSE_VERSION);
  const absl::StatusOr<v1::ListBackendsResponse> backends = client->ListBackends();
  ASSERT_TRUE(backends.ok()) << backends.status();
  EXPECT_EQ(backends->server().version(), Version());
  EXPECT_GE(backends->backends_size(), 1);
  EXPECT_EQ(*client->Health(), ServingStatus::kServing);
  EXPECT_EQ(*client->Health("neuropose.v1.PoseService"), ServingStatus::kServing);
  EXPECT_EQ(client->Health("no.such.Service").status().code(), absl::StatusCode::kNotFound);
  EXPECT_EQ(ServingStatusName(ServingStatus::kNotServing), "NOT_SERVING");
}

TEST(ClientTest, TlsAndMutualTls) {
  Certificates certs;
  ASSERT_TRUE(certs.ok()) << "openssl could not make test certificates";
  DaemonConfig config = TestConfig();
  config.tls_cert_file = certs.path("server.pem");
  config.tls_key_file = certs.path("server.key");
  config.tls_client_ca_file = certs.path("ca.pem");
  config.require_client_cert = true;
  auto daemon = StartDaemon(config);
  ASSERT_NE(daemon, nullptr);
  const Problem problem = ProblemOf(SceneFrames(1, "opencv-epnp")[0].request);
  const SolveOptions epnp{.backend = "opencv-epnp"};
  auto without_cert = ConnectTo(daemon->address(), {.tls_root_certs_pem = certs.text("ca.pem")});
  EXPECT_FALSE(without_cert->Solve(problem, epnp).ok());
  auto with_cert = ConnectTo(daemon->address(), {.tls_root_certs_pem = certs.text("ca.pem"),
                                                 .tls_cert_chain_pem = certs.text("client.pem"),
                                                 .tls_private_key_pem = certs.text("client.key")});
  EXPECT_TRUE(with_cert->Solve(problem, epnp).ok());
  auto plaintext = ConnectTo(daemon->address(), {.retries = 0});
  EXPECT_EQ(plaintext->Solve(problem, epnp).status().code(), absl::StatusCode::kUnavailable);
}

}  // namespace
}  // namespace neuropose::client
