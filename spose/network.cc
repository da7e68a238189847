#include "spose/network.h"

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
