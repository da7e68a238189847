#include "server/feed_threads.h"

#include "base/thread_name.h"
#include "scheduler/access_queue.h"

namespace neuropose::server {

FeedThreads::FeedThreads(int threads) {
  for (int i = 0; i < threads; ++i) threads_.emplace_back([this] { Loop(); });
}

FeedThreads::~FeedThreads() {
  {
    base::MutexLock lock(&mu_);
    stopping_ = true;
  }
  ready_.SignalAll();
  for (std::thread& thread : threads_) thread.join();
}

void FeedThreads::Post(std::function<void()> task) {
  {
    base::MutexLock lock(&mu_);
    tasks_.push_back(std::move(task));
  }
  ready_.Signal();
}

void FeedThreads::Loop() {
  scheduler::LowerThisThreadToWorkerPriority();
  base::NameThisThread("np-feed");
  mu_.Lock();
  while (true) {
    while (tasks_.empty() && !stopping_) ready_.Wait(&mu_);
    if (tasks_.empty()) break;  // stopping, and nothing is left
    std::function<void()> task = std::move(tasks_.front());
    tasks_.pop_front();
    mu_.Unlock();
    task();
    mu_.Lock();
  }
  mu_.Unlock();
}

}  // namespace neuropose::server
