// Threads that decode and stack streams' event chunks, off gRPC's callback threads. A chunk can
// cost tens of milliseconds (its events, and its first touch of a sensor's frame pages), and
// gRPC 1.51 runs every callback of the server, health checks included, on about one thread per
// core: fed there, one client's chunks delayed every other call (docs/results.md, "Hostile
// input"). Tasks run first in, first out; a stream has at most one queued at a time (it reads its
// next frame only once its chunk is fed), so streams are fed in turn.
#pragma once

#include <deque>
#include <functional>
#include <thread>
#include <vector>

#include "base/mutex.h"

namespace neuropose::server {

class FeedThreads {
 public:
  // `threads` >= 1, at the access queue's worker priority (nice), like the other work that
  // computes for a while.
  explicit FeedThreads(int threads);
  // Runs every task still queued, then joins the threads.
  ~FeedThreads();
  FeedThreads(const FeedThreads&) = delete;
  FeedThreads& operator=(const FeedThreads&) = delete;

  void Post(std::function<void()> task);

 private:
  void Loop();

  base::Mutex mu_;
  base::CondVar ready_;
  std::deque<std::function<void()>> tasks_ ABSL_GUARDED_BY(mu_);
  bool stopping_ ABSL_GUARDED_BY(mu_) = false;
  std::vector<std::thread> threads_;
};

}  // namespace neuropose::server
