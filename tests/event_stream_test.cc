// Events to poses over the daemon: a real neuroposed on loopback serving an SPose model, event
// chunks in (RAW EVT 3.0 bytes or packed arrays), a result per stack out, the same as the
// offline pipeline gives; bad event input gets in-band errors that touch no other stream.
#include <filesystem>
#include <map>
#include <string>
#include <thread>
#include <vector>

#include <grpcpp/grpcpp.h>
#include <gtest/gtest.h>

#include "backends/registry.h"
#include "events/event_encoder.h"
#include "io/json_numbers.h"
#include "neuropose/v1/pose_service.grpc.pb.h"
#include "pipeline/pose_model.h"
#include "pipeline/stack_pose.h"
#include "server/daemon.h"
#include "sim/default_scene.h"
#include "sim/event_simulator.h"
#include "spose/model_file.h"
#include "tests/spose_networks.h"
#include "tests/temp_path.h"
#include "tests/test_spose_model.h"

namespace neuropose::server {
namespace {

using v1::PoseService;

class EventStreamTest : public ::testing::Test {
 protected:
  static void SetUpTestSuite() {
    root_ = new std::string(test_support::ProcessTempPath("event_stream_models"));
    std::filesystem::remove_all(*root_);
    test_support::WriteTestModel(*root_);
    events_ = new std::vector<events::CdEvent>(test_support::SceneEvents());
  }
  static void TearDownTestSuite() {
    std::filesystem::remove_all(*root_);
    delete root_;
    delete events_;
  }
  void SetUp() override {
    DaemonConfig config;
    config.listen = "127.0.0.1:0";
    config.metrics_listen = "";
    config.models_dir = *root_;
    config.backends = {{.name = "cpu", .workers = 2, .settings = "halting"},
                       {.name = "loihi2", .workers = 1},
                       {.name = "opencv-epnp", .workers = 1, .serves_any = false}};
    absl::StatusOr<std::unique_ptr<Daemon>> daemon = Daemon::Start(config);
    ASSERT_TRUE(daemon.ok()) << daemon.status();
    daemon_ = *std::move(daemon);
    stub_ = PoseService::NewStub(
        grpc::CreateChannel(daemon_->address(), grpc::InsecureChannelCredentials()));
  }

  // Streams `frames` and returns every result, in order.
  std::vector<v1::PoseResult> Stream(const std::vector<v1::PoseFrame>& frames) {
    grpc::ClientContext context;
    context.set_deadline(std::chrono::system_clock::now() + std::chrono::seconds(120));
    auto stream = stub_->StreamPoses(&context);
    std::thread writer([&] {
      for (const v1::PoseFrame& frame : frames) {
        if (!stream->Write(frame)) break;
      }
      stream->WritesDone();
    });
    std::vector<v1::PoseResult> results;
    v1::PoseResult result;
    while (stream->Read(&result)) results.push_back(result);
    writer.join();
    EXPECT_TRUE(stream->Finish().ok());
    return results;
  }

  static v1::PoseFrame Chunk(uint64_t sequence, const std::string& backend) {
    v1::PoseFrame frame;
    frame.set_sequence(sequence);
    if (sequence == 1) {
      frame.mutable_events()->set_model("testnet");
      frame.mutable_events()->mutable_options()->set_backend(backend);
      frame.mutable_events()->set_stride(5);
    }
    return frame;
  }
  static std::vector<v1::PoseFrame> PackedFrames(const std::string& backend, size_t per_chunk) {
    std::vector<v1::PoseFrame> frames;
    for (size_t i = 0; i < events_->size(); i += per_chunk) {
      v1::PoseFrame frame = Chunk(frames.size() + 1, backend);
      v1::PackedEvents& p = *frame.mutable_events()->mutable_packed();
      for (size_t k = i; k < std::min(events_->size(), i + per_chunk); ++k) {
        p.add_t_us((*events_)[k].t_us);
        p.add_x((*events_)[k].x);
        p.add_y((*events_)[k].y);
        p.add_on((*events_)[k].polarity != 0);
      }
      frames.push_back(std::move(frame));
    }
    return frames;
  }
  // The EVT 3.0 bytes in chunks of `chunk_bytes`, the first one `first_bytes` long (0: as the
  // others).
  static std::vector<v1::PoseFrame> RawFrames(const std::string& backend, size_t chunk_bytes,
                                              size_t first_bytes = 0) {
    std::unique_ptr<events::EventEncoder> encoder =
        events::MakeEncoder(events::EventFormat::kEvt3, {.sensor = {346, 260}});
    std::string bytes;
    EXPECT_TRUE(encoder->AddEvents(*events_, bytes).ok());
    EXPECT_TRUE(encoder->Finish(bytes).ok());
    std::vector<v1::PoseFrame> frames;
    for (size_t i = 0; i < bytes.size();) {
      const size_t n = i == 0 && first_bytes > 0 ? first_bytes : chunk_bytes;
      v1::PoseFrame frame = Chunk(frames.size() + 1, backend);
      frame.mutable_events()->set_raw(bytes.substr(i, n));
      frames.push_back(std::move(frame));
      i += n;
    }
    return frames;
  }

