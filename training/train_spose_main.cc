// neuropose_train_spose: trains SPose on simulated event stacks and writes a model directory
// (spose/model_file.h) with its training command, data seeds, validation figures and a check
// set (stacks with the trainer's own logits, which the executors must reproduce).
//   neuropose_train_spose --out models/builtin [--sequences 400] [--epochs 20] [--seed 1]
#include <chrono>
#include <cstdio>
#include <fstream>
#include <numeric>
#include <random>
#include <string>

#include <torch/torch.h>

#include "absl/flags/flag.h"
#include "absl/flags/parse.h"
#include "absl/strings/str_cat.h"
#include "io/json_numbers.h"
#include "sim/default_scene.h"
#include "spose/architectures.h"
#include "spose/model_file.h"
#include "spose/simcc.h"
#include "training/simulated_dataset.h"
#include "training/spose_module.h"

ABSL_FLAG(std::string, out, "", "the model directory to write");
ABSL_FLAG(std::string, scene, "builtin", "the object: builtin (the simulator's built-in scene)");
ABSL_FLAG(int, sequences, 400, "random training trajectories of 0.3 s");
ABSL_FLAG(int, validation_sequences, 40, "random validation trajectories (another seed)");
ABSL_FLAG(int, epochs, 20, "passes over the training stacks");
ABSL_FLAG(int, batch, 16, "stacks per optimizer step");
ABSL_FLAG(double, lr, 2e-3, "Adam's learning rate");
ABSL_FLAG(int, width, 16, "the small architecture's base width");
ABSL_FLAG(int, pool, 4, "sensor pixels per input pixel along each axis");
ABSL_FLAG(int, threads, 2, "torch threads");
ABSL_FLAG(uint64_t, seed, 1, "seeds the data and the initial weights");
ABSL_FLAG(int, check_stacks, 2, "validation stacks stored with the trainer's logits");
ABSL_FLAG(double, label_sigma, 2.0,
          "SimCC's Gaussian label smoothing, in bins (0: one-hot cross-entropy)");
ABSL_FLAG(double, weight_decay, 1e-4, "AdamW's decoupled weight decay");
ABSL_FLAG(int, stack_stride, 5, "frames between the stacks taken from one trajectory");

