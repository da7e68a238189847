// neuroposed: the NeuroPnP pose service. Prints the addresses it bound on its first two lines:
//   neuroposed: serving on HOST:PORT
//   neuroposed: metrics on HOST:PORT
// (and a third, "neuroposed: health on HOST:PORT", with --health-listen)
// and shuts down gracefully on SIGTERM or SIGINT.
#include <algorithm>
#include <cstdio>
#include <string>
#include <vector>

#include <signal.h>

#include "absl/flags/flag.h"
#include "absl/flags/parse.h"
#include "absl/flags/usage.h"
#include "absl/flags/usage_config.h"
#include "absl/status/statusor.h"
#include "neuropose/version.h"
#include "server/daemon.h"

ABSL_FLAG(std::string, config, "", "JSON config file (docs/service.md, 'Configuration')");
ABSL_FLAG(std::string, listen, "",
          "HOST:PORT for gRPC, port 0 picking a free one, or unix:PATH for a Unix socket "
          "(overrides)");
ABSL_FLAG(std::string, metrics_listen, "",
          "HOST:PORT for /metrics; port 0 picks a free one; 'off' disables (overrides)");
ABSL_FLAG(std::string, health_listen, "",
          "HOST:PORT for a plaintext grpc.health.v1-only endpoint, for probes that cannot speak "
          "TLS; port 0 picks a free one (overrides)");
ABSL_FLAG(int, cpu_workers, 0, "Workers of the cpu pool (overrides; 0 keeps the config's)");
ABSL_FLAG(int, loihi2_chips, -1,
          "Emulated Loihi 2 chips (overrides; 0 removes the pool; -1 keeps the config's)");
ABSL_FLAG(std::string, models_dir, "",
          "Directory of the SPose models served for event input (overrides)");
ABSL_FLAG(int, drain_deadline_ms, -1, "How long SIGTERM waits for accepted work (overrides)");

namespace {

constexpr int kExitOk = 0;
constexpr int kExitUsage = 2;
constexpr int kExitUnavailable = 3;

// "--metrics-listen" and "--metrics_listen" both work: flags are documented with dashes.
std::vector<std::string> DashesToUnderscores(int argc, char** argv) {
  std::vector<std::string> args(argv, argv + argc);
  for (size_t i = 1; i < args.size(); ++i) {
    std::string& arg = args[i];
    if (arg.rfind("--", 0) != 0) continue;
    const size_t end = std::min(arg.find('='), arg.size());
    for (size_t c = 2; c < end; ++c) {
      if (arg[c] == '-') arg[c] = '_';
    }
  }
  return args;
}

// The config file's settings, then the flags that override them.
absl::StatusOr<neuropose::server::DaemonConfig> ConfigFromFlags() {
  neuropose::server::DaemonConfig config;
  if (const std::string path = absl::GetFlag(FLAGS_config); !path.empty()) {
    absl::StatusOr<neuropose::server::DaemonConfig> loaded =
        neuropose::server::LoadDaemonConfig(path);
    if (!loaded.ok()) return loaded.status();
    config = *std::move(loaded);
  }
  if (const std::string listen = absl::GetFlag(FLAGS_listen); !listen.empty()) {
    config.listen = listen;
  }
  if (const std::string health = absl::GetFlag(FLAGS_health_listen); !health.empty()) {
    config.health_listen = health;
  }
  if (const std::string metrics = absl::GetFlag(FLAGS_metrics_listen); !metrics.empty()) {
    config.metrics_listen = metrics == "off" ? "" : metrics;
  }
  auto find_pool = [&](const std::string& name) {
    return std::find_if(config.backends.begin(), config.backends.end(),
                        [&](const auto& pool) { return pool.name == name; });
  };
  if (const int workers = absl::GetFlag(FLAGS_cpu_workers); workers != 0) {
    if (workers < 0) return absl::InvalidArgumentError("--cpu-workers must be >= 1");
    auto pool = find_pool("cpu");
    if (pool == config.backends.end()) {
      config.backends.push_back({.name = "cpu", .workers = workers, .settings = "v2"});
    } else {
      pool->workers = workers;
    }
  }
  if (const int chips = absl::GetFlag(FLAGS_loihi2_chips); chips >= 0) {
    auto pool = find_pool("loihi2");
    if (chips == 0 && pool != config.backends.end()) config.backends.erase(pool);
    if (chips > 0 && pool == config.backends.end()) {
      config.backends.push_back({.name = "loihi2", .workers = chips, .settings = ""});
    } else if (chips > 0) {
      pool->workers = chips;
    }
  }
  if (const std::string models = absl::GetFlag(FLAGS_models_dir); !models.empty()) {
    config.models_dir = models;
  }
  if (const int drain = absl::GetFlag(FLAGS_drain_deadline_ms); drain >= 0) {
    config.drain_deadline_ms = drain;
  }

  return config;
}

// The lines the first output promises: addresses bound, models served and why some are not.
void PrintAddresses(const neuropose::server::Daemon& daemon) {
  std::printf("neuroposed: serving on %s\n", daemon.address().c_str());
  std::printf("neuroposed: metrics on %s\n",
              daemon.metrics_address().empty() ? "off" : daemon.metrics_address().c_str());
  std::printf("neuroposed: models %s\n", daemon.model_names().empty()
                                             ? "none (no event input)"
                                             : daemon.model_names().c_str());
  for (const std::string& reason : daemon.unavailable_models()) {
    std::printf("neuroposed: not serving: %s\n", reason.c_str());
  }
  if (!daemon.health_address().empty()) {
    std::printf("neuroposed: health on %s\n", daemon.health_address().c_str());
  }
  std::fflush(stdout);
}

}  // namespace