  // The offline pipeline on the same events: what each stack's result must be.
  static std::vector<pipeline::StackPose> Offline(const std::string& backend) {
    absl::StatusOr<pipeline::PoseModel> model = pipeline::FindPoseModel("testnet", *root_);
    EXPECT_TRUE(model.ok()) << model.status();
    backends::BackendConfig config;
    config.neuropnp.halt_on_convergence = true;           // the daemon's cpu pool: "halting"
    config.loihi2 = backends::loihi2::Loihi2V2Options();  // a default loihi2 pool
    auto solver = *backends::MakeBackend(backend, config);
    auto executor = *pipeline::MakeSPoseExecutor(model->spose.network, backend);
    events::StackOptions options;
    options.frames = 5;
    options.stride = 5;
    options.sensor = {346, 260};
    std::vector<pipeline::StackPose> poses;
    events::EventStacker stacker(options, [&](const events::EventStack& stack) {
      if (stack.events == 0) return;
      poses.push_back(*pipeline::EstimateStackPose(*model, *executor, *solver, stack));
    });
    stacker.OnEvents(*events_);
    stacker.Finish();
    return poses;
  }

  // Returns how many stacks have a pose.
  static int ExpectSame(const std::vector<v1::PoseResult>& results,
                        const std::vector<pipeline::StackPose>& offline) {
    EXPECT_EQ(results.size(), offline.size());
    if (results.size() != offline.size()) return 0;
    int solved = 0;
    for (size_t i = 0; i < results.size(); ++i) {
      const v1::PoseResult& r = results[i];
      const pipeline::StackPose& o = offline[i];
      EXPECT_EQ(static_cast<int64_t>(r.stack().index()), o.stack);
      EXPECT_EQ(r.stack().end_t_us(), o.t_us);
      EXPECT_EQ(static_cast<int64_t>(r.stack().events()), o.events);
      EXPECT_EQ(r.spose().points2d_size(), 2 * static_cast<int>(o.landmarks.size()));
      if (r.spose().points2d_size() != 2 * static_cast<int>(o.landmarks.size())) continue;
      for (size_t l = 0; l < o.landmarks.size(); ++l) {
        EXPECT_EQ(r.spose().points2d(2 * l), o.landmarks[l].point.x());
        EXPECT_EQ(r.spose().points2d(2 * l + 1), o.landmarks[l].point.y());
      }
      EXPECT_EQ(r.status().code() == 0, o.solve.ok()) << r.status().message();
      if (r.status().code() != 0 || !o.solve.ok()) continue;
      ++solved;
      for (int k = 0; k < 3; ++k) EXPECT_NEAR(r.pose().translation(k), o.solve->pose.t(k), 1e-9);
      EXPECT_EQ(r.inliers_size(), static_cast<int>(o.solve->inliers.size()));
      if (r.inliers_size() != static_cast<int>(o.solve->inliers.size())) continue;
      for (int k = 0; k < r.inliers_size(); ++k) {
        EXPECT_EQ(static_cast<int>(r.inliers(k)), o.solve->inliers[k]);
      }
      EXPECT_GT(r.energy().joules(), r.spose().energy().joules());
    }
    return solved;
  }

