#include "spose/network.h"

#include <algorithm>
#include <cmath>
#include <utility>

#include "absl/strings/str_cat.h"
#include "base/status_macros.h"

namespace neuropose::spose {
namespace {

struct Shape {
  int height, width, channels;
};

absl::Status CheckConv(const ConvLayer& conv, const Shape& in, Shape& out) {
  const auto error = [&](absl::string_view why) {
    return absl::InvalidArgumentError(absl::StrCat("layer '", conv.name, "': ", why));
  };
  if (conv.in_channels != in.channels) {
    return error(absl::StrCat("takes ", conv.in_channels, " channels, gets ", in.channels));
  }
  if (conv.out_channels < 1 || conv.kernel < 1 || conv.stride < 1 || conv.padding < 0) {
    return error("needs out_channels, kernel, stride >= 1 and padding >= 0");
  }
  if (conv.weights.size() != conv.weight_count() ||
      conv.bias.size() != static_cast<size_t>(conv.out_channels)) {
    return error(absl::StrCat("has ", conv.weights.size(), " weights and ", conv.bias.size(),
                              " biases, needs ", conv.weight_count(), " and ", conv.out_channels));
  }
  out = {conv.OutputSize(in.height), conv.OutputSize(in.width), conv.out_channels};
  if (out.height < 1 || out.width < 1) return error("leaves no output pixels");
  return absl::OkStatus();
}

// Walks the network's shapes; `visit` sees each convolution with its output shape.
template <typename Visit>
absl::Status WalkShapes(const SPoseNetwork& network, Visit visit) {
  if (network.input_height < 1 || network.input_width < 1 || network.input_pool < 1 ||
      network.frames < 1 || !(network.threshold > 0)) {
    return absl::InvalidArgumentError(
        "the input needs a positive size, input_pool and frames >= 1, and threshold > 0");
  }
  Shape shape{network.input_height, network.input_width, 2};
  Shape out{};
  RETURN_IF_ERROR(CheckConv(network.stem, shape, out));
  visit(network.stem, out);
  shape = out;
  if (network.stem_max_pool) {
    shape.height = SPoseNetwork::MaxPoolSize(shape.height);
    shape.width = SPoseNetwork::MaxPoolSize(shape.width);
  }
  for (const SewBlock& block : network.blocks) {
    if (block.main.empty()) {
      return absl::InvalidArgumentError(
          absl::StrCat("block '", block.name, "' has no convolution"));
    }
    Shape main = shape;
    for (const ConvLayer& conv : block.main) {
      RETURN_IF_ERROR(CheckConv(conv, main, out));
      visit(conv, out);
      main = out;
    }
    Shape shortcut = shape;
    if (block.has_downsample) {
      RETURN_IF_ERROR(CheckConv(block.downsample, shape, out));
      visit(block.downsample, out);
      shortcut = out;
    }
    if (main.height != shortcut.height || main.width != shortcut.width ||
        main.channels != shortcut.channels) {
      return absl::InvalidArgumentError(
          absl::StrCat("block '", block.name, "': main path gives ", main.height, "x", main.width,
                       "x", main.channels, ", shortcut ", shortcut.height, "x", shortcut.width, "x",
                       shortcut.channels, (block.has_downsample ? "" : " (no downsample)")));
    }
    if (network.neuron == Neuron::kRelu && block.connect != Connect::kAdd) {
      return absl::InvalidArgumentError(
          absl::StrCat("block '", block.name, "': a ReLU network connects blocks by ADD only"));
    }
    shape = main;
  }
  RETURN_IF_ERROR(CheckConv(network.final_conv, shape, out));
  visit(network.final_conv, out);
  const SimccHeads& h = network.heads;
  const size_t features = static_cast<size_t>(out.height) * static_cast<size_t>(out.width);
  if (h.landmarks != out.channels || h.x_bins < 1 || h.y_bins < 1 || !(h.split_ratio > 0) ||
      h.x_weights.size() != static_cast<size_t>(h.x_bins) * features ||
      h.y_weights.size() != static_cast<size_t>(h.y_bins) * features ||
      h.x_bias.size() != static_cast<size_t>(h.x_bins) ||
      h.y_bias.size() != static_cast<size_t>(h.y_bins)) {
    return absl::InvalidArgumentError(
        absl::StrCat("heads: need landmarks = the final convolution's ", out.channels,
                     " channels, x_bins, "
                     "y_bins >= 1, split_ratio > 0, and [bins][",
                     features, "] weights with bins biases"));
  }
  return absl::OkStatus();
}

}  // namespace

// One axis of the final feature map: the stem, its pooling, the blocks' main paths, the final
// convolution (the shortcut only ever matches the main path).
int SPoseNetwork::FeatureSize(int input) const {
  int size = stem.OutputSize(input);
  if (stem_max_pool) size = MaxPoolSize(size);
  for (const SewBlock& block : blocks) {
    for (const ConvLayer& conv : block.main) size = conv.OutputSize(size);
  }
  return final_conv.OutputSize(size);
}

absl::Status ValidateNetwork(const SPoseNetwork& network) {
  return WalkShapes(network, [](const ConvLayer&, const Shape&) {});
}

std::vector<ConvShape> ConvShapes(const SPoseNetwork& network) {
  std::vector<ConvShape> shapes;
  const absl::Status valid = WalkShapes(network, [&](const ConvLayer& conv, const Shape& out) {
    shapes.push_back({&conv, out.height, out.width, out.channels});
  });
  if (!valid.ok()) shapes.clear();
  return shapes;
}

PopulationGraph Populations(const SPoseNetwork& network) {
  const std::vector<ConvShape> shapes = ConvShapes(network);
  PopulationGraph graph;
  if (shapes.empty()) return graph;
  std::vector<Population>& populations = graph.populations;
  const auto add = [&](std::string name, int64_t neurons, int fan_in) {
    populations.push_back({.name = std::move(name), .neurons = neurons, .fan_in = fan_in});
    return static_cast<int>(populations.size()) - 1;
  };
  const auto connect = [&](int from, int to, double reach) {
    populations[static_cast<size_t>(to)].inputs.push_back({from, reach});
  };
  size_t next_shape = 0;
  // Each convolution in execution order; `inputs` are the populations whose spikes it takes.
  const auto add_conv = [&](const std::vector<int>& inputs) {
    const ConvShape& shape = shapes[next_shape++];
    const ConvLayer& conv = *shape.conv;
    const int index = add(conv.name, int64_t{shape.height} * shape.width * shape.channels,
                          conv.in_channels * conv.kernel * conv.kernel);
    const double rows = std::ceil(static_cast<double>(conv.kernel) / conv.stride);
    for (const int input : inputs) {
      connect(input, index, rows * shape.width * shape.channels);
    }
    return std::pair{index, shape};
  };

  auto [stem, stem_shape] = add_conv({});
  int depth = 1;
  std::vector<int> activity = {stem};
  ConvShape shape = stem_shape;
  if (network.stem_max_pool) {
    shape.height = SPoseNetwork::MaxPoolSize(shape.height);
    shape.width = SPoseNetwork::MaxPoolSize(shape.width);
    const int pool = add("stem.max_pool", int64_t{shape.height} * shape.width * shape.channels, 9);
    connect(stem, pool, 2.0 * shape.width * shape.channels);
    activity = {pool};
    ++depth;
  }
  for (const SewBlock& block : network.blocks) {
    std::vector<int> main = activity;
    int main_depth = 0;
    ConvShape out = shape;
    for (size_t c = 0; c < block.main.size(); ++c) {
      const auto [index, conv_shape] = add_conv(main);
      main = {index};
      out = conv_shape;
      ++main_depth;
    }
    std::vector<int> shortcut = activity;
    if (block.has_downsample) shortcut = {add_conv(activity).first};
    // g(main, shortcut) as neurons of fan-in 2 (ADD: their sum as a graded spike; IAND: a gate).
    const int joined =
        add(absl::StrCat(block.name, block.connect == Connect::kAdd ? ".add" : ".iand"),
            int64_t{out.height} * out.width * out.channels, 2);
    for (const int from : main) connect(from, joined, 1);
    for (const int from : shortcut) connect(from, joined, 1);
    activity = {joined};
    shape = out;
    depth += std::max(main_depth, block.has_downsample ? 1 : 0) + 1;
  }
  const auto [final_index, final_shape] = add_conv(activity);
  const SimccHeads& heads = network.heads;
  const int features = final_shape.height * final_shape.width;
  const int head = add("heads", int64_t{heads.landmarks} * (heads.x_bins + heads.y_bins), features);
  connect(final_index, head, heads.x_bins + heads.y_bins);
  graph.depth = depth + 2;
  return graph;
}

NetworkSize SizeOf(const SPoseNetwork& network) {
  NetworkSize size;
  (void)WalkShapes(network, [&](const ConvLayer& conv, const Shape& out) {
    const int64_t neurons = int64_t{out.height} * out.width * out.channels;
    size.spiking_neurons += neurons;
    size.parameters += static_cast<int64_t>(conv.weights.size() + conv.bias.size());
    size.connections += neurons * conv.in_channels * conv.kernel * conv.kernel;
    ++size.weight_layers;
  });
  const SimccHeads& h = network.heads;
  size.head_neurons = int64_t{h.landmarks} * (h.x_bins + h.y_bins);
  size.parameters += static_cast<int64_t>(h.x_weights.size() + h.x_bias.size() +
                                          h.y_weights.size() + h.y_bias.size());
  size.connections +=
      int64_t{h.landmarks} * static_cast<int64_t>(h.x_weights.size() + h.y_weights.size());
  size.weight_layers += 2;
  return size;
}

}  // namespace neuropose::spose
