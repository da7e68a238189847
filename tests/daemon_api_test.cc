// neuroposed end to end, its API (answers, errors, listings, metrics): a real daemon on an
// ephemeral loopback port, real gRPC clients (tests/daemon_harness.h).
#include "tests/daemon_harness.h"

namespace neuropose::server {
namespace {

using namespace test_support;

TEST(DaemonApiTest, UnaryRoundTripOnEachBackend) {
  auto daemon = StartDaemon(TestConfig());
  ASSERT_NE(daemon, nullptr);
  auto stub = StubFor(*daemon);
  const std::vector<Frame> frames = SceneFrames(1, "");
  for (const std::string backend : {"cpu", "loihi2", "opencv-epnp", "any", ""}) {
    v1::SolveRequest request = frames[0].request;
    request.mutable_options()->set_backend(backend);
    v1::PoseResult result;
    const grpc::Status status = Solve(*stub, request, &result);
    ASSERT_TRUE(status.ok()) << backend << ": " << status.error_message();
    EXPECT_EQ(result.id(), "frame-0");
    EXPECT_EQ(result.status().code(), 0);
    if (backend == "cpu" || backend == "loihi2" || backend == "opencv-epnp") {
      EXPECT_EQ(result.backend(), backend);
    }
    const geometry::Pose pose = PoseOf(result);
    EXPECT_LT(geometry::RotationErrorDeg(pose.R, frames[0].truth.R), 15.0) << backend;
    ExpectSameAsInProcess(request, result);
    const Eigen::Quaterniond q(result.pose().quaternion().w(), result.pose().quaternion().x(),
                               result.pose().quaternion().y(), result.pose().quaternion().z());
    EXPECT_LT((q.toRotationMatrix() - pose.R).norm(), 1e-9);
    EXPECT_GE(result.inliers_size(), 6);
    EXPECT_GT(result.timing().compute_ms(), 0);
    EXPECT_GE(result.timing().total_ms(), result.timing().compute_ms());
    EXPECT_EQ(result.energy().source(), "modeled");
    EXPECT_GT(result.energy().joules(), 0);
    if (result.backend() == "loihi2") {
      EXPECT_GT(result.figures().chip().time_steps(), 0u);
      EXPECT_GT(result.figures().chip().cores(), 0u);
      EXPECT_GT(result.figures().chip().problems_per_chip(), 0u);
      EXPECT_GE(result.figures().chip().jobs_on_chip(), 1u);
      EXPECT_NE(result.energy().detail().find("profile"), std::string::npos);
    }
    if (result.backend() == "cpu") {
      EXPECT_GT(result.figures().network().neurons(), 0u);
      EXPECT_GT(result.figures().network().gradient_steps(), 0u);
    }
  }
}

TEST(DaemonApiTest, RequestsNameTheNetwork) {
  auto daemon = StartDaemon(TestConfig());
  ASSERT_NE(daemon, nullptr);
  auto stub = StubFor(*daemon);
  const std::vector<Frame> frames = SceneFrames(1, "");
  std::map<std::string, uint64_t> steps;
  for (const std::string network : {"paper", "v2", ""}) {
    v1::SolveRequest request = frames[0].request;
    request.mutable_options()->set_backend("cpu");
    request.mutable_options()->set_network(network);
    v1::PoseResult result;
    ASSERT_TRUE(Solve(*stub, request, &result).ok()) << network;
    ASSERT_EQ(result.status().code(), 0) << network << ": " << result.status().message();
    ExpectSameAsInProcess(request, result);
    steps[network] = result.figures().network().gradient_steps();
  }
  // The pool's own network is v2; the paper's takes far more gradient steps.
  EXPECT_EQ(steps[""], steps["v2"]);
  EXPECT_GT(steps["paper"], 10 * steps["v2"]);
  const auto status_of = [&](const std::string& backend, const std::string& network) {
    v1::SolveRequest request = frames[0].request;
    request.mutable_options()->set_backend(backend);
    request.mutable_options()->set_network(network);
    v1::PoseResult result;
    const grpc::Status status = Solve(*stub, request, &result);
    return status.ok()
               ? std::make_pair(result.status().code(), result.status().message())
               : std::make_pair(static_cast<int>(status.error_code()), status.error_message());
  };
  auto [code, message] = status_of("loihi2", "v2");
  EXPECT_EQ(code, 0) << message;
  std::tie(code, message) = status_of("cpu", "v3");
  EXPECT_EQ(code, grpc::StatusCode::INVALID_ARGUMENT) << message;
  EXPECT_NE(message.find("options.network: unknown network 'v3'"), std::string::npos) << message;
  std::tie(code, message) = status_of("opencv-epnp", "paper");
  EXPECT_EQ(code, grpc::StatusCode::INVALID_ARGUMENT) << message;
  EXPECT_NE(message.find("runs no network"), std::string::npos) << message;
  // A prior per point reaches the solver; one of the wrong length is refused naming it.
  v1::SolveRequest weighted = frames[0].request;
  weighted.mutable_options()->set_backend("cpu");
  const int n = weighted.correspondences().points2d_size() / 2;
  for (int i = 0; i < n; ++i) weighted.mutable_correspondences()->add_weights(1.0 + i % 3);
  v1::PoseResult result;
  ASSERT_TRUE(Solve(*stub, weighted, &result).ok());
  EXPECT_EQ(result.status().code(), 0) << result.status().message();
  weighted.mutable_correspondences()->add_weights(1.0);
  const grpc::Status refused = Solve(*stub, weighted, &result);
  EXPECT_EQ(refused.error_code(), grpc::StatusCode::INVALID_ARGUMENT);
  EXPECT_NE(refused.error_message().find("weights has"), std::string::npos)
      << refused.error_message();
}

TEST(DaemonApiTest, ListBackendsHealthAndReflection) {
  auto daemon = StartDaemon(TestConfig());
  ASSERT_NE(daemon, nullptr);
  auto channel = grpc::CreateChannel(daemon->address(), grpc::InsecureChannelCredentials());
  auto stub = PoseService::NewStub(channel);
  {
    grpc::ClientContext context;
    SetDeadline(context);
    v1::ListBackendsResponse response;
    ASSERT_TRUE(stub->ListBackends(&context, {}, &response).ok());
    std::set<std::string> names;
    for (const auto& info : response.backends()) {
      names.insert(info.name());
      EXPECT_EQ(info.state(), v1::BackendInfo::SERVING);
      EXPECT_GE(info.capacity(), 1u);
    }
    EXPECT_EQ(names, (std::set<std::string>{"cpu", "loihi2", "opencv-epnp"}));
  }
  auto health = grpc::health::v1::Health::NewStub(channel);
  for (const std::string service : {"", "neuropose.v1.PoseService"}) {
    grpc::ClientContext context;
    SetDeadline(context);
    grpc::health::v1::HealthCheckRequest request;
    request.set_service(service);
    grpc::health::v1::HealthCheckResponse response;
    ASSERT_TRUE(health->Check(&context, request, &response).ok());
    EXPECT_EQ(response.status(), grpc::health::v1::HealthCheckResponse::SERVING);
  }
  // Server reflection (v1alpha in gRPC 1.51), asked on the wire: ServerReflectionRequest
  // {list_services: ""} is field 7, length 0.
  grpc::GenericStub generic(channel);
  grpc::ClientContext context;
  SetDeadline(context);
  grpc::CompletionQueue cq;
  auto call = generic.PrepareCall(
      &context, "/grpc.reflection.v1alpha.ServerReflection/ServerReflectionInfo", &cq);
  void* tag = nullptr;
  bool ok = false;
  call->StartCall(reinterpret_cast<void*>(1));
  ASSERT_TRUE(cq.Next(&tag, &ok) && ok);
  const char request_bytes[] = {0x3a, 0x00};
  grpc::Slice slice(request_bytes, sizeof request_bytes);
  grpc::ByteBuffer request(&slice, 1);
  call->Write(request, reinterpret_cast<void*>(2));
  ASSERT_TRUE(cq.Next(&tag, &ok) && ok);
  grpc::ByteBuffer response;
  call->Read(&response, reinterpret_cast<void*>(3));
  ASSERT_TRUE(cq.Next(&tag, &ok) && ok);
  std::vector<grpc::Slice> slices;
  ASSERT_TRUE(response.Dump(&slices).ok());
  std::string bytes;
  for (const auto& s : slices) bytes.append(reinterpret_cast<const char*>(s.begin()), s.size());
  EXPECT_NE(bytes.find("neuropose.v1.PoseService"), std::string::npos);
  EXPECT_NE(bytes.find("grpc.health.v1.Health"), std::string::npos);
  context.TryCancel();
  grpc::Status finish_status;
  call->Finish(&finish_status, reinterpret_cast<void*>(4));
  while (cq.Next(&tag, &ok)) {
    if (tag == reinterpret_cast<void*>(4)) break;
  }
  cq.Shutdown();
  while (cq.Next(&tag, &ok)) {
  }
}

TEST(DaemonApiTest, BadRequestsGetInvalidArgumentNamingTheField) {
  DaemonConfig config = TestConfig();
  config.max_points = 100;
  auto daemon = StartDaemon(config);
  ASSERT_NE(daemon, nullptr);
  auto stub = StubFor(*daemon);
  const v1::SolveRequest good = SceneFrames(1, "opencv-epnp")[0].request;
  struct Case {
    std::string name;
    std::function<void(v1::SolveRequest&)> spoil;
    std::string expected;
    grpc::StatusCode code = grpc::StatusCode::INVALID_ARGUMENT;
  };
  const std::vector<Case> cases = {
      {"no input", [](auto& r) { r.clear_correspondences(); }, "no input"},
      {"K size",
       [](auto& r) { r.mutable_correspondences()->mutable_camera()->mutable_k()->RemoveLast(); },
       "camera.k"},
      {"odd 2D", [](auto& r) { r.mutable_correspondences()->add_points2d(1); }, "points2d"},
      {"mismatch",
       [](auto& r) {
         auto* c = r.mutable_correspondences();
         c->add_points2d(1);
         c->add_points2d(2);
       },
       "points3d"},
      {"nan", [](auto& r) { r.mutable_correspondences()->set_points3d(0, std::nan("")); },
       "finite"},
      {"threshold", [](auto& r) { r.mutable_correspondences()->set_threshold_px(-1); },
       "threshold_px"},
      {"too many",
       [](auto& r) {
         auto* c = r.mutable_correspondences();
         for (int i = 0; i < 100; ++i) {
           c->add_points2d(i);
           c->add_points2d(i);
           c->add_points3d(i);
           c->add_points3d(i * 0.5);
           c->add_points3d(1 + i);
         }
       },
       "limit of 100"},
      {"backend", [](auto& r) { r.mutable_options()->set_backend("gpu"); }, "unknown backend"},
      {"priority", [](auto& r) { r.mutable_options()->set_priority(9); }, "priority"},
      {"id", [](auto& r) { r.set_id(std::string(300, 'x')); }, "id"},
      {"too few",
       [](auto& r) {
         auto* c = r.mutable_correspondences();
         c->mutable_points2d()->Truncate(8);
         c->mutable_points3d()->Truncate(12);
       },
       "correspondences"},
  };
  for (const Case& c : cases) {
    v1::SolveRequest request = good;
    c.spoil(request);
    v1::PoseResult result;
    const grpc::Status status = Solve(*stub, request, &result);
    EXPECT_EQ(status.error_code(), c.code) << c.name << ": " << status.error_message();
    EXPECT_NE(status.error_message().find(c.expected), std::string::npos)
        << c.name << ": " << status.error_message();
  }
  // The daemon is unharmed.
  v1::PoseResult result;
  EXPECT_TRUE(Solve(*stub, good, &result).ok());
}

TEST(DaemonApiTest, OversizedMessageIsRejected) {
  DaemonConfig config = TestConfig();
  config.max_message_bytes = 4096;
  auto daemon = StartDaemon(config);
  ASSERT_NE(daemon, nullptr);
  auto stub = StubFor(*daemon);
  v1::SolveRequest request = SceneFrames(1, "opencv-epnp")[0].request;
  request.set_id("big");
  for (int i = 0; i < 1000; ++i) request.mutable_correspondences()->add_points2d(i);
  v1::PoseResult result;
  EXPECT_EQ(Solve(*stub, request, &result).error_code(), grpc::StatusCode::RESOURCE_EXHAUSTED);
}

TEST(DaemonApiTest, StreamAnswersInOrderWithInBandErrors) {
  auto daemon = StartDaemon(TestConfig());
  ASSERT_NE(daemon, nullptr);
  auto stub = StubFor(*daemon);
  std::vector<Frame> frames = SceneFrames(24, "any");
  grpc::ClientContext context;
  SetDeadline(context, 60000);
  auto stream = stub->StreamPoses(&context);
  std::thread writer([&] {
    uint64_t sequence = 100;
    for (int i = 0; i < static_cast<int>(frames.size()); ++i) {
      v1::PoseFrame frame;
      frame.set_sequence(i == 12 ? 50 : ++sequence);  // frame 12 goes backwards
      *frame.mutable_request() = frames[i].request;
      if (i == 7) frame.mutable_request()->mutable_correspondences()->add_points2d(0);
      if (i == 9) frame.mutable_request()->mutable_options()->set_backend("nope");
      ASSERT_TRUE(stream->Write(frame));
    }
    stream->WritesDone();
  });
  std::vector<v1::PoseResult> results;
  v1::PoseResult result;
  while (stream->Read(&result)) results.push_back(result);
  writer.join();
  ASSERT_TRUE(stream->Finish().ok());
  ASSERT_EQ(results.size(), frames.size());
  for (int i = 0; i < static_cast<int>(results.size()); ++i) {
    EXPECT_EQ(results[i].id(), "frame-" + std::to_string(i));
    if (i == 7 || i == 9 || i == 12) {
      EXPECT_EQ(results[i].status().code(), grpc::StatusCode::INVALID_ARGUMENT) << i;
      EXPECT_FALSE(results[i].status().message().empty());
    } else {
      EXPECT_EQ(results[i].status().code(), 0) << i << results[i].status().message();
      ExpectSameAsInProcess(frames[i].request, results[i]);
    }
  }
  EXPECT_EQ(results[0].sequence(), 101u);
  EXPECT_EQ(results[12].sequence(), 50u);
}

// A stream that waits for each answer (a camera's pace) gets its frames solved on the RPC's
// own thread once the pool has a run time: the same answers, in order, without a hand-off.
TEST(DaemonApiTest, PacedStreamFramesRunInlineWithTheSameAnswers) {
  DaemonConfig config = TestConfig();
  config.metrics_listen = "127.0.0.1:0";
  config.inline_max_ms = 1000;  // whatever this machine's speed
  auto daemon = StartDaemon(config);
  ASSERT_NE(daemon, nullptr);
  auto stub = StubFor(*daemon);
  const std::vector<Frame> frames = SceneFrames(8, "opencv-epnp");
  grpc::ClientContext context;
  SetDeadline(context, 60000);
  auto stream = stub->StreamPoses(&context);
  for (int i = 0; i < static_cast<int>(frames.size()); ++i) {
    v1::PoseFrame frame;
    frame.set_sequence(i + 1);
    *frame.mutable_request() = frames[i].request;
    ASSERT_TRUE(stream->Write(frame));
    v1::PoseResult result;
    ASSERT_TRUE(stream->Read(&result));
    EXPECT_EQ(result.sequence(), static_cast<uint64_t>(i + 1));
    EXPECT_EQ(result.id(), "frame-" + std::to_string(i));
    ASSERT_EQ(result.status().code(), 0) << result.status().message();
    ExpectSameAsInProcess(frames[i].request, result);
    std::this_thread::sleep_for(std::chrono::milliseconds(5));  // the next camera frame
  }
  stream->WritesDone();
  ASSERT_TRUE(stream->Finish().ok());
  const std::string text = HttpGet("http://" + daemon->metrics_address() + "/metrics");
  // The first frame, before the pool had a run time, went through the queue.
  EXPECT_NE(text.find(R"(neuropose_inline_jobs_total{backend="opencv-epnp"} 7)"), std::string::npos)
      << text;
  EXPECT_NE(
      text.find(R"(neuropose_requests_total{backend="opencv-epnp",code="OK",rpc="StreamPoses"} 8)"),
      std::string::npos);
}

TEST(DaemonMetricsTest, CountsRequestsByBackendAndStatusWithoutClientIds) {
  DaemonConfig config = TestConfig();
  config.metrics_listen = "127.0.0.1:0";
  // Whatever this machine's speed: the first solve, with no run time yet, is queued; the next
  // two run inline (a worker is free, nothing waits).
  config.inline_max_ms = 1000;
  auto daemon = StartDaemon(config);
  ASSERT_NE(daemon, nullptr);
  ASSERT_FALSE(daemon->metrics_address().empty());
  auto stub = StubFor(*daemon);
  v1::SolveRequest request = SceneFrames(1, "opencv-epnp")[0].request;
  for (int i = 0; i < 3; ++i) {
    v1::PoseResult result;
    ASSERT_TRUE(Solve(*stub, request, &result, "robot-secret-name").ok());
  }
  request.mutable_correspondences()->add_points2d(1);
  v1::PoseResult result;
  EXPECT_FALSE(Solve(*stub, request, &result, "robot-secret-name").ok());
  for (int i = 0; i < 2; ++i) {
    grpc::ClientContext context;
    v1::ListBackendsResponse backends;
    ASSERT_TRUE(stub->ListBackends(&context, {}, &backends).ok());
  }
  grpc::ClientContext models_context;
  v1::ListModelsResponse models;
  ASSERT_TRUE(stub->ListModels(&models_context, {}, &models).ok());
  const std::string text = HttpGet("http://" + daemon->metrics_address() + "/metrics");
  ASSERT_FALSE(text.empty()) << "no answer from " << daemon->metrics_address();
  EXPECT_NE(
      text.find(R"(neuropose_requests_total{backend="opencv-epnp",code="OK",rpc="SolvePnP"} 3)"),
      std::string::npos)
      << text;
  EXPECT_NE(
      text.find(
          R"(neuropose_requests_total{backend="none",code="INVALID_ARGUMENT",rpc="SolvePnP"} 1)"),
      std::string::npos);
  // Listings are unary calls too.
  EXPECT_NE(text.find(R"(neuropose_requests_total{backend="none",code="OK",rpc="ListBackends"} 2)"),
            std::string::npos)
      << text;
  EXPECT_NE(text.find(R"(neuropose_requests_total{backend="none",code="OK",rpc="ListModels"} 1)"),
            std::string::npos);
  EXPECT_NE(text.find(R"(neuropose_compute_seconds_count{backend="opencv-epnp"} 3)"),
            std::string::npos);
  EXPECT_NE(text.find(R"(neuropose_inline_jobs_total{backend="opencv-epnp"} 2)"), std::string::npos)
      << text;
  EXPECT_NE(text.find(R"(neuropose_energy_joules_total{backend="opencv-epnp",source="modeled"})"),
            std::string::npos);
  EXPECT_NE(text.find(R"(neuropose_backend_capacity{backend="cpu"} 2)"), std::string::npos);
  EXPECT_NE(text.find(R"(neuropose_queue_depth{backend="any"} 0)"), std::string::npos);
  EXPECT_NE(text.find("neuropose_active_streams 0"), std::string::npos);
  EXPECT_NE(text.find(R"(neuropose_inlier_ratio_count{backend="opencv-epnp"} 3)"),
            std::string::npos);
  EXPECT_EQ(text.find("robot-secret-name"), std::string::npos) << "a client id became a label";
}

}  // namespace
}  // namespace neuropose::server

