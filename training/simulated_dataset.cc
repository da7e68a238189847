#include "training/simulated_dataset.h"

#include <cmath>
#include <map>
#include <random>

#include "events/event_stack.h"
#include "objects/symmetry.h"
#include "sim/event_simulator.h"
#include "sim/random_trajectory.h"
#include "spose/input_frames.h"
#include "spose/simcc.h"

namespace neuropose::training {

Dataset SimulateDataset(const sim::SimObject& object, const spose::SPoseNetwork& network,
                        const DatasetOptions& o) {
  Dataset data;
  data.frames = network.frames;
  data.height = network.input_height;
  data.width = network.input_width;
  data.landmarks = network.heads.landmarks;
  std::mt19937_64 rng(o.seed);
  std::uniform_real_distribution<double> unit(0, 1);
  const spose::SimccGeometry geometry{network.heads.split_ratio, network.input_pool};
  std::vector<float> hwc;
  // A symmetric object's views are labelled in their canonical copy (objects/symmetry.h).
  const objects::CanonicalLabels labels(object.symmetry, object.landmarks);
  for (int s = 0; s < o.sequences; ++s) {
    const sim::Scene sequence =
        object.Along(sim::RandomTrajectory(object.camera, object.motion, rng));
    sim::SimulationOptions options;
    options.frames = network.frames;
    options.stride = o.stack_stride;
    options.contrast.seed = rng();
    options.contrast.shot_noise_rate_hz = o.max_shot_noise_hz * unit(rng);
    absl::StatusOr<sim::SimulationStats> stats = sim::SimulateStacks(
        sequence, options, [&](const events::EventStack& stack, const sim::TruthRecord& truth) {
          std::vector<float> input(static_cast<size_t>(data.frames) * 2 * data.height * data.width);
          for (int j = 0; j < stack.frames; ++j) {
            spose::PoolFrame(stack, j, network.input_pool, network.input_scale, hwc);
            // [y][x][c] -> [j][c][y][x]
            for (int y = 0; y < data.height; ++y) {
              for (int x = 0; x < data.width; ++x) {
                for (int c = 0; c < 2; ++c) {
                  input[((static_cast<size_t>(j) * 2 + c) * data.height + y) * data.width + x] =
                      hwc[(static_cast<size_t>(y) * data.width + x) * 2 + c];
                }
              }
            }
          }
          std::vector<int64_t> xb, yb;
          std::vector<float> points;
          for (const Eigen::Vector2d& p : labels.Of(truth.pose.R, truth.points2d)) {
            points.push_back(static_cast<float>(p.x()));
            points.push_back(static_cast<float>(p.y()));
            const int bx = spose::SensorToBin(p.x(), geometry);
            const int by = spose::SensorToBin(p.y(), geometry);
            const bool inside =
                bx >= 0 && bx < network.heads.x_bins && by >= 0 && by < network.heads.y_bins;
            xb.push_back(inside ? bx : -1);
            yb.push_back(inside ? by : -1);
          }
          data.inputs.push_back(std::move(input));
          data.x_bins.push_back(std::move(xb));
          data.y_bins.push_back(std::move(yb));
          data.points.push_back(std::move(points));
        });
    if (stats.ok()) data.events += stats->events;
  }
  return data;
}

}  // namespace neuropose::training
