// neuropose's C++ client: what a robot program links to get poses from a neuroposed daemon.
//
//   #include <neuropose/client.h>
//   namespace np = neuropose::client;
//   absl::StatusOr<std::unique_ptr<np::Client>> client = np::Client::Connect({.address = addr});
//   np::Problem problem{.K = K, .points3d = object_points, .points2d = pixels};
//   absl::StatusOr<np::Result> pose = (*client)->Solve(problem, {.backend = "loihi2"});
//   // pose->rotation, pose->translation (x_camera = R X + t), pose->inliers, pose->energy
//
// Errors are absl::Status values, never exceptions: the daemon's gRPC code and message for
// a call it refused or could not run, and INVALID_ARGUMENT, worded as the daemon words it,
// for a problem this library refuses before sending (wrong shapes, NaN, too few points). A
// Client may be shared by threads. A PoseStream's calls may come from any threads: sends are
// serialized with each other, reads with each other, and Finish waits for both sides.
#pragma once

#include <chrono>
#include <cstdint>
#include <memory>
#include <optional>
#include <span>
#include <string>
#include <string_view>
#include <vector>

#include <Eigen/Core>

#include "absl/status/status.h"
#include "absl/status/statusor.h"
#include "neuropose/v1/pose_service.pb.h"

namespace neuropose::client {

// The project version this library was built from ("MAJOR.MINOR.PATCH"), the same as the
// daemon's and the CLI's --version.
std::string_view Version();

struct ConnectOptions {
  // HOST:PORT with a port of 1..65535, or a gRPC target URI (dns:///host:port, unix:path).
  std::string address;
  // Bearer token, for a daemon configured with auth.tokens; empty sends none.
  std::string token;
  // The identity that fair share and per-client budgets count, for a daemon without tokens
  // (sent as x-neuropose-client); empty: the daemon counts the peer address.
  std::string client_name;
  // TLS is on when the CA's PEM is set; a certificate chain and key (PEM) make it mutual.
  std::string tls_root_certs_pem;
  std::string tls_cert_chain_pem;
  std::string tls_private_key_pem;
  // The name to verify the daemon's certificate against; empty: the address's host.
  std::string tls_server_name;
  // Retries of a unary call answered UNAVAILABLE or CANCELLED (a replica drained or died),
  // with backoff and within the deadline: 0..4. Solving is idempotent; streams are never
  // retried, since their answers say which frames were answered.
  int retries = 2;
  // Deadline of each unary call and of each whole stream.
  std::chrono::milliseconds deadline{60000};
};

// Where a problem is solved (v1.SolveOptions). Empty or zero fields leave the choice to the
// daemon.
struct SolveOptions {
  // "cpu", "loihi2", "opencv-epnp", ... (Client::ListBackends), or "any".
  std::string backend;
  // NeuroPnP's network, "paper" or "v2"; refused by the classical backends.
  std::string network;
  // 1 is the most urgent.
  uint32_t priority = 0;
  // Run on cpu when the backend is busy or not served (the result says so).
  bool fallback_to_cpu = false;
  // Seeds the hypotheses: the same seed and problem give the same pose.
  uint64_t seed = 0;
  // Streams only (Solve is refused): follow the object from frame to frame, solving each
  // frame first from the pose predicted for its time (Problem::t_us) and re-acquiring when
  // that fails; Result::track says which. A tracked stream follows one object.
  bool track = false;
};

// A PnP problem: pixels x_i ≈ project(K, distortion, R X_i + t), some of them outliers.
struct Problem {
  std::string id;  // echoed in the result; at most 256 bytes
  Eigen::Matrix3d K = Eigen::Matrix3d::Identity();
  std::vector<double> distortion;         // OpenCV's order; 0, 4, 5, 8, 12 or 14 coefficients
  std::vector<Eigen::Vector3d> points3d;  // object frame, any unit (t comes in it)
  std::vector<Eigen::Vector2d> points2d;  // pixels, one per 3D point
  double threshold_px = 0;                // reprojection inlier threshold; 0: daemon's default
  // Optional prior per correspondence in [0, 1e12] (e.g. a landmark detector's confidence):
  // v2 samples likelier correspondences first.
  std::vector<double> weights;
  // When the points were seen, in microseconds (any epoch), for a tracked stream: times must
  // increase. Without times a tracked frame is predicted to stand where the last pose was.
  std::optional<int64_t> t_us;
};

struct Energy {
  double joules = 0;
  std::string source;  // "measured" (a CPU meter) or "modeled" (the Loihi 2 model)
  std::string detail;  // how it was measured or which constants the model used
};

// Unaligned on purpose: a fixed-size 6x6 is a vectorizable Eigen type, whose alignment (and so
// Result's layout) follows the SIMD flags, and a robot's build need not use this library's.
using Covariance = Eigen::Matrix<double, 6, 6, Eigen::DontAlign>;

// One answer: a pose, or why a frame of a stream has none.
struct Result {
  // OK, or the daemon's code and message for this frame (streams only: Solve returns a
  // failed solve as its error status).
  absl::Status status;
  std::string id;
  uint64_t sequence = 0;  // the frame's, in a stream
  std::string backend;    // the pool that solved it
  // The object-to-camera transform: x_camera = rotation * X_object + translation.
  Eigen::Matrix3d rotation = Eigen::Matrix3d::Identity();
  Eigen::Vector3d translation = Eigen::Vector3d::Zero();
  std::vector<uint32_t> inliers;  // indices into the problem's points
  // The covariance of the pose's error e = [δ; τ], where R_true = exp([δ]×) · rotation and
  // t_true = translation + τ (δ in radians, τ in the unit of points3d); absent when the
  // inliers cannot give one. confidence is in [0, 1] (0 without a covariance).
  std::optional<Covariance> covariance;
  double confidence = 0;
  Energy energy;
  double queue_ms = 0;    // admission to a worker taking the job
  double compute_ms = 0;  // the backend's solve
  double total_ms = 0;    // admission to result
  // Tracked streams: ACQUIRED (a full solve), TRACKING (the prediction, refit) or LOST (no
  // pose); TRACK_STATE_UNSPECIFIED otherwise. hypotheses: the backend's hypotheses (the
  // prediction counts as one; 0 when the backend does not say).
  v1::TrackState track = v1::TRACK_STATE_UNSPECIFIED;
  int hypotheses = 0;
  // Everything the daemon sent: network and chip figures, fallback, event stack, SPose.
  v1::PoseResult message;
};

// One event of an event camera.
struct Event {
  int64_t t_us = 0;
  uint32_t x = 0;
  uint32_t y = 0;
  bool on = false;  // polarity
};

struct StreamOptions {
  // Every frame's options.
  SolveOptions solve;
  // Event frames: the daemon's SPose model (Client::ListModels) and the frames between
  // stacks (1: a pose per frame of the model).
  std::string model;
  uint32_t stride = 1;
};

class Client;

// A StreamPoses call: frames go out in order, answers come back in order, one per frame (a
// frame of correspondences) or one per event stack. Flow control is end to end: Send
// blocks while the daemon has no room, so read answers on another thread (or alternate)
// when sending faster than the daemon solves.
class PoseStream {
 public:
  ~PoseStream();  // cancels the call when it has not been finished; no call may be in progress
  PoseStream(const PoseStream&) = delete;
  PoseStream& operator=(const PoseStream&) = delete;

