// The shipped SPose models (models/*/ with a check.json): the C++ cpu executor, both
// convolution modes, and the loihi2 executor's integer datapath reproduce the trainer's logits
// on the trainer's stored stacks exactly (quantized weights and integer counts make every sum
// exact in float32, and nothing wraps or saturates in 24 bits); the ReLU comparison model's
// float logits to 1e-4 of the largest, on cpu only. Skips when no model is shipped;
// $NEUROPOSE_SPOSE_MODELS points elsewhere (e.g. a fresh training run).
#include <algorithm>
#include <cmath>
#include <cstdlib>
#include <filesystem>
#include <fstream>

#include <gtest/gtest.h>
#include <nlohmann/json.hpp>

#include "backends/cpu/spose_cpu_executor.h"
#include "backends/loihi2/spose_loihi2_executor.h"
#include "spose/model_file.h"

namespace neuropose::spose {
namespace {

std::vector<std::string> ModelsWithChecks() {
  const char* dir = std::getenv("NEUROPOSE_SPOSE_MODELS");
  const std::filesystem::path root = dir != nullptr ? dir : NEUROPOSE_MODELS_DIR;
  std::vector<std::string> found;
  if (!std::filesystem::is_directory(root)) return found;
  for (const auto& entry : std::filesystem::directory_iterator(root)) {
    if (std::filesystem::exists(entry.path() / "check.json")) found.push_back(entry.path());
  }
  return found;
}

TEST(SPoseModels, ExecutorsReproduceTheTrainersLogits) {
  const std::vector<std::string> models = ModelsWithChecks();
  if (models.empty()) GTEST_SKIP() << "no model with a check.json under models/";
  for (const std::string& dir : models) {
    absl::StatusOr<SPoseModel> model = LoadModel(dir);
    ASSERT_TRUE(model.ok()) << model.status();
    // The check stacks are already pooled: run a copy that takes them as they are.
    SPoseNetwork network = model->network;
    network.input_pool = 1;
    network.input_scale = 1;
    const nlohmann::json checks = nlohmann::json::parse(std::ifstream(dir + "/check.json"));
    ASSERT_FALSE(checks.empty()) << dir;
    const int J = network.frames, H = network.input_height, W = network.input_width;
    std::vector<std::unique_ptr<SPoseExecutor>> executors;
    executors.push_back(std::make_unique<backends::cpu::SPoseCpuExecutor>(
        network, backends::cpu::ConvMode::kEventDriven));
    executors.push_back(std::make_unique<backends::cpu::SPoseCpuExecutor>(
        network, backends::cpu::ConvMode::kDenseIm2col));
    const bool relu = network.neuron == Neuron::kRelu;
    absl::StatusOr<std::unique_ptr<backends::loihi2::SPoseLoihi2Executor>> loihi =
        backends::loihi2::SPoseLoihi2Executor::Create(network);
    if (relu) {
      EXPECT_FALSE(loihi.ok()) << dir << ": a ReLU network has no loihi2 execution";
    } else {
      ASSERT_TRUE(loihi.ok()) << loihi.status();
      EXPECT_EQ((*loihi)->requantized(), 0) << dir << ": QAT weights lie on the 8-bit grid";
      executors.push_back(*std::move(loihi));
    }
    for (const std::unique_ptr<SPoseExecutor>& executor : executors) {
      for (const nlohmann::json& check : checks) {
        std::vector<float> data(static_cast<size_t>(J) * 2 * H * W, 0.f);
        for (const auto& entry : check["input_nonzero"]) {
          data[entry[0].get<size_t>()] = entry[1].get<float>();
        }
        std::vector<int64_t> frame_events(static_cast<size_t>(J));
        events::EventStack stack;
        stack.frames = J;
        stack.height = H;
        stack.width = W;
        stack.data = data;
        stack.frame_events = frame_events;
        absl::StatusOr<SPoseOutput> out = executor->Run(stack);
        ASSERT_TRUE(out.ok()) << out.status();
        const std::vector<float> x = check["x_logits"].get<std::vector<float>>();
        const std::vector<float> y = check["y_logits"].get<std::vector<float>>();
        ASSERT_EQ(out->x_logits.size(), x.size());
        ASSERT_EQ(out->y_logits.size(), y.size());
        double worst = 0, largest = 0;
        for (size_t i = 0; i < x.size(); ++i) {
          worst = std::max(worst, double(std::abs(out->x_logits[i] - x[i])));
          largest = std::max(largest, double(std::abs(x[i])));
        }
        for (size_t i = 0; i < y.size(); ++i) {
          worst = std::max(worst, double(std::abs(out->y_logits[i] - y[i])));
          largest = std::max(largest, double(std::abs(y[i])));
        }
        if (relu) {
          // Float weights and real activations: torch and the executor sum in other orders.
          EXPECT_LE(worst, 1e-4 * std::max(largest, 1.0))
              << dir << " on " << executor->name() << ": largest logit difference";
        } else {
          EXPECT_EQ(worst, 0.0) << dir << " on " << executor->name()
                                << ": largest logit difference (exact by construction)";
        }
        if (out->chip) {
          EXPECT_EQ(out->chip->saturations, 0) << dir;
          EXPECT_EQ(out->chip->wraps, 0) << dir;
        }
      }
    }
  }
}

}  // namespace
}  // namespace neuropose::spose