namespace neuropose::server {
namespace {

using namespace test_support;

// A pool with "polish" answers the maximum-likelihood pose: the same as its backend made in
// process with the polish, and with the covariance that describes it.
TEST(DaemonApiPolishTest, PolishedPoolsAnswerTheInProcessPolishedPose) {
  DaemonConfig config = TestConfig();
  config.backends = {{.name = "cpu", .workers = 1, .settings = "v2", .polish = true},
                     {.name = "opencv-epnp", .workers = 1, .serves_any = false, .polish = true}};
  auto daemon = StartDaemon(config);
  ASSERT_NE(daemon, nullptr);
  auto stub = StubFor(*daemon);
  for (const std::string backend : {"cpu", "opencv-epnp"}) {
    const Frame frame = SceneFrames(1, backend)[0];
    v1::PoseResult result;
    ASSERT_TRUE(Solve(*stub, frame.request, &result).ok()) << backend;
    backends::BackendConfig in_process{.polish_pose = true};
    if (backend == "cpu") in_process.neuropnp = neuropnp::V2Options();
    auto local = *backends::MakeBackend(backend, in_process);
    const auto expected = *local->Solve(*ProblemFromRequest(frame.request, InputLimits{}),
                                        frame.request.options().seed());
    EXPECT_LT((expected.pose.R - PoseOf(result).R).norm(), 1e-12) << backend;
    EXPECT_LT((expected.pose.t - PoseOf(result).t).norm(), 1e-9) << backend;
    ASSERT_EQ(result.uncertainty().covariance_size(), 36) << backend;
    EXPECT_NEAR(result.uncertainty().covariance(0), expected.uncertainty->covariance(0, 0),
                1e-12 + 1e-9 * expected.uncertainty->covariance(0, 0));
  }
  EXPECT_FALSE(ParseDaemonConfig(R"({"backends": [{"name": "cpu", "polish": "yes"}]})").ok());
  EXPECT_TRUE(
      ParseDaemonConfig(R"({"backends": [{"name": "cpu", "polish": true}]})")->backends[0].polish);
}

}  // namespace
}  // namespace neuropose::server
