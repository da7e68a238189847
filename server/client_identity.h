// Who is calling: bearer tokens mapped to client identities and the priority levels they may
// use. Without configured tokens every caller is accepted and named by its
// x-neuropose-client header, else by its peer address (fair share then trusts the caller).
#pragma once

#include <map>
#include <string>
#include <vector>

#include "absl/status/statusor.h"
#include "server/daemon_config.h"

namespace neuropose::server {

inline constexpr char kClientHeader[] = "x-neuropose-client";

struct ClientIdentity {
  std::string client;
  std::vector<int> priorities;  // allowed levels; empty = all
  double weight = 1;
  bool MayUse(int priority) const;
};

class ClientAuthenticator {
 public:
  explicit ClientAuthenticator(const std::vector<TokenConfig>& tokens);

  bool enabled() const { return !tokens_.empty(); }

  // `authorization` is the request's authorization header (empty when absent), `claimed` its
  // x-neuropose-client header. UNAUTHENTICATED for a missing, malformed or unknown token when
  // tokens are configured.
  absl::StatusOr<ClientIdentity> Authenticate(const std::string& authorization,
                                              const std::string& claimed,
                                              const std::string& peer) const;

 private:
  std::vector<std::pair<std::string, ClientIdentity>> tokens_;
};

}  // namespace neuropose::server
