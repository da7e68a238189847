// Smooth sequences of PnP problems with known truth, for tracking: one object moving as a
// robot sees it (turning and drifting, never jumping), seen at a fixed frame rate, with noise,
// outliers, and optional dropped frames, outlier bursts and an occlusion.
#pragma once

#include <cstdint>
#include <vector>

#include "eval/instances.h"

namespace neuropose::eval {

struct TrackingSequenceOptions {
  int points = 25;  // landmarks in a cube of `object_size` (m)
  double object_size = 1.0;
  double distance = 4.0;  // of the object's centre from the camera, m (varies ±15%)
  double frames_per_s = 30;
  double duration_s = 3;
  double turn_deg_per_s = 30;  // the mean rotation rate; it varies ±50% along the sequence
  double sigma_px = 1.0;
  double outlier_ratio = 0.3;  // outliers displaced 10-50 px, as RandomCubeInstances
  double threshold_px = 3.0;
  // Every k-th frame is left out (0: none): what a robot's dropped frames look like.
  int drop_every = 0;
  // Frames in [burst_start_s, burst_start_s + burst_s) have burst_outlier_ratio outliers.
  double burst_start_s = 0, burst_s = 0, burst_outlier_ratio = 0.7;
  // Frames in [occlusion_start_s, occlusion_start_s + occlusion_s) show no object: every
  // correspondence is an image point anywhere in the 640x480 image.
  double occlusion_start_s = 0, occlusion_s = 0;
};

struct SequenceFrame {
  PnPInstance instance;  // problem, truth, outlier flags
  int64_t t_us = 0;
  bool visible = true;  // false inside the occlusion
};

// The frames of one sequence; `seed` draws the object, the motion and the noise.
std::vector<SequenceFrame> SmoothSequence(const TrackingSequenceOptions& options, uint64_t seed);

}  // namespace neuropose::eval
