#include "server/daemon_config.h"

#include <filesystem>
#include <set>

#include <nlohmann/json.hpp>

#include "absl/strings/str_cat.h"
#include "backends/registry.h"
#include "io/text_file.h"

namespace neuropose::server {
namespace {

using nlohmann::json;

absl::Status Bad(const std::string& key, const std::string& what) {
  return absl::InvalidArgumentError(absl::StrCat("config: \"", key, "\" ", what));
}

absl::Status OnlyKeys(const json& object, const std::string& where,
                      const std::set<std::string>& allowed) {
  if (!object.is_object()) return Bad(where, "must be an object");
  for (const auto& [key, value] : object.items()) {
    if (!allowed.contains(key)) {
      return Bad(where.empty() ? key : absl::StrCat(where, ".", key), "is not a known key");
    }
  }
  return absl::OkStatus();
}

absl::Status ReadString(const json& object, const std::string& key, const std::string& where,
                        std::string& out) {
  auto it = object.find(key);
  if (it == object.end()) return absl::OkStatus();
  if (!it->is_string()) return Bad(where + key, "must be a string");
  out = it->get<std::string>();
  return absl::OkStatus();
}

absl::Status ReadInt(const json& object, const std::string& key, const std::string& where, int low,
                     int high, int& out) {
  auto it = object.find(key);
  if (it == object.end()) return absl::OkStatus();
  if (!it->is_number_integer()) return Bad(where + key, "must be an integer");
  const int64_t value = it->get<int64_t>();
  if (value < low || value > high) {
    return Bad(where + key, absl::StrCat("must be in ", low, "..", high));
  }
  out = static_cast<int>(value);
  return absl::OkStatus();
}

absl::Status ReadDouble(const json& object, const std::string& key, const std::string& where,
                        double low, double high, double& out) {
  auto it = object.find(key);
  if (it == object.end()) return absl::OkStatus();
  if (!it->is_number()) return Bad(where + key, "must be a number");
  const double value = it->get<double>();
  if (!(value >= low && value <= high)) {
    return Bad(where + key, absl::StrCat("must be in ", low, "..", high));
  }
  out = value;
  return absl::OkStatus();
}

absl::Status ReadBool(const json& object, const std::string& key, const std::string& where,
                      bool& out) {
  auto it = object.find(key);
  if (it == object.end()) return absl::OkStatus();
  if (!it->is_boolean()) return Bad(where + key, "must be true or false");
  out = it->get<bool>();
  return absl::OkStatus();
}

#define RETURN_IF_ERROR(expr)               \
  do {                                      \
    if (absl::Status s = (expr); !s.ok()) { \
      return s;                             \
    }                                       \
  } while (0)

absl::Status ParseTokens(const json& tokens, const std::string& where,
                         std::vector<TokenConfig>& out) {
  if (!tokens.is_array()) return Bad(where, "must be an array");
  for (size_t i = 0; i < tokens.size(); ++i) {
    const std::string at = absl::StrCat(where, "[", i, "].");
    const json& entry = tokens[i];
    RETURN_IF_ERROR(
        OnlyKeys(entry, at.substr(0, at.size() - 1), {"token", "client", "priorities", "weight"}));
    TokenConfig token;
    RETURN_IF_ERROR(ReadString(entry, "token", at, token.token));
    RETURN_IF_ERROR(ReadString(entry, "client", at, token.client));
    RETURN_IF_ERROR(ReadDouble(entry, "weight", at, 1e-3, 1e6, token.weight));
    if (auto p = entry.find("priorities"); p != entry.end()) {
      if (!p->is_array()) return Bad(at + "priorities", "must be an array of levels");
      for (const json& level : *p) {
        if (!level.is_number_integer()) return Bad(at + "priorities", "must hold integers");
        token.priorities.push_back(level.get<int>());
      }
    }
    out.push_back(std::move(token));
  }
  return absl::OkStatus();
}

// The "backends" array: one pool per entry.
absl::Status ParseBackends(const json& backends, DaemonConfig& config) {
  if (!backends.is_array()) return Bad("backends", "must be an array");
  config.backends.clear();
  for (size_t i = 0; i < backends.size(); ++i) {
    const std::string at = absl::StrCat("backends[", i, "].");
    const json& entry = backends[i];
    RETURN_IF_ERROR(OnlyKeys(entry, at.substr(0, at.size() - 1),
                             {"name", "workers", "settings", "serves_any", "pack", "polish"}));
    BackendPoolConfig pool;
    RETURN_IF_ERROR(ReadString(entry, "name", at, pool.name));
    RETURN_IF_ERROR(ReadInt(entry, "workers", at, 1, 1024, pool.workers));
    RETURN_IF_ERROR(ReadString(entry, "settings", at, pool.settings));
    pool.serves_any = backends::IsNetworkBackend(pool.name);
    RETURN_IF_ERROR(ReadBool(entry, "serves_any", at, pool.serves_any));
    RETURN_IF_ERROR(ReadBool(entry, "pack", at, pool.pack));
    RETURN_IF_ERROR(ReadBool(entry, "polish", at, pool.polish));
    if (backends::IsNetworkBackend(pool.name) && pool.settings.empty()) pool.settings = "v2";
    config.backends.push_back(std::move(pool));
  }
  return absl::OkStatus();
}

absl::Status ParseQueue(const json& queue, DaemonConfig& config) {
  RETURN_IF_ERROR(OnlyKeys(queue, "queue",
                           {"max_queued", "max_queued_per_client", "priority_levels",
                            "default_priority", "default_timeout_ms", "inline_max_ms"}));
  RETURN_IF_ERROR(ReadInt(queue, "max_queued", "queue.", 1, 1 << 20, config.max_queued));
  RETURN_IF_ERROR(
      ReadInt(queue, "max_queued_per_client", "queue.", 1, 1 << 20, config.max_queued_per_client));
  RETURN_IF_ERROR(ReadInt(queue, "priority_levels", "queue.", 1, 16, config.priority_levels));
  RETURN_IF_ERROR(ReadInt(queue, "default_priority", "queue.", 1, 16, config.default_priority));
  RETURN_IF_ERROR(ReadInt(queue, "default_timeout_ms", "queue.", 1, 24 * 3600 * 1000,
                          config.default_timeout_ms));
  RETURN_IF_ERROR(ReadDouble(queue, "inline_max_ms", "queue.", 0, 1000, config.inline_max_ms));
  return absl::OkStatus();
}

absl::Status ParseStreams(const json& streams, DaemonConfig& config) {
  RETURN_IF_ERROR(
      OnlyKeys(streams, "streams",
               {"max_in_flight", "max_streams", "max_streams_per_client", "idle_timeout_ms",
                "max_stack_mib_per_stream", "max_stack_mib_per_client", "max_stack_mib",
                "max_frame_mib_per_client", "max_frame_mib"}));
  RETURN_IF_ERROR(
      ReadInt(streams, "max_in_flight", "streams.", 1, 1024, config.stream_max_in_flight));
  RETURN_IF_ERROR(ReadInt(streams, "max_streams", "streams.", 1, 1 << 16, config.max_streams));
  RETURN_IF_ERROR(ReadInt(streams, "max_streams_per_client", "streams.", 1, 1 << 16,
                          config.max_streams_per_client));
  RETURN_IF_ERROR(ReadInt(streams, "idle_timeout_ms", "streams.", 0, 24 * 3600 * 1000,
                          config.stream_idle_timeout_ms));
  RETURN_IF_ERROR(ReadInt(streams, "max_stack_mib_per_stream", "streams.", 1, 1 << 20,
                          config.max_stack_mib_per_stream));
  RETURN_IF_ERROR(ReadInt(streams, "max_stack_mib_per_client", "streams.", 1, 1 << 20,
                          config.max_stack_mib_per_client));
  RETURN_IF_ERROR(ReadInt(streams, "max_stack_mib", "streams.", 1, 1 << 20, config.max_stack_mib));
  RETURN_IF_ERROR(ReadInt(streams, "max_frame_mib_per_client", "streams.", 1, 1 << 20,
                          config.max_frame_mib_per_client));
  RETURN_IF_ERROR(ReadInt(streams, "max_frame_mib", "streams.", 1, 1 << 20, config.max_frame_mib));
  return absl::OkStatus();
}

// A relative path in the config is relative to the config file's folder.
void ResolvePath(const std::filesystem::path& base_dir, std::string& path) {
  if (!path.empty() && std::filesystem::path(path).is_relative()) path = (base_dir / path).string();
}

absl::Status ParseTls(const json& tls, const std::filesystem::path& base_dir,
                      DaemonConfig& config) {
  RETURN_IF_ERROR(
      OnlyKeys(tls, "tls", {"cert_file", "key_file", "client_ca_file", "require_client_cert"}));
  RETURN_IF_ERROR(ReadString(tls, "cert_file", "tls.", config.tls_cert_file));
  RETURN_IF_ERROR(ReadString(tls, "key_file", "tls.", config.tls_key_file));
  RETURN_IF_ERROR(ReadString(tls, "client_ca_file", "tls.", config.tls_client_ca_file));
  RETURN_IF_ERROR(ReadBool(tls, "require_client_cert", "tls.", config.require_client_cert));
  ResolvePath(base_dir, config.tls_cert_file);
  ResolvePath(base_dir, config.tls_key_file);
  ResolvePath(base_dir, config.tls_client_ca_file);
  return absl::OkStatus();
}

// Tokens inline ("tokens") and from a file ("tokens_file"), both kept.
absl::Status ParseAuth(const json& auth, const std::filesystem::path& base_dir,
                       DaemonConfig& config) {
  RETURN_IF_ERROR(OnlyKeys(auth, "auth", {"tokens", "tokens_file"}));
  if (auto tokens = auth.find("tokens"); tokens != auth.end()) {
    RETURN_IF_ERROR(ParseTokens(*tokens, "auth.tokens", config.tokens));
  }
  std::string tokens_file;
  RETURN_IF_ERROR(ReadString(auth, "tokens_file", "auth.", tokens_file));
  if (!tokens_file.empty()) {
    ResolvePath(base_dir, tokens_file);
    absl::StatusOr<std::string> text = io::ReadTextFile(tokens_file);
    if (!text.ok()) return absl::NotFoundError(absl::StrCat("config: ", text.status().message()));
    const json tokens = json::parse(*text, nullptr, /*allow_exceptions=*/false);
    if (tokens.is_discarded()) {
      return absl::InvalidArgumentError(
          absl::StrCat("config: ", tokens_file, " is not valid JSON"));
    }
    RETURN_IF_ERROR(ParseTokens(tokens, "auth.tokens_file", config.tokens));
  }
  return absl::OkStatus();
}

absl::StatusOr<DaemonConfig> ParseDocument(const std::string& json_text,
                                           const std::filesystem::path& base_dir) {
  const json doc = json::parse(json_text, nullptr, /*allow_exceptions=*/false);
  if (doc.is_discarded()) return absl::InvalidArgumentError("config: not valid JSON");
  DaemonConfig config;
  RETURN_IF_ERROR(OnlyKeys(doc, "",
                           {"listen", "metrics_listen", "health_listen", "backends", "queue",
                            "streams", "limits", "default_threshold_px", "drain_deadline_ms",
                            "memory_release_interval_ms", "tls", "auth", "models_dir"}));
  RETURN_IF_ERROR(ReadString(doc, "listen", "", config.listen));
  RETURN_IF_ERROR(ReadString(doc, "metrics_listen", "", config.metrics_listen));
  RETURN_IF_ERROR(ReadString(doc, "health_listen", "", config.health_listen));
  if (auto backends = doc.find("backends"); backends != doc.end()) {
    RETURN_IF_ERROR(ParseBackends(*backends, config));
  }
  if (auto queue = doc.find("queue"); queue != doc.end()) {
    RETURN_IF_ERROR(ParseQueue(*queue, config));
  }
  if (auto streams = doc.find("streams"); streams != doc.end()) {
    RETURN_IF_ERROR(ParseStreams(*streams, config));
  }
  if (auto limits = doc.find("limits"); limits != doc.end()) {
    RETURN_IF_ERROR(OnlyKeys(*limits, "limits", {"max_message_bytes", "max_points"}));
    RETURN_IF_ERROR(
        ReadInt(*limits, "max_message_bytes", "limits.", 1024, 1 << 30, config.max_message_bytes));
    RETURN_IF_ERROR(ReadInt(*limits, "max_points", "limits.", 6, 1 << 20, config.max_points));
  }
  RETURN_IF_ERROR(
      ReadDouble(doc, "default_threshold_px", "", 1e-6, 1e6, config.default_threshold_px));
  RETURN_IF_ERROR(ReadInt(doc, "drain_deadline_ms", "", 0, 3600 * 1000, config.drain_deadline_ms));
  RETURN_IF_ERROR(ReadInt(doc, "memory_release_interval_ms", "", 0, 3600 * 1000,
                          config.memory_release_interval_ms));
  RETURN_IF_ERROR(ReadString(doc, "models_dir", "", config.models_dir));
  ResolvePath(base_dir, config.models_dir);
  if (auto tls = doc.find("tls"); tls != doc.end()) {
    RETURN_IF_ERROR(ParseTls(*tls, base_dir, config));
  }
  if (auto auth = doc.find("auth"); auth != doc.end()) {
    RETURN_IF_ERROR(ParseAuth(*auth, base_dir, config));
  }
  RETURN_IF_ERROR(ValidateDaemonConfig(config));
  return config;
}

}  // namespace

absl::Status ValidateDaemonConfig(const DaemonConfig& config) {
  if (config.listen.empty()) return Bad("listen", "must be HOST:PORT or unix:PATH");
  if (config.backends.empty()) return Bad("backends", "must name at least one backend");
  const std::vector<std::string> known = backends::BackendNames();
  std::set<std::string> seen;
  for (const BackendPoolConfig& pool : config.backends) {
    if (std::find(known.begin(), known.end(), pool.name) == known.end()) {
      return Bad("backends", absl::StrCat("names unknown backend '", pool.name, "'"));
    }
    if (!seen.insert(pool.name).second) {
      return Bad("backends", absl::StrCat("names '", pool.name, "' twice"));
    }
    if (pool.workers < 1) return Bad("backends", "workers must be >= 1");
    if (pool.name == "cpu") {
      if (pool.settings != "v2" && pool.settings != "paper" && pool.settings != "halting" &&
          pool.settings != "fast") {
        return Bad("backends", "cpu settings must be v2, paper, halting or fast");
      }
    } else if (pool.name == "loihi2") {
      if (!pool.settings.empty() && pool.settings != "v2" && pool.settings != "paper") {
        return Bad("backends", "loihi2 settings must be v2 or paper");
      }
    } else if (!pool.settings.empty()) {
      return Bad("backends", absl::StrCat("'", pool.name, "' takes no settings"));
    }
  }
  if (config.default_priority < 1 || config.default_priority > config.priority_levels) {
    return Bad("queue.default_priority", "must be one of the priority levels");
  }
  if (config.max_queued_per_client > config.max_queued) {
    return Bad("queue.max_queued_per_client", "must not exceed max_queued");
  }
  if (config.tls_cert_file.empty() != config.tls_key_file.empty()) {
    return Bad("tls", "needs both cert_file and key_file");
  }
  if (config.require_client_cert && config.tls_client_ca_file.empty()) {
    return Bad("tls.require_client_cert", "needs client_ca_file");
  }
  if (!config.tls_client_ca_file.empty() && config.tls_cert_file.empty()) {
    return Bad("tls.client_ca_file", "needs cert_file and key_file");
  }
  std::set<std::string> tokens;
  for (const TokenConfig& token : config.tokens) {
    if (token.token.size() < 16) return Bad("auth.tokens", "each token must have >= 16 characters");
    if (token.client.empty()) return Bad("auth.tokens", "each token needs a client name");
    if (!tokens.insert(token.token).second) return Bad("auth.tokens", "holds a token twice");
    for (int level : token.priorities) {
      if (level < 1 || level > config.priority_levels) {
        return Bad("auth.tokens", absl::StrCat("priority ", level, " is not a level"));
      }
    }
  }
  return absl::OkStatus();
}

absl::StatusOr<DaemonConfig> ParseDaemonConfig(const std::string& json_text) {
  return ParseDocument(json_text, std::filesystem::current_path());
}

absl::StatusOr<DaemonConfig> LoadDaemonConfig(const std::string& path) {
  absl::StatusOr<std::string> text = io::ReadTextFile(path);
  if (!text.ok()) return absl::NotFoundError(absl::StrCat("cannot read config file ", path));
  return ParseDocument(*text, std::filesystem::path(path).parent_path());
}

}  // namespace neuropose::server
