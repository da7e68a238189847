// SPose models on disk: a directory with `model.json` (the architecture, the tensors' names
// and sizes in order, and free-form metadata: camera, landmarks and where they come from, the
// training command and seed, validation figures) and `weights.bin` (every tensor as
// little-endian float32, back to back, in the order model.json lists them).
//
// model.json:
//   {"format": "neuropose-spose-1",
//    "input": {"height", "width", "pool", "scale", "frames"}, "threshold",
//    "neuron": "iaf"|"relu" (optional: iaf),
//    "stem": CONV, "stem_max_pool": bool,
//    "blocks": [{"name", "connect": "add"|"iand", "main": [CONV, ...], "downsample": CONV|null}],
//    "final": CONV, "heads": {"landmarks", "x_bins", "y_bins", "split_ratio"},
//    "tensors": [{"name", "size"}, ...], "metadata": {...}}
//   CONV = {"name", "in", "out", "kernel", "stride", "padding"}
// Tensor order: stem weight, bias; each block's main convolutions' weight, bias, then its
// downsample's; final; heads x weight, x bias, y weight, y bias. Weights in the layouts of
// spose/network.h.
#pragma once

#include <string>

#include <nlohmann/json.hpp>

#include "absl/status/status.h"
#include "absl/status/statusor.h"
#include "spose/network.h"

namespace neuropose::spose {

struct SPoseModel {
  SPoseNetwork network;
  nlohmann::json metadata = nlohmann::json::object();
};

// Writes model.json and weights.bin into `directory` (created if missing).
absl::Status SaveModel(const SPoseModel& model, const std::string& directory);

// Reads and validates a model: NOT_FOUND for missing files, INVALID_ARGUMENT naming the field,
// tensor or layer that is wrong (a weights file of the wrong size included).
absl::StatusOr<SPoseModel> LoadModel(const std::string& directory);

}  // namespace neuropose::spose
