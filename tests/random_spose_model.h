// A small SPose model with random weights for the built-in scene's camera, without a test
// framework: what the daemon's event-path tests and the API fuzzer (fuzz/api_fuzzer.cc) serve.
#pragma once

#include <random>
#include <string>

#include "absl/status/statusor.h"
#include "io/json_numbers.h"
#include "sim/default_scene.h"
#include "spose/model_file.h"
#include "tests/spose_networks.h"

namespace neuropose::server {

// Random weights on the 8-bit grid (the landmarks are noise, which is all the plumbing needs),
// saved as `root/testnet`; returns that directory.
inline absl::StatusOr<std::string> WriteRandomSPoseModel(const std::string& root) {
  const sim::Scene scene = sim::DefaultScene();
  spose::SPoseNetwork net =
      spose::SmallSPose({.input_height = 65,
                         .input_width = 87,
                         .input_pool = 4,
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
  model.metadata["camera"] = {{"width", scene.camera.width},
                              {"height", scene.camera.height},
                              {"K", io::NumberRows(scene.camera.intrinsics.K)}};
  nlohmann::json points = nlohmann::json::array();
  for (const Eigen::Vector3d& X : scene.landmarks) points.push_back({X.x(), X.y(), X.z()});
  model.metadata["points3d"] = points;
  const std::string dir = root + "/testnet";
  if (absl::Status saved = spose::SaveModel(model, dir); !saved.ok()) return saved;
  return dir;
}

}  // namespace neuropose::server
