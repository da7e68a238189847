// A named thread that runs a task every `interval` until it is destroyed: the daemon's idle-stream
// reaper and its memory release.
#pragma once

#include <functional>
#include <string>
#include <thread>
#include <utility>

#include "absl/time/clock.h"
#include "absl/time/time.h"
#include "base/mutex.h"
#include "base/thread_name.h"

namespace neuropose::base {

class PeriodicThread {
 public:
  // The first run is one interval after construction. interval > 0.
  PeriodicThread(std::string name, absl::Duration interval, std::function<void()> task)
      : task_(std::move(task)), thread_([this, name = std::move(name), interval] {
          NameThisThread(name);
          Loop(interval);
        }) {}
  // Stops and joins the thread within one wake-up (not one interval), after the run in progress.
  ~PeriodicThread() {
    {
      MutexLock lock(&mu_);
      stopping_ = true;
    }
    wake_.SignalAll();
    thread_.join();
  }
  PeriodicThread(const PeriodicThread&) = delete;
  PeriodicThread& operator=(const PeriodicThread&) = delete;

  // Runs of the task so far.
  int runs() const {
    MutexLock lock(&mu_);
    return runs_;
  }

 private:
  void Loop(absl::Duration interval) {
    for (;;) {
      {
        MutexLock lock(&mu_);
        const absl::Time next = absl::Now() + interval;
        while (!stopping_ && absl::Now() < next) wake_.WaitWithDeadline(&mu_, next);
        if (stopping_) return;
      }
      task_();
      MutexLock lock(&mu_);
      ++runs_;
    }
  }

  const std::function<void()> task_;
  mutable Mutex mu_;
  CondVar wake_;
  bool stopping_ ABSL_GUARDED_BY(mu_) = false;
  int runs_ ABSL_GUARDED_BY(mu_) = 0;
  std::thread thread_;  // last: it starts once the rest exists
};

}  // namespace neuropose::base
