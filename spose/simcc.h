// SimCC coordinates (Li et al., ECCV 2022): a landmark's x (y) is a class among x_bins (y_bins)
// bins of 1/k input pixel each. Bin b is input coordinate b / k (pixel centres at integers);
// input pixel i covers sensor pixels [i·p, (i + 1)·p) for input_pool p, so sensor coordinate
// u = (b / k)·p + (p - 1) / 2.
#pragma once

#include <span>
#include <vector>

#include <Eigen/Core>

namespace neuropose::spose {

struct SimccGeometry {
  double split_ratio = 2.0;  // k
  int input_pool = 1;        // p
};

// The bin of a sensor coordinate (nearest; may lie outside [0, bins) for points off the input).
int SensorToBin(double u, const SimccGeometry& geometry);
double BinToSensor(double bin, const SimccGeometry& geometry);

struct DecodedLandmark {
  Eigen::Vector2d point;  // sensor pixels
  // The softmax probability of the chosen x and y bins, multiplied: 1 for a certain network.
  double confidence = 0;
};

// Per landmark, the argmax of its x and y logits ([landmarks][x_bins], [landmarks][y_bins]).
std::vector<DecodedLandmark> DecodeSimcc(std::span<const float> x_logits,
                                         std::span<const float> y_logits, int landmarks,
                                         const SimccGeometry& geometry);

}  // namespace neuropose::spose
