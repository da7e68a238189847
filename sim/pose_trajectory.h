// A camera-object pose trajectory: keyframes in time, interpolated on SE(3) between them.
#pragma once

#include <cstdint>
#include <vector>

#include "absl/status/statusor.h"
#include "geometry/types.h"

namespace neuropose::sim {

struct PoseKeyframe {
  int64_t t_us = 0;
  geometry::Pose pose;  // object to camera, as everywhere in neuropose
};

class PoseTrajectory {
 public:
  // Invariants checked here: at least one keyframe, times strictly increasing, rotations
  // orthonormal to 1e-4 (then re-orthonormalized), finite translations. INVALID_ARGUMENT
  // naming the keyframe otherwise.
  static absl::StatusOr<PoseTrajectory> Create(std::vector<PoseKeyframe> keyframes);

  // The pose at `t_us`: the screw motion between the keyframes around it
  // (geometry::InterpolatePose), held constant before the first and after the last.
  geometry::Pose At(int64_t t_us) const;

  int64_t start_us() const { return keyframes_.front().t_us; }
  int64_t end_us() const { return keyframes_.back().t_us; }
  const std::vector<PoseKeyframe>& keyframes() const { return keyframes_; }

 private:
  explicit PoseTrajectory(std::vector<PoseKeyframe> keyframes) : keyframes_(std::move(keyframes)) {}
  std::vector<PoseKeyframe> keyframes_;
};

}  // namespace neuropose::sim
