// Names the calling thread, as `top -H`, /proc/PID/task/*/comm and debuggers show it, so that an
// operator (and bench/soak.sh) can tell the daemon's threads from gRPC's. Linux keeps 15 bytes;
// the rest is cut.
#pragma once

#include <string>
#include <string_view>

#include <pthread.h>

namespace neuropose::base {

inline void NameThisThread(std::string_view name) {
  constexpr size_t kMaxLength = 15;
  const std::string kept(name.substr(0, kMaxLength));
  (void)pthread_setname_np(pthread_self(), kept.c_str());
}

}  // namespace neuropose::base
