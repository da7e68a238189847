#include "server/client_identity.h"

#include <algorithm>

namespace neuropose::server {
namespace {

// Compares without an early exit so that response time does not reveal a token's prefix.
bool ConstantTimeEquals(const std::string& a, const std::string& b) {
  if (a.size() != b.size()) return false;
  unsigned char diff = 0;
  for (size_t i = 0; i < a.size(); ++i) {
    diff |= static_cast<unsigned char>(a[i]) ^ static_cast<unsigned char>(b[i]);
  }
  return diff == 0;
}

}  // namespace

bool ClientIdentity::MayUse(int priority) const {
  return priorities.empty() ||
         std::find(priorities.begin(), priorities.end(), priority) != priorities.end();
}

ClientAuthenticator::ClientAuthenticator(const std::vector<TokenConfig>& tokens) {
  for (const TokenConfig& token : tokens) {
    tokens_.emplace_back(token.token, ClientIdentity{.client = token.client,
                                                     .priorities = token.priorities,
                                                     .weight = token.weight});
  }
}

absl::StatusOr<ClientIdentity> ClientAuthenticator::Authenticate(const std::string& authorization,
                                                                 const std::string& claimed,
                                                                 const std::string& peer) const {
  if (tokens_.empty()) {
    ClientIdentity anonymous;
    anonymous.client = claimed.empty() ? peer : claimed.substr(0, 128);
    return anonymous;
  }
  if (authorization.empty()) {
    return absl::UnauthenticatedError("missing 'authorization: Bearer <token>' metadata");
  }
  constexpr char kScheme[] = "Bearer ";
  if (authorization.rfind(kScheme, 0) != 0) {
    return absl::UnauthenticatedError("authorization must be 'Bearer <token>'");
  }
  const std::string token = authorization.substr(sizeof kScheme - 1);
  const ClientIdentity* found = nullptr;
  for (const auto& [known, identity] : tokens_) {
    if (ConstantTimeEquals(known, token)) found = &identity;
  }
  if (found == nullptr) return absl::UnauthenticatedError("unknown token");
  return *found;
}

}  // namespace neuropose::server
