// Choices drawn from a fuzz input, front to back: each call consumes a few bytes and an input
// that has run out answers zeros, so that any byte string is a complete, valid recipe and a
// mutation of one byte changes one choice.
#pragma once

#include <algorithm>
#include <cstddef>
#include <cstdint>
#include <cstring>
#include <span>
#include <string>

namespace neuropose::fuzz {

class FuzzBytes {
 public:
  explicit FuzzBytes(std::span<const uint8_t> data) : data_(data) {}

  bool empty() const { return at_ >= data_.size(); }

  uint8_t Byte() { return at_ < data_.size() ? data_[at_++] : 0; }

  // In [0, n); n >= 1. Two bytes when n > 256, so that large ranges are reachable.
  uint32_t Below(uint32_t n) {
    if (n <= 1) return 0;
    uint32_t value = Byte();
    if (n > 256) value = (value << 8) | Byte();
    if (n > 65536) value = (value << 8) | Byte();
    return value % n;
  }

  // True with probability about 1/n; false once the input has run out, so that a short input
  // takes the usual branches.
  bool OneIn(uint32_t n) { return Below(n) == n - 1; }

  uint64_t Bits64() {
    uint64_t value = 0;
    for (int i = 0; i < 8; ++i) value = (value << 8) | Byte();
    return value;
  }

  // Any double, NaN and infinities included (the input's 8 bytes as IEEE 754).
  double AnyDouble() {
    const uint64_t bits = Bits64();
    double value;
    std::memcpy(&value, &bits, sizeof value);
    return value;
  }

  // Up to `max` bytes, as they come.
  std::string Bytes(size_t max) {
    const size_t n = std::min<size_t>(Below(static_cast<uint32_t>(max) + 1), data_.size() - at());
    std::string out(reinterpret_cast<const char*>(data_.data() + at()), n);
    at_ += n;
    return out;
  }

 private:
  size_t at() const { return std::min(at_, data_.size()); }

  std::span<const uint8_t> data_;
  size_t at_ = 0;
};

}  // namespace neuropose::fuzz
