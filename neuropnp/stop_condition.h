// When a solve should give up before its schedule ends: its job's deadline passed, or its
// caller went away. The solver checks it before each batch of hypotheses and each
// local-optimization round, so a solve stops within one hypothesis's work (K x G steps) and
// its worker is free for the next job.
#pragma once

#include <atomic>

#include "absl/status/status.h"
#include "absl/strings/str_cat.h"
#include "absl/time/clock.h"
#include "absl/time/time.h"

namespace neuropose::neuropnp {

class StopCondition {
 public:
  // Never stops.
  StopCondition() = default;
  // Stops at `deadline`, or once `*cancelled` is true (when given; it must outlive the solve).
  StopCondition(absl::Time deadline, const std::atomic<bool>* cancelled)
      : deadline_(deadline), cancelled_(cancelled) {}

  // OK to go on; else DEADLINE_EXCEEDED or CANCELLED saying how far the solve got.
  absl::Status Check(int hypotheses_done, int hypotheses_planned) const {
    if (cancelled_ != nullptr && cancelled_->load(std::memory_order_relaxed)) {
      return absl::CancelledError(absl::StrCat("cancelled after ", hypotheses_done, " of ",
                                               hypotheses_planned, " hypotheses"));
    }
    if (deadline_ != absl::InfiniteFuture() && absl::Now() >= deadline_) {
      return absl::DeadlineExceededError(absl::StrCat("the deadline passed after ", hypotheses_done,
                                                      " of ", hypotheses_planned,
                                                      " hypotheses; the solve was stopped"));
    }
    return absl::OkStatus();
  }

 private:
  absl::Time deadline_ = absl::InfiniteFuture();
  const std::atomic<bool>* cancelled_ = nullptr;
};

}  // namespace neuropose::neuropnp