namespace neuropose::training {
namespace {

struct Tensors {
  torch::Tensor inputs, x_bins, y_bins;
};

Tensors ToTensors(const Dataset& d) {
  const int64_t n = static_cast<int64_t>(d.inputs.size());
  Tensors t;
  t.inputs = torch::empty({n, d.frames, 2, d.height, d.width});
  t.x_bins = torch::empty({n, d.landmarks}, torch::kInt64);
  t.y_bins = torch::empty({n, d.landmarks}, torch::kInt64);
  for (int64_t i = 0; i < n; ++i) {
    std::copy(d.inputs[i].begin(), d.inputs[i].end(), t.inputs[i].data_ptr<float>());
    std::copy(d.x_bins[i].begin(), d.x_bins[i].end(), t.x_bins[i].data_ptr<int64_t>());
    std::copy(d.y_bins[i].begin(), d.y_bins[i].end(), t.y_bins[i].data_ptr<int64_t>());
  }
  return t;
}

// Cross-entropy of one axis' logits [B][L][bins] against bins [B][L] (-1: no label), the targets
// one-hot (sigma 0) or, as SimCC, Gaussians of `sigma` bins around the true bin.
torch::Tensor AxisLoss(const torch::Tensor& logits, const torch::Tensor& bins, double sigma) {
  const torch::Tensor z = logits.reshape({-1, logits.size(2)});
  const torch::Tensor target = bins.reshape({-1});
  if (sigma <= 0) {
    return torch::nn::functional::cross_entropy(
        z, target, torch::nn::functional::CrossEntropyFuncOptions().ignore_index(-1));
  }
  const torch::Tensor valid = (target >= 0).to(torch::kFloat32);
  const torch::Tensor grid = torch::arange(z.size(1), torch::kFloat32).unsqueeze(0);
  const torch::Tensor centre = target.clamp_min(0).to(torch::kFloat32).unsqueeze(1);
  torch::Tensor q = torch::exp(-(grid - centre).pow(2) / (2 * sigma * sigma));
  q = q / q.sum(1, true);
  const torch::Tensor per_row = -(q * torch::log_softmax(z, 1)).sum(1);
  return (per_row * valid).sum() / valid.sum().clamp_min(1);
}

torch::Tensor Loss(const std::pair<torch::Tensor, torch::Tensor>& logits, const torch::Tensor& xb,
                   const torch::Tensor& yb, double sigma = 0) {
  return AxisLoss(logits.first, xb, sigma) + AxisLoss(logits.second, yb, sigma);
}

// Mean landmark error in sensor pixels over the labelled landmarks, and the loss.
std::pair<double, double> Validate(SPoseModule& module, const Tensors& v,
                                   const spose::SimccGeometry& g) {
  torch::NoGradGuard no_grad;
  module->eval();
  double error = 0, loss = 0;
  int64_t count = 0, batches = 0;
  for (int64_t i = 0; i < v.inputs.size(0); i += 32) {
    const int64_t end = std::min<int64_t>(i + 32, v.inputs.size(0));
    const auto logits = module->forward(v.inputs.slice(0, i, end));
    loss += Loss(logits, v.x_bins.slice(0, i, end), v.y_bins.slice(0, i, end)).item<double>();
    ++batches;
    const torch::Tensor px = logits.first.argmax(2), py = logits.second.argmax(2);
    const torch::Tensor tx = v.x_bins.slice(0, i, end), ty = v.y_bins.slice(0, i, end);
    for (int64_t b = 0; b < px.size(0); ++b) {
      for (int64_t l = 0; l < px.size(1); ++l) {
        if (tx[b][l].item<int64_t>() < 0 || ty[b][l].item<int64_t>() < 0) continue;
        const double dx = spose::BinToSensor(px[b][l].item<int64_t>(), g) -
                          spose::BinToSensor(tx[b][l].item<int64_t>(), g);
        const double dy = spose::BinToSensor(py[b][l].item<int64_t>(), g) -
                          spose::BinToSensor(ty[b][l].item<int64_t>(), g);
        error += std::hypot(dx, dy);
        ++count;
      }
    }
  }
  module->train();
  return {count > 0 ? error / count : 0.0, batches > 0 ? loss / batches : 0.0};
}

int Main(int argc, char** argv) {
  const std::vector<char*> args = absl::ParseCommandLine(argc, argv);
  const std::string out = absl::GetFlag(FLAGS_out);
  if (out.empty() || args.size() > 1 || absl::GetFlag(FLAGS_scene) != "builtin") {
    std::fprintf(stderr, "usage: neuropose_train_spose --out DIR [--scene builtin] [flags]\n");
    return 1;
  }
  torch::set_num_threads(absl::GetFlag(FLAGS_threads));
  const uint64_t seed = absl::GetFlag(FLAGS_seed);
  torch::manual_seed(seed);
  const sim::Scene scene = sim::DefaultScene();
  const int pool = absl::GetFlag(FLAGS_pool);
  const spose::SPoseNetwork architecture =
      spose::SmallSPose({.input_height = (scene.camera.height + pool - 1) / pool,
                         .input_width = (scene.camera.width + pool - 1) / pool,
                         .input_pool = pool,
                         .landmarks = static_cast<int>(scene.landmarks.size())},
                        absl::GetFlag(FLAGS_width));

  const auto start = std::chrono::steady_clock::now();
  DatasetOptions train_options;
  train_options.sequences = absl::GetFlag(FLAGS_sequences);
  train_options.seed = seed;
  train_options.stack_stride = absl::GetFlag(FLAGS_stack_stride);
  DatasetOptions validation_options = train_options;
  validation_options.sequences = absl::GetFlag(FLAGS_validation_sequences);
  validation_options.seed = seed + 1'000'000;
  const Dataset train_data = SimulateDataset(scene, architecture, train_options);
  const Dataset validation_data = SimulateDataset(scene, architecture, validation_options);
  const Tensors train = ToTensors(train_data), validation = ToTensors(validation_data);
  const double data_s =
      std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
  std::printf("data: %lld training and %lld validation stacks (%lld + %lld events) in %.1f s\n",
              static_cast<long long>(train.inputs.size(0)),
              static_cast<long long>(validation.inputs.size(0)),
              static_cast<long long>(train_data.events),
              static_cast<long long>(validation_data.events), data_s);

  SPoseModule module(architecture, /*keep_weights=*/false);
  torch::optim::AdamW optimizer(module->parameters(),
                                torch::optim::AdamWOptions(absl::GetFlag(FLAGS_lr))
                                    .weight_decay(absl::GetFlag(FLAGS_weight_decay)));
  const double sigma = absl::GetFlag(FLAGS_label_sigma);
  const spose::SimccGeometry geometry{architecture.heads.split_ratio, pool};
  const int64_t n = train.inputs.size(0), batch = absl::GetFlag(FLAGS_batch);
  std::mt19937_64 rng(seed);
  std::vector<int64_t> order(static_cast<size_t>(n));
  std::iota(order.begin(), order.end(), 0);
  nlohmann::json history = nlohmann::json::array();
  for (int epoch = 1; epoch <= absl::GetFlag(FLAGS_epochs); ++epoch) {
    std::shuffle(order.begin(), order.end(), rng);
    double total = 0;
    int64_t steps = 0;
    for (int64_t i = 0; i < n; i += batch) {
      const int64_t end = std::min(i + batch, n);
      const torch::Tensor index =
          torch::tensor(std::vector<int64_t>(order.begin() + i, order.begin() + end));
      optimizer.zero_grad();
      const torch::Tensor loss =
          Loss(module->forward(train.inputs.index_select(0, index)),
               train.x_bins.index_select(0, index), train.y_bins.index_select(0, index), sigma);
      loss.backward();
      optimizer.step();
      total += loss.item<double>();
      ++steps;
    }
    const auto [error_px, validation_loss] = Validate(module, validation, geometry);
    const double elapsed =
        std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
    std::printf(
        "epoch %d: train loss %.4f, validation loss %.4f, landmark error %.2f px (%.0f s)\n", epoch,
        total / std::max<int64_t>(steps, 1), validation_loss, error_px, elapsed);
    std::fflush(stdout);
    history.push_back({{"epoch", epoch},
                       {"train_loss", total / std::max<int64_t>(steps, 1)},
                       {"validation_loss", validation_loss},
                       {"validation_landmark_error_px", error_px},
                       {"elapsed_s", elapsed}});
  }

  spose::SPoseModel model{module->Export(), nlohmann::json::object()};
  model.metadata["object"] = "the simulator's built-in scene (sim/default_scene.h)";
  model.metadata["camera"] = {{"width", scene.camera.width},
                              {"height", scene.camera.height},
                              {"K", io::NumberRows(scene.camera.intrinsics.K)}};
  nlohmann::json landmarks = nlohmann::json::array();
  for (const Eigen::Vector3d& X : scene.landmarks) landmarks.push_back({X.x(), X.y(), X.z()});
  model.metadata["points3d"] = landmarks;
  std::string command = "neuropose_train_spose";
  for (int i = 1; i < argc; ++i) absl::StrAppend(&command, " ", argv[i]);
  model.metadata["training"] = {{"command", command},
                                {"seed", seed},
                                {"training_stacks", n},
                                {"validation_stacks", validation.inputs.size(0)},
                                {"history", history}};
  // The check set: validation stacks (non-zero inputs) with the trainer's logits.
  nlohmann::json check = nlohmann::json::array();
  {
    torch::NoGradGuard no_grad;
    module->eval();
    const int64_t stacks =
        std::min<int64_t>(absl::GetFlag(FLAGS_check_stacks), validation.inputs.size(0));
    for (int64_t i = 0; i < stacks; ++i) {
      const torch::Tensor input = validation.inputs[i].contiguous();
      const auto logits = module->forward(input.unsqueeze(0));
      nlohmann::json nonzero = nlohmann::json::array();
      const float* p = input.data_ptr<float>();
      for (int64_t k = 0; k < input.numel(); ++k) {
        if (p[k] != 0) nonzero.push_back({k, p[k]});
      }
      const torch::Tensor x = logits.first.contiguous(), y = logits.second.contiguous();
      check.push_back(
          {{"input_nonzero", nonzero},
           {"x_logits", std::vector<float>(x.data_ptr<float>(), x.data_ptr<float>() + x.numel())},
           {"y_logits", std::vector<float>(y.data_ptr<float>(), y.data_ptr<float>() + y.numel())}});
    }
  }
  if (absl::Status status = spose::SaveModel(model, out); !status.ok()) {
    std::fprintf(stderr, "neuropose_train_spose: %s\n", std::string(status.message()).c_str());
    return 1;
  }
  std::ofstream(out + "/check.json") << check.dump() << '\n';
  std::printf("model: %s\n", out.c_str());
  return 0;
}

}  // namespace
}  // namespace neuropose::training

int main(int argc, char** argv) { return neuropose::training::Main(argc, argv); }