int main(int argc, char** argv) {
  absl::FlagsUsageConfig usage_config;
  usage_config.version_string = [] { return std::string("neuroposed " NEUROPOSE_VERSION "\n"); };
  absl::SetFlagsUsageConfig(usage_config);
  absl::SetProgramUsageMessage(
      "neuroposed [--config FILE] [--listen HOST:PORT|unix:PATH] [--metrics-listen HOST:PORT]\n"
      "Serves neuropose.v1.PoseService; SIGTERM drains and stops. --helpfull lists all flags.");
  std::vector<std::string> args = DashesToUnderscores(argc, argv);
  std::vector<char*> arg_pointers;
  for (std::string& arg : args) arg_pointers.push_back(arg.data());
  const std::vector<char*> positional =
      absl::ParseCommandLine(static_cast<int>(arg_pointers.size()), arg_pointers.data());
  if (positional.size() > 1) {
    std::fprintf(stderr, "neuroposed: unexpected argument '%s'\n", positional[1]);
    return kExitUsage;
  }

  absl::StatusOr<neuropose::server::DaemonConfig> configured = ConfigFromFlags();
  if (!configured.ok()) {
    std::fprintf(stderr, "neuroposed: %s\n", std::string(configured.status().message()).c_str());
    return kExitUsage;
  }
  const neuropose::server::DaemonConfig config = *std::move(configured);

  // Signals are taken by sigwait below, not by handlers, so every thread must block them.
  sigset_t signals;
  sigemptyset(&signals);
  sigaddset(&signals, SIGTERM);
  sigaddset(&signals, SIGINT);
  pthread_sigmask(SIG_BLOCK, &signals, nullptr);

  absl::StatusOr<std::unique_ptr<neuropose::server::Daemon>> daemon =
      neuropose::server::Daemon::Start(config);
  if (!daemon.ok()) {
    std::fprintf(stderr, "neuroposed: %s\n", std::string(daemon.status().message()).c_str());
    return daemon.status().code() == absl::StatusCode::kUnavailable ? kExitUnavailable : kExitUsage;
  }
  PrintAddresses(**daemon);

  int signal_number = 0;
  sigwait(&signals, &signal_number);
  std::fprintf(stderr, "neuroposed: %s, draining (deadline %d ms)\n",
               signal_number == SIGTERM ? "SIGTERM" : "SIGINT", config.drain_deadline_ms);
  const int failed = (*daemon)->Shutdown();
  std::fprintf(stderr, "neuroposed: stopped; %d queued jobs failed with UNAVAILABLE\n", failed);
  return kExitOk;
}
