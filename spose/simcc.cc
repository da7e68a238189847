#include "spose/simcc.h"

#include <algorithm>
#include <cmath>

namespace neuropose::spose {
namespace {

// Argmax and its softmax probability.
std::pair<int, double> ArgmaxProbability(std::span<const float> logits) {
  const auto best = std::max_element(logits.begin(), logits.end());
  double sum = 0;
  for (const float v : logits) sum += std::exp(static_cast<double>(v - *best));
  return {static_cast<int>(best - logits.begin()), 1.0 / sum};
}

}  // namespace

int SensorToBin(double u, const SimccGeometry& g) {
  const double input = (u - (g.input_pool - 1) / 2.0) / g.input_pool;
  return static_cast<int>(std::lround(input * g.split_ratio));
}

double BinToSensor(double bin, const SimccGeometry& g) {
  return bin / g.split_ratio * g.input_pool + (g.input_pool - 1) / 2.0;
}

std::vector<DecodedLandmark> DecodeSimcc(std::span<const float> x_logits,
                                         std::span<const float> y_logits, int landmarks,
                                         const SimccGeometry& geometry) {
  std::vector<DecodedLandmark> out(static_cast<size_t>(landmarks));
  if (landmarks < 1) return out;
  const size_t x_bins = x_logits.size() / static_cast<size_t>(landmarks);
  const size_t y_bins = y_logits.size() / static_cast<size_t>(landmarks);
  for (size_t l = 0; l < out.size(); ++l) {
    const auto [bx, px] = ArgmaxProbability(x_logits.subspan(l * x_bins, x_bins));
    const auto [by, py] = ArgmaxProbability(y_logits.subspan(l * y_bins, y_bins));
    out[l].point = {BinToSensor(bx, geometry), BinToSensor(by, geometry)};
    out[l].confidence = px * py;
  }
  return out;
}

}  // namespace neuropose::spose
