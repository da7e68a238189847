#include "spose/model_file.h"

#include <bit>
#include <cmath>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <functional>
#include <vector>

#include "absl/strings/str_cat.h"
#include "base/status_macros.h"

namespace neuropose::spose {
namespace {

constexpr char kFormat[] = "neuropose-spose-1";
static_assert(std::endian::native == std::endian::little, "weights.bin is little-endian");

// Every tensor of the network in file order, with its name.
void ForEachTensor(
    const SPoseNetwork& net,
    const std::function<void(const std::string&, const std::vector<float>&)>& visit) {
  const auto conv = [&](const ConvLayer& c) {
    visit(c.name + ".weight", c.weights);
    visit(c.name + ".bias", c.bias);
  };
  conv(net.stem);
  for (const SewBlock& b : net.blocks) {
    for (const ConvLayer& c : b.main) conv(c);
    if (b.has_downsample) conv(b.downsample);
  }
  conv(net.final_conv);
  visit("heads.x.weight", net.heads.x_weights);
  visit("heads.x.bias", net.heads.x_bias);
  visit("heads.y.weight", net.heads.y_weights);
  visit("heads.y.bias", net.heads.y_bias);
}

// The same tensors, writable, sized from the architecture.
std::vector<std::pair<std::string, std::vector<float>*>> Tensors(SPoseNetwork& net) {
  std::vector<std::pair<std::string, std::vector<float>*>> out;
  const auto conv = [&](ConvLayer& c) {
    c.weights.resize(c.weight_count());
    c.bias.resize(static_cast<size_t>(std::max(0, c.out_channels)));
    out.emplace_back(c.name + ".weight", &c.weights);
    out.emplace_back(c.name + ".bias", &c.bias);
  };
  conv(net.stem);
  for (SewBlock& b : net.blocks) {
    for (ConvLayer& c : b.main) conv(c);
    if (b.has_downsample) conv(b.downsample);
  }
  conv(net.final_conv);
  SimccHeads& h = net.heads;
  const int64_t features =
      int64_t{std::max(0, net.feature_height())} * std::max(0, net.feature_width());
  h.x_weights.resize(static_cast<size_t>(std::max(0, h.x_bins) * features));
  h.x_bias.resize(static_cast<size_t>(std::max(0, h.x_bins)));
  h.y_weights.resize(static_cast<size_t>(std::max(0, h.y_bins) * features));
  h.y_bias.resize(static_cast<size_t>(std::max(0, h.y_bins)));
  out.emplace_back("heads.x.weight", &h.x_weights);
  out.emplace_back("heads.x.bias", &h.x_bias);
  out.emplace_back("heads.y.weight", &h.y_weights);
  out.emplace_back("heads.y.bias", &h.y_bias);
  return out;
}

// Floats the architecture's tensors take, in double so that absurd sizes cannot overflow.
// Every layer's sizes within bounds before anything is sized from them (a stride of 0 would
// divide by zero, a kernel of 2^30 would ask for exabytes).
absl::Status CheckArchitectureBounds(const SPoseNetwork& net) {
  constexpr int kMaxSide = 1 << 16, kMaxChannels = 1 << 14, kMaxKernel = 64, kMaxStride = 64;
  const auto check = [&](const ConvLayer& c) -> absl::Status {
    if (c.in_channels < 1 || c.in_channels > kMaxChannels || c.out_channels < 1 ||
        c.out_channels > kMaxChannels || c.kernel < 1 || c.kernel > kMaxKernel || c.stride < 1 ||
        c.stride > kMaxStride || c.padding < 0 || c.padding > kMaxKernel) {
      return absl::InvalidArgumentError(
          absl::StrCat("layer '", c.name, "': channels must be 1..", kMaxChannels, ", kernel 1..",
                       kMaxKernel, ", stride 1..", kMaxStride, ", padding 0..", kMaxKernel));
    }
    return absl::OkStatus();
  };
  if (net.input_height < 1 || net.input_height > kMaxSide || net.input_width < 1 ||
      net.input_width > kMaxSide || net.frames < 1 || net.frames > 1024 || net.input_pool < 1 ||
      net.input_pool > kMaxSide) {
    return absl::InvalidArgumentError(
        absl::StrCat("the input must be 1..", kMaxSide, " pixels a side, frames 1..1024"));
  }
  if (net.heads.x_bins < 1 || net.heads.x_bins > kMaxSide * 16 || net.heads.y_bins < 1 ||
      net.heads.y_bins > kMaxSide * 16 || net.heads.landmarks < 1 ||
      net.heads.landmarks > kMaxChannels) {
    return absl::InvalidArgumentError("heads: bins and landmarks out of range");
  }
  RETURN_IF_ERROR(check(net.stem));
  RETURN_IF_ERROR(check(net.final_conv));
  for (const SewBlock& b : net.blocks) {
    for (const ConvLayer& c : b.main) {
      RETURN_IF_ERROR(check(c));
    }
    if (b.has_downsample) {
      RETURN_IF_ERROR(check(b.downsample));
    }
  }
  return absl::OkStatus();
}

double FloatsNeeded(const SPoseNetwork& net) {
  const auto conv = [](const ConvLayer& c) {
    return static_cast<double>(c.out_channels) * c.kernel * c.kernel * c.in_channels +
           c.out_channels;
  };
  double total = conv(net.stem) + conv(net.final_conv);
  for (const SewBlock& b : net.blocks) {
    for (const ConvLayer& c : b.main) total += conv(c);
    if (b.has_downsample) total += conv(b.downsample);
  }
  const double features =
      static_cast<double>(std::max(0, net.feature_height())) * std::max(0, net.feature_width());
  return total + (static_cast<double>(net.heads.x_bins) + net.heads.y_bins) * (features + 1);
}

nlohmann::json ConvToJson(const ConvLayer& c) {
  return {{"name", c.name},     {"in", c.in_channels}, {"out", c.out_channels},
          {"kernel", c.kernel}, {"stride", c.stride},  {"padding", c.padding}};
}

// Reads a field of a JSON object with a clear error.
template <typename T>
absl::Status Read(const nlohmann::json& doc, const char* key, const std::string& where, T& out) {
  if (!doc.is_object() || !doc.contains(key)) {
    return absl::InvalidArgumentError(absl::StrCat(where, ": no \"", key, "\""));
  }
  const nlohmann::json& v = doc[key];
  bool ok = false;
  if constexpr (std::is_same_v<T, bool>) {
    ok = v.is_boolean();
  } else if constexpr (std::is_integral_v<T>) {
    ok = v.is_number_integer() && v.get<int64_t>() >= 0 && v.get<int64_t>() <= (1 << 24);
  } else if constexpr (std::is_floating_point_v<T>) {
    ok = v.is_number();
  } else {
    ok = v.is_string();
  }
  if (!ok) return absl::InvalidArgumentError(absl::StrCat(where, ": bad \"", key, "\""));
  out = v.get<T>();
  return absl::OkStatus();
}

absl::Status ConvFromJson(const nlohmann::json& doc, const std::string& where, ConvLayer& c) {
  for (const absl::Status& s :
       {Read(doc, "name", where, c.name), Read(doc, "in", where, c.in_channels),
        Read(doc, "out", where, c.out_channels), Read(doc, "kernel", where, c.kernel),
        Read(doc, "stride", where, c.stride), Read(doc, "padding", where, c.padding)}) {
    if (!s.ok()) return s;
  }
  return absl::OkStatus();
}

absl::Status ArchitectureFromJson(const nlohmann::json& doc, SPoseNetwork& net) {
  const nlohmann::json input = doc.is_object() && doc.contains("input") ? doc["input"] : nullptr;
  for (const absl::Status& s :
       {Read(input, "height", "input", net.input_height),
        Read(input, "width", "input", net.input_width),
        Read(input, "pool", "input", net.input_pool),
        Read(input, "scale", "input", net.input_scale), Read(input, "frames", "input", net.frames),
        Read(doc, "threshold", "model", net.threshold),
        Read(doc, "stem_max_pool", "model", net.stem_max_pool)}) {
    if (!s.ok()) return s;
  }
  // Optional (models before the ReLU variant are spiking).
  if (doc.contains("neuron")) {
    const nlohmann::json& neuron = doc["neuron"];
    if (!neuron.is_string() || (neuron != "iaf" && neuron != "relu")) {
      return absl::InvalidArgumentError("model: \"neuron\" must be \"iaf\" or \"relu\"");
    }
    net.neuron = neuron == "relu" ? Neuron::kRelu : Neuron::kIntegrateAndFire;
  }
  RETURN_IF_ERROR(ConvFromJson(doc["stem"], "stem", net.stem));
  if (!doc.contains("blocks") || !doc["blocks"].is_array()) {
    return absl::InvalidArgumentError("model: \"blocks\" must be an array");
  }
  for (size_t i = 0; i < doc["blocks"].size(); ++i) {
    const nlohmann::json& b = doc["blocks"][i];
    const std::string where = absl::StrCat("blocks[", i, "]");
    SewBlock block;
    std::string connect;
    RETURN_IF_ERROR(Read(b, "name", where, block.name));
    RETURN_IF_ERROR(Read(b, "connect", where, connect));
    if (connect != "add" && connect != "iand") {
      return absl::InvalidArgumentError(absl::StrCat(where, ": connect must be add or iand"));
    }
    block.connect = connect == "add" ? Connect::kAdd : Connect::kIand;
    if (!b.contains("main") || !b["main"].is_array()) {
      return absl::InvalidArgumentError(absl::StrCat(where, ": \"main\" must be an array"));
    }
    for (size_t j = 0; j < b["main"].size(); ++j) {
      ConvLayer conv;
      if (absl::Status s = ConvFromJson(b["main"][j], absl::StrCat(where, ".main[", j, "]"), conv);
          !s.ok()) {
        return s;
      }
      block.main.push_back(std::move(conv));
    }
    block.has_downsample = b.contains("downsample") && !b["downsample"].is_null();
    if (block.has_downsample) {
      if (absl::Status s = ConvFromJson(b["downsample"], where + ".downsample", block.downsample);
          !s.ok()) {
        return s;
      }
    }
    net.blocks.push_back(std::move(block));
  }
  RETURN_IF_ERROR(ConvFromJson(doc["final"], "final", net.final_conv));
  const nlohmann::json heads = doc.contains("heads") ? doc["heads"] : nullptr;
  for (const absl::Status& s : {Read(heads, "landmarks", "heads", net.heads.landmarks),
                                Read(heads, "x_bins", "heads", net.heads.x_bins),
                                Read(heads, "y_bins", "heads", net.heads.y_bins),
                                Read(heads, "split_ratio", "heads", net.heads.split_ratio)}) {
    if (!s.ok()) return s;
  }
  return absl::OkStatus();
}

}  // namespace

absl::Status SaveModel(const SPoseModel& model, const std::string& directory) {
  RETURN_IF_ERROR(ValidateNetwork(model.network));
  const SPoseNetwork& net = model.network;
  nlohmann::json doc;
  doc["format"] = kFormat;
  doc["input"] = {{"height", net.input_height},
                  {"width", net.input_width},
                  {"pool", net.input_pool},
                  {"scale", net.input_scale},
                  {"frames", net.frames}};
  doc["threshold"] = net.threshold;
  doc["neuron"] = net.neuron == Neuron::kRelu ? "relu" : "iaf";
  doc["stem"] = ConvToJson(net.stem);
  doc["stem_max_pool"] = net.stem_max_pool;
  doc["blocks"] = nlohmann::json::array();
  for (const SewBlock& b : net.blocks) {
    nlohmann::json block = {{"name", b.name},
                            {"connect", b.connect == Connect::kAdd ? "add" : "iand"},
                            {"main", nlohmann::json::array()},
                            {"downsample", nullptr}};
    for (const ConvLayer& c : b.main) block["main"].push_back(ConvToJson(c));
    if (b.has_downsample) block["downsample"] = ConvToJson(b.downsample);
    doc["blocks"].push_back(block);
  }
  doc["final"] = ConvToJson(net.final_conv);
  doc["heads"] = {{"landmarks", net.heads.landmarks},
                  {"x_bins", net.heads.x_bins},
                  {"y_bins", net.heads.y_bins},
                  {"split_ratio", net.heads.split_ratio}};
  doc["tensors"] = nlohmann::json::array();
  std::error_code error;
  std::filesystem::create_directories(directory, error);
  std::ofstream weights(directory + "/weights.bin", std::ios::binary | std::ios::trunc);
  if (!weights) return absl::PermissionDeniedError("cannot write " + directory + "/weights.bin");
  ForEachTensor(net, [&](const std::string& name, const std::vector<float>& values) {
    doc["tensors"].push_back({{"name", name}, {"size", values.size()}});
    weights.write(reinterpret_cast<const char*>(values.data()),
                  static_cast<std::streamsize>(values.size() * sizeof(float)));
  });
  doc["metadata"] = model.metadata;
  std::ofstream manifest(directory + "/model.json", std::ios::trunc);
  manifest << doc.dump(2) << '\n';
  weights.close();
  manifest.close();
  if (!weights || !manifest) return absl::DataLossError("writing the model in " + directory);
  return absl::OkStatus();
}

absl::StatusOr<SPoseModel> LoadModel(const std::string& directory) {
  const std::string manifest_path = directory + "/model.json";
  std::error_code kind_error;
  if (std::filesystem::exists(manifest_path, kind_error) &&
      !std::filesystem::is_regular_file(manifest_path, kind_error)) {
    return absl::InvalidArgumentError(absl::StrCat(manifest_path, " is not a regular file"));
  }
  std::ifstream manifest(manifest_path);
  if (!manifest) return absl::NotFoundError(absl::StrCat("no model at ", manifest_path));
  const nlohmann::json doc = nlohmann::json::parse(manifest, nullptr, /*allow_exceptions=*/false);
  const auto error = [&](absl::string_view why) {
    return absl::InvalidArgumentError(absl::StrCat(manifest_path, ": ", why));
  };
  if (doc.is_discarded() || !doc.is_object()) return error("not a JSON object");
  if (!doc.contains("format") || doc["format"] != kFormat) {
    return error(absl::StrCat("\"format\" must be \"", kFormat, "\""));
  }
  SPoseModel model;
  if (absl::Status s = ArchitectureFromJson(doc, model.network); !s.ok()) return error(s.message());
  if (absl::Status s = CheckArchitectureBounds(model.network); !s.ok()) return error(s.message());
  // Sizes before any allocation: the architecture must need exactly the floats the file holds.
  std::error_code size_error;
  const uintmax_t file_bytes = std::filesystem::file_size(directory + "/weights.bin", size_error);
  if (size_error) return absl::NotFoundError(absl::StrCat("no ", directory, "/weights.bin"));
  const double needed = FloatsNeeded(model.network);
  if (needed * sizeof(float) != static_cast<double>(file_bytes)) {
    return error(absl::StrCat("the architecture needs ", needed, " floats, weights.bin holds ",
                              file_bytes / sizeof(float)));
  }
  const auto tensors = Tensors(model.network);
  const nlohmann::json& listed = doc.contains("tensors") ? doc["tensors"] : nlohmann::json();
  if (!listed.is_array() || listed.size() != tensors.size()) {
    return error(
        absl::StrCat("\"tensors\" must list the architecture's ", tensors.size(), " tensors"));
  }
  std::ifstream weights(directory + "/weights.bin", std::ios::binary);
  if (!weights) return absl::NotFoundError(absl::StrCat("no ", directory, "/weights.bin"));
  for (size_t i = 0; i < tensors.size(); ++i) {
    const auto& [name, values] = tensors[i];
    if (!listed[i].is_object() || listed[i].value("name", "") != name ||
        !listed[i].contains("size") || !listed[i]["size"].is_number_unsigned() ||
        listed[i]["size"].get<uint64_t>() != values->size()) {
      return error(absl::StrCat("tensor ", i, " must be \"", name, "\" of ", values->size(),
                                " floats (the architecture's)"));
    }
    weights.read(reinterpret_cast<char*>(values->data()),
                 static_cast<std::streamsize>(values->size() * sizeof(float)));
    if (!weights) return error(absl::StrCat("weights.bin ends inside tensor \"", name, "\""));
    for (const float v : *values) {
      if (!std::isfinite(v)) {
        return error(absl::StrCat("tensor \"", name, "\" holds a value that is not finite"));
      }
    }
  }
  if (weights.peek() != std::char_traits<char>::eof()) {
    return error("weights.bin is longer than its tensors");
  }
  if (absl::Status s = ValidateNetwork(model.network); !s.ok()) return error(s.message());
  if (doc.contains("metadata")) model.metadata = doc["metadata"];
  return model;
}

}  // namespace neuropose::spose
