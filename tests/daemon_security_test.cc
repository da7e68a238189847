// neuroposed end to end, its security (tokens, TLS, the plaintext health port): a real daemon on an
// ephemeral loopback port, real gRPC clients (tests/daemon_harness.h).
#include "tests/daemon_harness.h"
#include "tests/test_certificates.h"

namespace neuropose::server {
namespace {

using namespace test_support;

TEST(DaemonSecurityTest, TokensMapToClientsAndPriorities) {
  DaemonConfig config = TestConfig();
  config.tokens = {
      {.token = "robot-a-secret-0123456789",
       .client = "robot-a",
       .priorities = {2, 3},
       .weight = 1},
      {.token = "operator-secret-0123456789", .client = "operator", .priorities = {}, .weight = 2}};
  auto daemon = StartDaemon(config);
  ASSERT_NE(daemon, nullptr);
  auto stub = StubFor(*daemon);
  v1::SolveRequest request = SceneFrames(1, "opencv-epnp")[0].request;
  auto call = [&](const std::string& authorization, int priority) {
    grpc::ClientContext context;
    SetDeadline(context);
    if (!authorization.empty()) context.AddMetadata("authorization", authorization);
    v1::SolveRequest r = request;
    r.mutable_options()->set_priority(priority);
    v1::PoseResult result;
    return stub->SolvePnP(&context, r, &result);
  };
  EXPECT_EQ(call("", 0).error_code(), grpc::StatusCode::UNAUTHENTICATED);
  EXPECT_EQ(call("Bearer wrong-token-000000000000", 0).error_code(),
            grpc::StatusCode::UNAUTHENTICATED);
  EXPECT_EQ(call("Basic robot-a-secret-0123456789", 0).error_code(),
            grpc::StatusCode::UNAUTHENTICATED);
  EXPECT_TRUE(call("Bearer robot-a-secret-0123456789", 0).ok());  // default level 2
  EXPECT_TRUE(call("Bearer robot-a-secret-0123456789", 3).ok());
  const grpc::Status denied = call("Bearer robot-a-secret-0123456789", 1);
  EXPECT_EQ(denied.error_code(), grpc::StatusCode::PERMISSION_DENIED);
  EXPECT_NE(denied.error_message().find("robot-a"), std::string::npos);
  EXPECT_TRUE(call("Bearer operator-secret-0123456789", 1).ok());
  {
    grpc::ClientContext context;
    SetDeadline(context);
    v1::ListBackendsResponse response;
    EXPECT_EQ(stub->ListBackends(&context, {}, &response).error_code(),
              grpc::StatusCode::UNAUTHENTICATED);
  }
  {
    grpc::ClientContext context;
    SetDeadline(context);
    auto stream = stub->StreamPoses(&context);
    v1::PoseResult result;
    EXPECT_FALSE(stream->Read(&result));
    EXPECT_EQ(stream->Finish().error_code(), grpc::StatusCode::UNAUTHENTICATED);
  }
}

grpc::Status SolveOver(const std::shared_ptr<grpc::ChannelCredentials>& credentials,
                       const Daemon& daemon) {
  auto stub = PoseService::NewStub(grpc::CreateChannel(daemon.address(), credentials));
  v1::PoseResult result;
  return Solve(*stub, SceneFrames(1, "opencv-epnp")[0].request, &result, "", 5000);
}

TEST(DaemonSecurityTest, TlsAndMutualTls) {
  Certificates certs;
  ASSERT_TRUE(certs.ok()) << "openssl could not make test certificates";
  DaemonConfig config = TestConfig();
  config.tls_cert_file = certs.path("server.pem");
  config.tls_key_file = certs.path("server.key");
  grpc::SslCredentialsOptions trusting;
  trusting.pem_root_certs = certs.text("ca.pem");
  {
    auto daemon = StartDaemon(config);
    ASSERT_NE(daemon, nullptr);
    EXPECT_TRUE(SolveOver(grpc::SslCredentials(trusting), *daemon).ok());
    EXPECT_FALSE(SolveOver(grpc::InsecureChannelCredentials(), *daemon).ok());
  }
  config.tls_client_ca_file = certs.path("ca.pem");
  config.require_client_cert = true;
  auto daemon = StartDaemon(config);
  ASSERT_NE(daemon, nullptr);
  EXPECT_FALSE(SolveOver(grpc::SslCredentials(trusting), *daemon).ok());
  grpc::SslCredentialsOptions with_cert = trusting;
  with_cert.pem_cert_chain = certs.text("client.pem");
  with_cert.pem_private_key = certs.text("client.key");
  EXPECT_TRUE(SolveOver(grpc::SslCredentials(with_cert), *daemon).ok());
  DaemonConfig missing = config;
  missing.tls_key_file = certs.path("absent.key");
  EXPECT_EQ(Daemon::Start(missing).status().code(), absl::StatusCode::kNotFound);
}

grpc::health::v1::HealthCheckResponse::ServingStatus HealthAt(const std::string& address,
                                                              const std::string& service) {
  auto stub = grpc::health::v1::Health::NewStub(
      grpc::CreateChannel(address, grpc::InsecureChannelCredentials()));
  grpc::ClientContext context;
  SetDeadline(context, 2000);
  grpc::health::v1::HealthCheckRequest request;
  request.set_service(service);
  grpc::health::v1::HealthCheckResponse response;
  if (!stub->Check(&context, request, &response).ok()) {
    return grpc::health::v1::HealthCheckResponse::UNKNOWN;
  }
  return response.status();
}

// The kubelet's grpc probe speaks plaintext only: a TLS daemon offers health on a second port.
TEST(DaemonSecurityTest, PlaintextHealthEndpointBesideTls) {
  Certificates certs;
  ASSERT_TRUE(certs.ok()) << "openssl could not make test certificates";
  DaemonConfig config = SlowCpuConfig();
  config.tls_cert_file = certs.path("server.pem");
  config.tls_key_file = certs.path("server.key");
  config.health_listen = "127.0.0.1:0";
  auto daemon = StartDaemon(config);
  ASSERT_NE(daemon, nullptr);
  ASSERT_FALSE(daemon->health_address().empty());
  using Health = grpc::health::v1::HealthCheckResponse;
  EXPECT_EQ(HealthAt(daemon->health_address(), ""), Health::SERVING);
  EXPECT_EQ(HealthAt(daemon->health_address(), "neuropose.v1.PoseService"), Health::SERVING);
  // Only health there: the pose service is not reachable without TLS.
  auto channel = grpc::CreateChannel(daemon->health_address(), grpc::InsecureChannelCredentials());
  v1::PoseResult result;
  const std::vector<Frame> frames = SceneFrames(1, "cpu");
  EXPECT_EQ(Solve(*PoseService::NewStub(channel), frames[0].request, &result, "x").error_code(),
            grpc::StatusCode::UNIMPLEMENTED);
  // A job keeps the drain busy; meanwhile the probe sees NOT_SERVING, not a closed port.
  grpc::SslCredentialsOptions trusting;
  trusting.pem_root_certs = certs.text("ca.pem");
  std::thread busy([&] {
    auto stub = PoseService::NewStub(
        grpc::CreateChannel(daemon->address(), grpc::SslCredentials(trusting)));
    v1::PoseResult busy_result;
    EXPECT_TRUE(Solve(*stub, frames[0].request, &busy_result, "busy").ok());
  });
  for (int i = 0; i < 200 && daemon->queue().Pools()[0].busy == 0; ++i) {
    std::this_thread::sleep_for(std::chrono::milliseconds(5));
  }
  std::thread shutdown([&] { daemon->Shutdown(); });
  bool saw_not_serving = false;
  for (int i = 0; i < 200 && !saw_not_serving; ++i) {
    saw_not_serving = HealthAt(daemon->health_address(), "") == Health::NOT_SERVING;
  }
  EXPECT_TRUE(saw_not_serving);
  busy.join();
  shutdown.join();
  EXPECT_NE(HealthAt(daemon->health_address(), ""), Health::SERVING);
}

}  // namespace
}  // namespace neuropose::server
