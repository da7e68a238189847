// neuroposed's configuration: one JSON file (every key optional; the defaults work on one
// machine and listen on loopback only), overridden by flags. Keys and meanings:
// docs/service.md, "Configuration".
#pragma once

#include <string>
#include <vector>

#include "absl/status/statusor.h"

namespace neuropose::server {

struct BackendPoolConfig {
  std::string name;  // a registry name (backends::BackendNames())
  int workers = 1;   // threads, or emulated chips for loihi2
  // cpu: "v2" (default), "paper", "halting" or "fast"; loihi2: "v2" (default) or "paper" (its
  // Loihi settings); the classical peers: "".
  std::string settings;
  bool serves_any = true;  // takes requests that name "any" (default: the NeuroPnP backends)
  // loihi2: pack several small networks onto one emulated chip when they are queued together.
  bool pack = true;
  // The maximum-likelihood polish of every final pose (backends::BackendConfig::polish_pose),
  // which the poses' covariances describe best; off keeps the backends' own poses.
  bool polish = false;
};

struct TokenConfig {
  std::string token;
  std::string client;           // the identity fair share and logs use
  std::vector<int> priorities;  // levels this client may use; empty = all
  double weight = 1;            // its share of the queue within a level
};

struct DaemonConfig {
  std::string listen = "127.0.0.1:50051";
  std::string metrics_listen = "127.0.0.1:9464";  // "" turns metrics off
  // "" (default): health is served on `listen` only. Else a second, plaintext endpoint that
  // serves grpc.health.v1 alone, for probes that cannot speak TLS (the kubelet's grpc probe).
  std::string health_listen;
  std::vector<BackendPoolConfig> backends = {
      {.name = "cpu", .workers = 2, .settings = "v2"},
      {.name = "loihi2", .workers = 1, .settings = "v2"},
      {.name = "opencv-epnp", .workers = 1, .settings = "", .serves_any = false},
  };
  // Queue.
  int max_queued = 256;
  int max_queued_per_client = 64;
  int priority_levels = 3;
  int default_priority = 2;
  int default_timeout_ms = 30000;  // applies when the caller sets no shorter deadline
  // A job whose pool's recent jobs took at most this long runs on the RPC's own thread when a
  // worker is free and nothing waits (scheduler::QueueOptions::inline_max_ms); 0: never.
  double inline_max_ms = 2;
  // Streams, and what one client may hold of them, so that no client can take what the others
  // need (docs/service.md, "Configuration": `streams.*`).
  int stream_max_in_flight = 8;  // frames read but not yet answered, per stream
  int max_streams = 256;
  int max_streams_per_client = 32;  // an eighth of max_streams by default
  // A stream that sends no frame for this long, with nothing in flight, is ended (its slot
  // freed); 0: never.
  int stream_idle_timeout_ms = 60000;
  // Event stacks waiting for a backend (sparse copies: bytes follow the events).
  int max_stack_mib_per_stream = 64;
  int max_stack_mib_per_client = 256;
  int max_stack_mib = 1024;  // all clients'
  // Open event streams' frame buffers, each reserved at its worst case (every page touched:
  // 88 MiB for fresh's 800 x 720, 14 MiB for 346 x 260) when its first chunk names the model.
  int max_frame_mib_per_client = 1024;
  int max_frame_mib = 8192;
  // Limits on input.
  int max_message_bytes = 4 << 20;
  int max_points = 4096;
  double default_threshold_px = 8.0;
  // SPose models served for event input: every model directory under this one. "" (default):
  // $NEUROPOSE_MODELS_DIR, else the source tree's models/ (pipeline::DefaultModelsDirectory).
  std::string models_dir;
  // Shutdown: how long SIGTERM waits for accepted work.
  int drain_deadline_ms = 10000;
  // How often the allocator's free pages go back to the system (server/memory_release.h);
  // 0: never.
  int memory_release_interval_ms = 10000;
  // TLS: both files set turns TLS on; client_ca_file additionally verifies client certificates
  // (mutual TLS) when require_client_cert is true.
  std::string tls_cert_file;
  std::string tls_key_file;
  std::string tls_client_ca_file;
  bool require_client_cert = false;
  // Bearer tokens; none means no authentication (identity from the x-neuropose-client header,
  // else the peer address).
  std::vector<TokenConfig> tokens;
};

// Parses a config document. INVALID_ARGUMENT naming the key for an unknown key, a wrong type
// or a value out of range.
absl::StatusOr<DaemonConfig> ParseDaemonConfig(const std::string& json_text);

// Reads and parses a config file; NOT_FOUND when it cannot be read. A "tokens_file" key is
// resolved relative to the config file.
absl::StatusOr<DaemonConfig> LoadDaemonConfig(const std::string& path);

// Cross-field checks (the same ones ParseDaemonConfig ends with), for configs built in code.
absl::Status ValidateDaemonConfig(const DaemonConfig& config);

}  // namespace neuropose::server