  // Sends a problem as the next frame and returns its sequence number (1, 2, ...). A
  // problem that the daemon would refuse is refused here, unsent (INVALID_ARGUMENT).
  // FAILED_PRECONDITION once the stream is closed or broken (Finish says why).
  absl::StatusOr<uint64_t> Send(const Problem& problem);
  // Sends events, in time order across calls, split into chunks the daemon accepts; the
  // first chunk names the model, options and stride. Returns the last chunk's sequence.
  absl::StatusOr<uint64_t> SendEvents(std::span<const Event> events);
  // Sends a frame as it is (its sequence is set here).
  absl::StatusOr<uint64_t> Send(v1::PoseFrame frame);
  // No more frames; answers still come.
  absl::Status CloseSend();

  // The next answer, waiting for it; nullopt when the stream has ended (then Finish).
  std::optional<Result> Read();
  // The stream's final status: half-closes if that was not done, waits for any Send or Read
  // in progress, drops answers not read yet, and waits for the daemon's end of the stream
  // (so call it after reading everything you want). A Send blocked by flow control holds it
  // up until the daemon has room again: Cancel first to end a stream that is not read.
  // Later calls return the same status.
  absl::Status Finish();
  // Ends the stream now from any thread: Read returns nullopt, Finish CANCELLED.
  void Cancel();

 private:
  friend class Client;
  struct State;
  explicit PoseStream(std::unique_ptr<State> state);
  std::unique_ptr<State> state_;
};

// The daemon's serving status (grpc.health.v1).
enum class ServingStatus { kUnknown = 0, kServing = 1, kNotServing = 2 };
std::string_view ServingStatusName(ServingStatus status);  // "SERVING", ...

class Client {
 public:
  // A channel to the daemon; INVALID_ARGUMENT for a malformed address or options. Connects
  // lazily: an unreachable daemon shows in the first call (UNAVAILABLE).
  static absl::StatusOr<std::unique_ptr<Client>> Connect(const ConnectOptions& options);
  ~Client();
  Client(const Client&) = delete;
  Client& operator=(const Client&) = delete;

  // Solves one problem (SolvePnP).
  absl::StatusOr<Result> Solve(const Problem& problem, const SolveOptions& options = {});
  // The same for a request built by the caller; checked here as the daemon checks it.
  absl::StatusOr<Result> Solve(const v1::SolveRequest& request);

  // Opens a StreamPoses call.
  absl::StatusOr<std::unique_ptr<PoseStream>> OpenStream(const StreamOptions& options = {});

  // The daemon's backend pools (with its version in `server`) and SPose models.
  absl::StatusOr<v1::ListBackendsResponse> ListBackends();
  absl::StatusOr<v1::ListModelsResponse> ListModels();
  // grpc.health.v1 of `service` ("" for the whole daemon, or "neuropose.v1.PoseService").
  absl::StatusOr<ServingStatus> Health(const std::string& service = "");

 private:
  struct State;
  explicit Client(std::unique_ptr<State> state);
  std::unique_ptr<State> state_;
};

// The request for a problem, as Solve sends it; and the result of a wire answer.
v1::SolveRequest ToRequest(const Problem& problem, const SolveOptions& options);
v1::SolveOptions ToProto(const SolveOptions& options);
Result FromProto(v1::PoseResult message);

}  // namespace neuropose::client
