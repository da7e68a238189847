#include "pipeline/executor_pool.h"

#include "base/status_macros.h"
#include "pipeline/stack_pose.h"

namespace neuropose::pipeline {

std::shared_ptr<SPoseExecutorPool> SPoseExecutorPool::Create(
    std::shared_ptr<const PoseModel> model) {
  return std::shared_ptr<SPoseExecutorPool>(new SPoseExecutorPool(std::move(model)));
}

SPoseExecutorPool::Lease::~Lease() {
  if (pool_ != nullptr && executor_ != nullptr) pool_->Return(backend_, std::move(executor_));
}

absl::StatusOr<SPoseExecutorPool::Lease> SPoseExecutorPool::Acquire(std::string_view backend) {
  {
    std::lock_guard lock(mu_);
    if (auto it = idle_.find(backend); it != idle_.end() && !it->second.empty()) {
      std::unique_ptr<spose::SPoseExecutor> executor = std::move(it->second.back());
      it->second.pop_back();
      return Lease(shared_from_this(), std::string(backend), std::move(executor));
    }
  }
  // Built outside the lock: other callers need not wait for it.
  ASSIGN_OR_RETURN(std::unique_ptr<spose::SPoseExecutor> executor,
                   MakeSPoseExecutor(model_->spose.network, backend));
  return Lease(shared_from_this(), std::string(backend), std::move(executor));
}

void SPoseExecutorPool::Return(const std::string& backend,
                               std::unique_ptr<spose::SPoseExecutor> executor) {
  std::lock_guard lock(mu_);
  idle_[backend].push_back(std::move(executor));
}

}  // namespace neuropose::pipeline
