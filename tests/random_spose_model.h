// A small SPose model with random weights for the built-in scene's camera, without a test
// framework: what the daemon's event-path tests and the API fuzzer (fuzz/api_fuzzer.cc) serve.
#pragma once

#include <random>
#include <string>

#include "absl/status/statusor.h"
#include "base/status_macros.h"
#include "io/json_numbers.h"
#include "sim/default_scene.h"
#include "spose/model_file.h"
#include "tests/spose_networks.h"

namespace neuropose::test_support {

// Random weights on the 8-bit grid (the landmarks are noise, which is all the plumbing needs),
// saved as `root/testnet`; returns that directory. The sensor is the built-in scene's camera
// (346 x 260, pooled by 4), or `width` x `height` (pooled by 2, the camera's K scaled to it).
inline absl::StatusOr<std::string> WriteRandomSPoseModel(const std::string& root, int width = 0,
                                                         int height = 0) {
  const sim::Scene scene = sim::DefaultScene();
  const bool own_sensor = width > 0 && height > 0;
  const int sensor_width = own_sensor ? width : scene.camera.width;
  const int sensor_height = own_sensor ? height : scene.camera.height;
  const int pool = own_sensor ? 2 : 4;
  Eigen::Matrix3d K = scene.camera.intrinsics.K;
  K.row(0) *= static_cast<double>(sensor_width) / scene.camera.width;
  K.row(1) *= static_cast<double>(sensor_height) / scene.camera.height;
  spose::SPoseNetwork net =
      spose::SmallSPose({.input_height = (sensor_height + pool - 1) / pool,
                         .input_width = (sensor_width + pool - 1) / pool,
                         .input_pool = pool,
                         .landmarks = static_cast<int>(scene.landmarks.size())},
                        4);
  std::mt19937 rng(3);
  const auto fill = [&](std::vector<float>& v) {
    for (float& w : v) w = spose::DyadicWeight(rng) * 0.5f;
  };
  fill(net.stem.weights);
  for (spose::SewBlock& b : net.blocks) {
    for (spose::ConvLayer& c : b.main) fill(c.weights);
    if (b.has_downsample) fill(b.downsample.weights);
  }
  fill(net.final_conv.weights);
  fill(net.heads.x_weights);
  fill(net.heads.y_weights);
  spose::SPoseModel model{net, nlohmann::json::object()};
  model.metadata["object"] = "test: random weights";
  model.metadata["camera"] = {
      {"width", sensor_width}, {"height", sensor_height}, {"K", io::NumberRows(K)}};
  nlohmann::json points = nlohmann::json::array();
  for (const Eigen::Vector3d& X : scene.landmarks) points.push_back({X.x(), X.y(), X.z()});
  model.metadata["points3d"] = points;
  const std::string dir = root + "/testnet";
  RETURN_IF_ERROR(spose::SaveModel(model, dir));
  return dir;
}

}  // namespace neuropose::test_support
