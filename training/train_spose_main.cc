// neuropose_train_spose: trains SPose on simulated event stacks and writes a model directory
// (spose/model_file.h) with its training command, data seeds, validation figures and a check
// set (stacks with the trainer's own logits, which the executors must reproduce).
//   neuropose_train_spose --out models/builtin [--sequences 400] [--epochs 20] [--seed 1]
// A run leaves a checkpoint after every epoch (OUT/checkpoint/: weights, optimizer, the data
// order's random state and the history) and --resume continues it, in another session if need
// be: the data is simulated again from the same seed, and the result is the uninterrupted run's.
#include <chrono>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <limits>
#include <numeric>
#include <random>
#include <sstream>
#include <string>

#include <torch/torch.h>

#include "absl/flags/flag.h"
#include "absl/flags/parse.h"
#include "absl/strings/str_cat.h"
#include "base/status_macros.h"
#include "io/json_numbers.h"
#include "io/text_file.h"
#include "objects/object_catalog.h"
#include "sim/event_simulator.h"
#include "sim/object_catalog.h"
#include "spose/architectures.h"
#include "spose/model_file.h"
#include "spose/simcc.h"
#include "training/augmentation.h"
#include "training/simulated_dataset.h"
#include "training/spose_module.h"

ABSL_FLAG(std::string, out, "", "the model directory to write");
ABSL_FLAG(std::string, scene, "builtin",
          "the object (objects/object_catalog.h): builtin, fresh or mustard");
ABSL_FLAG(std::string, dataset, "",
          "the file fresh or mustard is read from (default: its file under ../shared/data)");
ABSL_FLAG(std::string, envelope, "",
          "the operating envelope the trajectories are drawn from (sim/object_catalog.h; default: "
          "the object's first)");
ABSL_FLAG(int, sequences, 400, "random training trajectories of 0.3 s");
ABSL_FLAG(int, validation_sequences, 40, "random validation trajectories (another seed)");
ABSL_FLAG(int, epochs, 20, "passes over the training stacks");
ABSL_FLAG(int, epochs_this_run, 0,
          "stop after this many epochs (0: all), leaving OUT/checkpoint for --resume");
ABSL_FLAG(bool, resume, false,
          "continue the run whose checkpoint is in OUT/checkpoint (every other flag as then)");
ABSL_FLAG(int, batch, 16, "stacks per optimizer step");
ABSL_FLAG(double, lr, 2e-3, "Adam's learning rate");
ABSL_FLAG(int, width, 16, "the small architecture's base width");
ABSL_FLAG(std::string, neuron, "iaf",
          "iaf (SPose) or relu (the same backbone as a plain network: the paper's non-spiking "
          "comparison)");
ABSL_FLAG(int, pool, 0, "sensor pixels per input pixel along each axis (0: 4, fresh 8)");
ABSL_FLAG(int, threads, 2, "torch threads");
ABSL_FLAG(uint64_t, seed, 1, "seeds the data and the initial weights");
ABSL_FLAG(int, check_stacks, 2, "validation stacks stored with the trainer's logits");
ABSL_FLAG(double, label_sigma, 2.0,
          "SimCC's Gaussian label smoothing, in bins (0: one-hot cross-entropy)");
ABSL_FLAG(double, weight_decay, 1e-4, "AdamW's decoupled weight decay");
ABSL_FLAG(int, stack_stride, 5, "frames between the stacks taken from one trajectory");
ABSL_FLAG(int, output_stride, 4, "input pixels per final feature cell: 4 or 8");
ABSL_FLAG(double, rotation_deg, 25,
          "augmentation: in-plane rotation about the input's centre, uniform in ±this");
ABSL_FLAG(double, scale, 0.2, "augmentation: scaling about the centre, uniform in 1 ± this");