  static std::string* root_;
  static std::vector<events::CdEvent>* events_;
  std::unique_ptr<Daemon> daemon_;
  std::unique_ptr<PoseService::Stub> stub_;
};
std::string* EventStreamTest::root_ = nullptr;
std::vector<events::CdEvent>* EventStreamTest::events_ = nullptr;

TEST_F(EventStreamTest, RawAndPackedChunksGiveTheOfflinePipelinesPoses) {
  const std::vector<pipeline::StackPose> offline = Offline("cpu");
  ASSERT_GE(offline.size(), 3u);
  // Chunks split anywhere: 3,001 bytes of EVT 3.0 (the first one also inside the header's
  // first line), or 997 packed events.
  EXPECT_GT(ExpectSame(Stream(RawFrames("cpu", 3001)), offline), 0);
  EXPECT_GT(ExpectSame(Stream(RawFrames("cpu", 3001, 4)), offline), 0);
  EXPECT_GT(ExpectSame(Stream(PackedFrames("cpu", 997)), offline), 0);
}

TEST_F(EventStreamTest, Loihi2RunsBothStagesWithModeledFigures) {
  const std::vector<v1::PoseResult> results = Stream(PackedFrames("loihi2", 4000));
  const std::vector<pipeline::StackPose> offline = Offline("loihi2");
  ExpectSame(results, offline);
  for (const v1::PoseResult& r : results) {
    EXPECT_EQ(r.backend(), "loihi2");
    ASSERT_TRUE(r.spose().has_chip());
    EXPECT_GT(r.spose().chip().chip_time_s(), 0);
    EXPECT_EQ(r.spose().energy().source(), "modeled");
    EXPECT_GE(r.spose().chips(), 1u);
  }
}

TEST_F(EventStreamTest, ListModelsNamesTheServedModel) {
  grpc::ClientContext context;
  v1::ListModelsResponse response;
  ASSERT_TRUE(stub_->ListModels(&context, {}, &response).ok());
  ASSERT_EQ(response.models_size(), 1);
  EXPECT_EQ(response.models(0).name(), "testnet");
  EXPECT_EQ(response.models(0).landmarks(), 17u);
  EXPECT_EQ(response.models(0).sensor_width(), 346u);
  EXPECT_EQ(response.models(0).frame_us(), 10000);
  EXPECT_EQ(response.models(0).frames(), 5u);
}

TEST_F(EventStreamTest, BadEventInputGetsInBandErrorsAndSparesOtherStreams) {
  // A good stream runs alongside the bad ones and must come out whole.
  std::vector<v1::PoseResult> good;
  std::thread good_stream([&] { good = Stream(PackedFrames("opencv-epnp", 2000)); });

  // An unknown model: named in the error, later chunks told why the stream has none.
  std::vector<v1::PoseFrame> unknown = PackedFrames("cpu", 8000);
  ASSERT_GE(unknown.size(), 3u);
  unknown[0].mutable_events()->set_model("nope");
  std::vector<v1::PoseResult> r = Stream(unknown);
  ASSERT_EQ(r.size(), unknown.size());
  EXPECT_EQ(r[0].status().code(), grpc::StatusCode::INVALID_ARGUMENT);
  EXPECT_NE(r[0].status().message().find("testnet"), std::string::npos) << r[0].status().message();
  for (size_t i = 1; i < r.size(); ++i) {
    EXPECT_EQ(r[i].status().code(), grpc::StatusCode::FAILED_PRECONDITION);
  }

  // RAW bytes without a header, then anything: the stream's events are lost, each chunk says so.
  std::vector<v1::PoseFrame> garbage = {Chunk(1, "cpu"), Chunk(2, "cpu")};
  garbage[0].mutable_events()->set_raw(std::string(4096, '\x5a'));
  garbage[1].mutable_events()->set_raw(std::string(16, '\0'));
  r = Stream(garbage);
  ASSERT_EQ(r.size(), 2u);
  for (const v1::PoseResult& x : r)
    EXPECT_EQ(x.status().code(), grpc::StatusCode::INVALID_ARGUMENT);

  // Packed arrays of unequal lengths; a later chunk naming another model; no payload.
  std::vector<v1::PoseFrame> frames = PackedFrames("cpu", 3000);
  ASSERT_GE(frames.size(), 6u);
  frames[1].mutable_events()->mutable_packed()->add_x(3);
  frames[2].mutable_events()->set_model("other");
  frames[3].mutable_events()->clear_packed();
  r = Stream(frames);
  int bad = 0, posed = 0;
  for (const v1::PoseResult& x : r) {
    if (x.status().code() == grpc::StatusCode::INVALID_ARGUMENT) ++bad;
    if (x.has_spose()) ++posed;
  }
  EXPECT_EQ(bad, 3);
  EXPECT_GT(posed, 0);

  good_stream.join();
  const std::vector<pipeline::StackPose> offline = Offline("opencv-epnp");
  ExpectSame(good, offline);
}

TEST_F(EventStreamTest, AQuietSpellGetsOneAnswer) {
  // The events, then the same events 2 s later: the stacks in between have no events.
  std::vector<v1::PoseFrame> frames = PackedFrames("opencv-epnp", 1000000);
  v1::PackedEvents later = frames[0].events().packed();
  for (int i = 0; i < later.t_us_size(); ++i) later.set_t_us(i, later.t_us(i) + 2'000'000);
  v1::PoseFrame second;
  second.set_sequence(2);
  *second.mutable_events()->mutable_packed() = later;
  frames.push_back(second);
  const std::vector<v1::PoseResult> r = Stream(frames);
  int quiet = 0;
  for (const v1::PoseResult& x : r) {
    if (x.status().code() == grpc::StatusCode::FAILED_PRECONDITION &&
        x.status().message().find("no events") != std::string::npos) {
      ++quiet;
      EXPECT_GT(x.stack().end_t_us() - x.stack().start_t_us(), 1'000'000);
    }
  }
  EXPECT_EQ(quiet, 1);
}

}  // namespace
}  // namespace neuropose::server
