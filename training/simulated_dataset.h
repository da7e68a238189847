// Training and validation stacks for SPose from the event simulator: random trajectories of a
// scene's object, simulated (sim/event_simulator.h), stacked (events::EventStacker) and
// labelled with the landmarks' SimCC bins from the simulator's truth.
#pragma once

#include <cstdint>
#include <vector>

#include "sim/object_catalog.h"
#include "spose/network.h"

namespace neuropose::training {

struct DatasetOptions {
  int sequences = 100;
  int stack_stride = 2;            // frames between the stacks taken from a sequence
  double max_shot_noise_hz = 2.0;  // per sequence, uniform in [0, this]
  uint64_t seed = 1;
};

struct Dataset {
  int frames = 0, height = 0, width = 0, landmarks = 0;
  // Per sample: the pooled input [J][2][H][W] (float counts) and the labels, bins per landmark
  // (-1 where the landmark falls outside the input).
  std::vector<std::vector<float>> inputs;
  std::vector<std::vector<int64_t>> x_bins, y_bins;
  // Per sample: the landmarks' sensor coordinates [L][2], inside the input or not (augmentation
  // moves them, then bins them again).
  std::vector<std::vector<float>> points;
  int64_t events = 0;
};

// `object` gives the mesh, landmarks, camera and the random motion (trajectory length, depths,
// rates, attitudes); `network` the input size, pooling, frames and bins.
Dataset SimulateDataset(const sim::SimObject& object, const spose::SPoseNetwork& network,
                        const DatasetOptions& options);

}  // namespace neuropose::training