namespace neuropose::training {
namespace {

struct Tensors {
  torch::Tensor inputs, x_bins, y_bins;
  torch::Tensor points;  // [N][L][2] sensor coordinates
};

Tensors ToTensors(const Dataset& d) {
  const int64_t n = static_cast<int64_t>(d.inputs.size());
  Tensors t;
  t.inputs = torch::empty({n, d.frames, 2, d.height, d.width});
  t.x_bins = torch::empty({n, d.landmarks}, torch::kInt64);
  t.y_bins = torch::empty({n, d.landmarks}, torch::kInt64);
  t.points = torch::empty({n, d.landmarks, 2});
  for (int64_t i = 0; i < n; ++i) {
    std::copy(d.inputs[i].begin(), d.inputs[i].end(), t.inputs[i].data_ptr<float>());
    std::copy(d.x_bins[i].begin(), d.x_bins[i].end(), t.x_bins[i].data_ptr<int64_t>());
    std::copy(d.y_bins[i].begin(), d.y_bins[i].end(), t.y_bins[i].data_ptr<int64_t>());
    std::copy(d.points[i].begin(), d.points[i].end(), t.points[i].data_ptr<float>());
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

struct Validation {
  double loss = 0;
  // Landmark errors in sensor pixels over the labelled landmarks.
  double mean_px = 0, median_px = 0, within_5px = 0;
};

Validation Validate(SPoseModule& module, const Tensors& v, const spose::SimccGeometry& g) {
  torch::NoGradGuard no_grad;
  module->eval();
  double loss = 0;
  int64_t batches = 0;
  std::vector<double> errors;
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
        errors.push_back(std::hypot(dx, dy));
      }
    }
  }
  module->train();
  Validation result;
  result.loss = batches > 0 ? loss / batches : 0.0;
  if (!errors.empty()) {
    result.mean_px = std::accumulate(errors.begin(), errors.end(), 0.0) / errors.size();
    std::sort(errors.begin(), errors.end());
    result.median_px = errors[errors.size() / 2];
    result.within_5px =
        static_cast<double>(std::lower_bound(errors.begin(), errors.end(), 5.0) - errors.begin()) /
        errors.size();
  }
  return result;
}

// Writes the model directory: the quantized weights, the metadata and the check set (validation
// stacks with non-zero inputs, stored sparsely, with the trainer's logits).
absl::Status WriteModel(SPoseModule& module, const sim::SimObject& object,
                        const nlohmann::json& training, const Tensors& validation, int check_stacks,
                        const std::string& out) {
  spose::SPoseModel model{module->Export(), nlohmann::json::object()};
  model.metadata["object"] = object.description;
  model.metadata["scene"] = object.name;
  model.metadata["camera"] = {{"width", object.camera.width},
                              {"height", object.camera.height},
                              {"K", io::NumberRows(object.camera.intrinsics.K)}};
  if (!object.camera.intrinsics.distortion.empty()) {
    model.metadata["camera"]["dist"] = object.camera.intrinsics.distortion;
  }
  if (object.dataset.empty()) {
    nlohmann::json landmarks = nlohmann::json::array();
    for (const Eigen::Vector3d& X : object.landmarks) landmarks.push_back({X.x(), X.y(), X.z()});
    model.metadata["points3d"] = landmarks;
  } else {
    // The landmarks stay in the reference data: the model names the file (relative to the
    // shared data directory) and is loaded with it (pipeline/pose_model.h).
    model.metadata["dataset"] = objects::DatasetFileOf(object.name);
  }
  model.metadata["envelope"] = sim::EnvelopeToJson(object.envelope);
  model.metadata["symmetry"] = {{"kind", objects::SymmetryKindName(object.symmetry.kind)},
                                {"reason", object.symmetry.reason}};
  model.metadata["frame_us"] = sim::SimulationOptions{}.frame_us;  // γ of the training stacks
  model.metadata["training"] = training;
  nlohmann::json check = nlohmann::json::array();
  {
    torch::NoGradGuard no_grad;
    module->eval();
    const int64_t stacks = std::min<int64_t>(check_stacks, validation.inputs.size(0));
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
    module->train();
  }
  RETURN_IF_ERROR(spose::SaveModel(model, out));
  std::ofstream file(out + "/check.json");
  file << check.dump() << '\n';
  if (!file) return absl::InternalError(absl::StrCat("cannot write ", out, "/check.json"));
  return absl::OkStatus();
}

// The small SPose for `object`'s sensor pooled by `pool`, with --width and --neuron.
absl::StatusOr<spose::SPoseNetwork> ArchitectureFromFlags(const sim::SimObject& object, int pool,
                                                          int output_stride) {
  const std::string neuron = absl::GetFlag(FLAGS_neuron);
  if (neuron != "iaf" && neuron != "relu") {
    return absl::InvalidArgumentError("--neuron must be iaf or relu");
  }
  spose::SPoseNetwork architecture =
      spose::SmallSPose({.input_height = (object.camera.height + pool - 1) / pool,
                         .input_width = (object.camera.width + pool - 1) / pool,
                         .input_pool = pool,
                         .landmarks = static_cast<int>(object.landmarks.size())},
                        absl::GetFlag(FLAGS_width), output_stride);
  if (neuron == "relu") architecture.neuron = spose::Neuron::kRelu;
  return architecture;
}

// One epoch of AdamW over the training stacks in a new random order, each batch augmented
// (--rotation_deg, --scale) and scored against labels smoothed by --label_sigma. Returns the
// mean batch loss.
double TrainEpoch(SPoseModule& module, torch::optim::AdamW& optimizer, const Tensors& train,
                  const spose::SPoseNetwork& architecture, std::vector<int64_t>& order,
                  std::mt19937_64& rng) {
  const double sigma = absl::GetFlag(FLAGS_label_sigma);
  const double max_rotation = absl::GetFlag(FLAGS_rotation_deg) * M_PI / 180;
  const double max_scale = absl::GetFlag(FLAGS_scale);
  const int64_t n = train.inputs.size(0), batch = absl::GetFlag(FLAGS_batch);
  std::shuffle(order.begin(), order.end(), rng);
  double total = 0;
  int64_t steps = 0;
  for (int64_t i = 0; i < n; i += batch) {
    const int64_t end = std::min(i + batch, n);
    const torch::Tensor index =
        torch::tensor(std::vector<int64_t>(order.begin() + i, order.begin() + end));
    const Augmented a =
        Augment(train.inputs.index_select(0, index), train.points.index_select(0, index),
                train.x_bins.index_select(0, index), train.y_bins.index_select(0, index),
                architecture, max_rotation, max_scale, rng);
    optimizer.zero_grad();
    const torch::Tensor loss = Loss(module->forward(a.inputs), a.x_bins, a.y_bins, sigma);
    loss.backward();
    optimizer.step();
    total += loss.item<double>();
    ++steps;
  }
  return total / std::max<int64_t>(steps, 1);
}

// OUT/validation.csv: every epoch so far, the kept one or not (model.json's history stops at
// the epoch kept).
absl::Status WriteValidationCurve(const nlohmann::json& history, const std::string& out) {
  std::ofstream file(std::filesystem::path(out) / "validation.csv");
  file << "epoch,train_loss,validation_loss,mean_error_px,median_error_px,within_5px,elapsed_s\n";
  for (const nlohmann::json& e : history) {
    file << e["epoch"] << ',' << e["train_loss"] << ',' << e["validation_loss"] << ','
         << e["validation_landmark_error_px"] << ',' << e["validation_median_error_px"] << ','
         << e["validation_within_5px"] << ',' << e["elapsed_s"] << '\n';
  }
  if (!file) return absl::InternalError(absl::StrCat("cannot write ", out, "/validation.csv"));
  return absl::OkStatus();
}

// What a checkpoint holds beside the weights and the optimizer's state.
struct CheckpointState {
  std::string flags;  // RunFlags, to refuse resuming with others
  int epoch = 0;      // the last epoch done
  double best_error = std::numeric_limits<double>::infinity();
  nlohmann::json history = nlohmann::json::array();
  std::string rng;  // std::mt19937_64's state, as its operator<< writes it
  std::vector<int64_t> order;
};

// The flags that define a run's result: every one given but those that only stop and resume it
// (the thread count stays: it changes the order of float sums).
std::string RunFlags(int argc, char** argv) {
  std::string flags;
  for (int i = 1; i < argc; ++i) {
    const std::string arg = argv[i];
    if (arg.starts_with("--resume") || arg.starts_with("--noresume")) continue;
    if (arg.starts_with("--epochs_this_run")) {
      if (arg.find('=') == std::string::npos) ++i;  // its value is the next argument
      continue;
    }
    absl::StrAppend(&flags, flags.empty() ? "" : " ", arg);
  }
  return flags;
}

absl::Status SaveCheckpoint(SPoseModule& module, torch::optim::AdamW& optimizer,
                            const CheckpointState& state, const std::string& out) {
  const std::filesystem::path dir = std::filesystem::path(out) / "checkpoint";
  std::error_code error;
  std::filesystem::create_directories(dir, error);
  if (error) return absl::InternalError(absl::StrCat("cannot create ", dir.string()));
  // Written beside, then renamed: a run stopped mid-write leaves the previous checkpoint whole.
  torch::save(module, (dir / "module.pt.new").string());
  torch::save(optimizer, (dir / "optimizer.pt.new").string());
  const nlohmann::json json = {
      {"flags", state.flags},     {"epoch", state.epoch}, {"best_error_px", state.best_error},
      {"history", state.history}, {"rng", state.rng},     {"order", state.order}};
  {
    std::ofstream file(dir / "state.json.new");
    file << json.dump() << '\n';
    if (!file) return absl::InternalError(absl::StrCat("cannot write ", dir.string()));
  }
  for (const char* name : {"module.pt", "optimizer.pt", "state.json"}) {
    std::filesystem::rename(dir / (std::string(name) + ".new"), dir / name, error);
    if (error) return absl::InternalError(absl::StrCat("cannot write ", (dir / name).string()));
  }
  return absl::OkStatus();
}

absl::StatusOr<CheckpointState> LoadCheckpoint(SPoseModule& module, torch::optim::AdamW& optimizer,
                                               const std::string& out) {
  const std::filesystem::path dir = std::filesystem::path(out) / "checkpoint";
  ASSIGN_OR_RETURN(std::string text, io::ReadTextFile((dir / "state.json").string()));
  const nlohmann::json json = nlohmann::json::parse(text, nullptr, /*allow_exceptions=*/false);
  if (json.is_discarded() || !json.is_object()) {
    return absl::InvalidArgumentError(absl::StrCat(dir.string(), "/state.json is not JSON"));
  }
  CheckpointState state;
  try {
    state.flags = json.at("flags").get<std::string>();
    state.epoch = json.at("epoch").get<int>();
    state.best_error = json.at("best_error_px").get<double>();
    state.history = json.at("history");
    state.rng = json.at("rng").get<std::string>();
    state.order = json.at("order").get<std::vector<int64_t>>();
    torch::load(module, (dir / "module.pt").string());
    torch::load(optimizer, (dir / "optimizer.pt").string());
  } catch (const std::exception& e) {
    return absl::InvalidArgumentError(absl::StrCat(dir.string(), ": ", e.what()));
  }
  return state;
}

int Main(int argc, char** argv) {
  const std::vector<char*> args = absl::ParseCommandLine(argc, argv);
  const std::string out = absl::GetFlag(FLAGS_out);
  const int output_stride = absl::GetFlag(FLAGS_output_stride);
  if (out.empty() || args.size() > 1 || (output_stride != 4 && output_stride != 8)) {
    std::fprintf(stderr,
                 "usage: neuropose_train_spose --out DIR [--scene builtin|fresh|mustard] "
                 "[--dataset FILE] [--output_stride 4|8] [flags]\n");
    return 1;
  }
  absl::StatusOr<sim::SimObject> object = sim::LoadSimObject(
      absl::GetFlag(FLAGS_scene), absl::GetFlag(FLAGS_dataset), absl::GetFlag(FLAGS_envelope));
  if (!object.ok()) {
    std::fprintf(stderr, "neuropose_train_spose: %s\n",
                 std::string(object.status().message()).c_str());
    return 1;
  }
  torch::set_num_threads(absl::GetFlag(FLAGS_threads));
  const uint64_t seed = absl::GetFlag(FLAGS_seed);
  torch::manual_seed(seed);
  // FRESH's 800 x 720 sensor pooled by 8 gives about the input the others get by 4.
  const int pool = absl::GetFlag(FLAGS_pool) > 0 ? absl::GetFlag(FLAGS_pool)
                                                 : (object->camera.width > 640 ? 8 : 4);
  absl::StatusOr<spose::SPoseNetwork> architecture_or =
      ArchitectureFromFlags(*object, pool, output_stride);
  if (!architecture_or.ok()) {
    std::fprintf(stderr, "neuropose_train_spose: %s\n",
                 std::string(architecture_or.status().message()).c_str());
    return 1;
  }
  const spose::SPoseNetwork& architecture = *architecture_or;

  const auto start = std::chrono::steady_clock::now();
  DatasetOptions train_options;
  train_options.sequences = absl::GetFlag(FLAGS_sequences);
  train_options.seed = seed;
  train_options.stack_stride = absl::GetFlag(FLAGS_stack_stride);
  DatasetOptions validation_options = train_options;
  validation_options.sequences = absl::GetFlag(FLAGS_validation_sequences);
  validation_options.seed = seed + 1'000'000;
  std::printf("object: %s (%s), %dx%d pooled by %d, %zu landmarks, envelope %s, symmetry %s\n",
              object->name.c_str(), object->dataset.empty() ? "built in" : object->dataset.c_str(),
              object->camera.width, object->camera.height, pool, object->landmarks.size(),
              object->envelope.name.c_str(), objects::SymmetryKindName(object->symmetry.kind));
  const Dataset train_data = SimulateDataset(*object, architecture, train_options);
  const Dataset validation_data = SimulateDataset(*object, architecture, validation_options);
  const Tensors train = ToTensors(train_data), validation = ToTensors(validation_data);
  const double data_s =
      std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
  std::printf("data: %lld training and %lld validation stacks (%lld + %lld events) in %.1f s\n",
              static_cast<long long>(train.inputs.size(0)),
              static_cast<long long>(validation.inputs.size(0)),
              static_cast<long long>(train_data.events),
              static_cast<long long>(validation_data.events), data_s);

  SPoseModule module(architecture, /*keep_weights=*/false);
  const double lr = absl::GetFlag(FLAGS_lr);
  torch::optim::AdamW optimizer(module->parameters(), torch::optim::AdamWOptions(lr).weight_decay(
                                                          absl::GetFlag(FLAGS_weight_decay)));
  const spose::SimccGeometry geometry{architecture.heads.split_ratio, pool};
  const int64_t n = train.inputs.size(0);
  const int epochs = absl::GetFlag(FLAGS_epochs);
  std::mt19937_64 rng(seed);
  std::vector<int64_t> order(static_cast<size_t>(n));
  std::iota(order.begin(), order.end(), 0);
  const std::string command = absl::StrCat("neuropose_train_spose ", RunFlags(argc, argv));
  CheckpointState state;
  state.flags = RunFlags(argc, argv);
  if (absl::GetFlag(FLAGS_resume)) {
    absl::StatusOr<CheckpointState> loaded = LoadCheckpoint(module, optimizer, out);
    if (!loaded.ok()) {
      std::fprintf(stderr, "neuropose_train_spose: --resume: %s\n",
                   std::string(loaded.status().message()).c_str());
      return 1;
    }
    if (loaded->flags != state.flags || loaded->order.size() != order.size()) {
      std::fprintf(stderr,
                   "neuropose_train_spose: --resume: the checkpoint's run had other flags (%s)\n",
                   loaded->flags.c_str());
      return 1;
    }
    state = *std::move(loaded);
    order = state.order;
    if (std::istringstream rng_state(state.rng); !(rng_state >> rng)) {
      std::fprintf(stderr,
                   "neuropose_train_spose: --resume: the checkpoint's random state is "
                   "unreadable\n");
      return 1;
    }
    std::printf("resumed after epoch %d (best %.2f px)\n", state.epoch, state.best_error);
  }
  const int last_epoch = absl::GetFlag(FLAGS_epochs_this_run) > 0
                             ? std::min(epochs, state.epoch + absl::GetFlag(FLAGS_epochs_this_run))
                             : epochs;
  nlohmann::json& history = state.history;
  double& best_error = state.best_error;
  for (int epoch = state.epoch + 1; epoch <= last_epoch; ++epoch) {
    // Cosine decay from lr to 0 over the run.
    const double epoch_lr = lr * 0.5 * (1 + std::cos(M_PI * (epoch - 1) / epochs));
    for (auto& group : optimizer.param_groups()) {
      static_cast<torch::optim::AdamWOptions&>(group.options()).lr(epoch_lr);
    }
    const double train_loss = TrainEpoch(module, optimizer, train, architecture, order, rng);
    const Validation v = Validate(module, validation, geometry);
    const double elapsed =
        std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
    std::printf(
        "epoch %d (lr %.2e): train loss %.4f, validation loss %.4f, landmark error mean %.2f px, "
        "median %.2f px, within 5 px %.1f%% (%.0f s)\n",
        epoch, epoch_lr, train_loss, v.loss, v.mean_px, v.median_px, 100 * v.within_5px, elapsed);
    std::fflush(stdout);
    history.push_back({{"epoch", epoch},
                       {"train_loss", train_loss},
                       {"validation_loss", v.loss},
                       {"validation_landmark_error_px", v.mean_px},
                       {"validation_median_error_px", v.median_px},
                       {"validation_within_5px", v.within_5px},
                       {"elapsed_s", elapsed}});
    // The model kept is the epoch with the lowest mean validation error, written as soon as it
    // is reached (a long run can be stopped and still leave its best model).
    if (v.mean_px < best_error) {
      best_error = v.mean_px;
      const nlohmann::json training = {
          {"command", command},   {"seed", seed},
          {"training_stacks", n}, {"validation_stacks", validation.inputs.size(0)},
          {"epoch_kept", epoch},  {"history", history}};
      if (absl::Status status = WriteModel(module, *object, training, validation,
                                           absl::GetFlag(FLAGS_check_stacks), out);
          !status.ok()) {
        std::fprintf(stderr, "neuropose_train_spose: %s\n", std::string(status.message()).c_str());
        return 1;
      }
      std::printf("model: %s (epoch %d)\n", out.c_str(), epoch);
    }
    if (absl::Status status = WriteValidationCurve(history, out); !status.ok()) {
      std::fprintf(stderr, "neuropose_train_spose: %s\n", std::string(status.message()).c_str());
      return 1;
    }
    state.epoch = epoch;
    state.order = order;
    std::ostringstream rng_state;
    rng_state << rng;
    state.rng = rng_state.str();
    if (absl::Status status = SaveCheckpoint(module, optimizer, state, out); !status.ok()) {
      std::fprintf(stderr, "neuropose_train_spose: %s\n", std::string(status.message()).c_str());
      return 1;
    }
  }
  if (last_epoch < epochs) {
    std::printf("stopped after epoch %d of %d: continue with --resume\n", last_epoch, epochs);
  }
  return 0;
}

}  // namespace
}  // namespace neuropose::training

int main(int argc, char** argv) { return neuropose::training::Main(argc, argv); }
