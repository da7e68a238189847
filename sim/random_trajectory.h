// Random object motion in front of a camera, for training and held-out evaluation data: a
// random attitude (over SO(3), near given ones, or standing upright at any yaw), a position whose
// centre projects within the middle 60% of the image at a depth in [min_depth, max_depth], then a
// constant screw motion over the duration.
#pragma once

#include <cstdint>
#include <optional>
#include <random>
#include <vector>

#include <Eigen/Core>

#include "objects/camera.h"
#include "sim/pose_trajectory.h"
#include "sim/scene.h"

namespace neuropose::sim {

struct RandomMotionOptions {
  int64_t duration_us = 300'000;
  double min_depth = 4.5, max_depth = 7.0;  // in the mesh's unit
  double max_angular_rate = 2.0;            // rad/s
  double min_angular_rate = 0;              // the rate is uniform in [min, max]
  double max_speed = 1.0;                   // units/s, mostly across the view
  // When not empty, the starting attitude is one of these (uniformly chosen) turned by an angle
  // uniform in [0, attitude_spread_deg] about a uniform axis (a mission's attitudes, e.g. the
  // FRESH annotations); otherwise uniform over SO(3).
  std::vector<Eigen::Matrix3d> start_attitudes;
  double attitude_spread_deg = 0;
  // When set (and start_attitudes empty), the object stands upright: this object-frame axis
  // points up in the image (camera -y), turned about itself by a uniform yaw, then tilted by
  // an angle uniform in [0, max_tilt_deg] about a uniform horizontal axis (camera x-z plane):
  // a camera on an arm looking at an object on a table.
  std::optional<Eigen::Vector3d> upright_axis;
  double max_tilt_deg = 0;
};

// Draws from `rng` in a fixed order, so a seed gives the same trajectory everywhere.
PoseTrajectory RandomTrajectory(const objects::Camera& camera, const RandomMotionOptions& options,
                                std::mt19937_64& rng);

}  // namespace neuropose::sim
