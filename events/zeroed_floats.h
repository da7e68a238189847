// A float array that starts as all zeros without writing them. A large one is mapped straight
// from the kernel (anonymous pages read as zero and take memory only once written), so an
// event stack of a large sensor, mostly zeros, costs what its events touch rather than 2·H·W
// floats a frame: a stream of a few events on a 1280 x 720 sensor holds kilobytes, not the
// 74 MB its stacker's frames span. Memory goes back to the kernel when the array is destroyed.
#pragma once

#include <cstddef>
#include <cstdlib>
#include <new>
#include <span>
#include <utility>

#include <sys/mman.h>

namespace neuropose::events {

#if defined(__SANITIZE_ADDRESS__)
inline constexpr bool kAddressSanitizer = true;
#elif defined(__has_feature)
inline constexpr bool kAddressSanitizer = __has_feature(address_sanitizer);
#else
inline constexpr bool kAddressSanitizer = false;
#endif

class ZeroedFloats {
 public:
  ZeroedFloats() = default;
  // Throws std::bad_alloc when the memory cannot be had.
  explicit ZeroedFloats(size_t size) : size_(size) {
    if (size == 0) return;
    const size_t bytes = size * sizeof(float);
    if (bytes / sizeof(float) != size) throw std::bad_alloc();
    if (Mapped()) {
      void* p = mmap(nullptr, bytes, PROT_READ | PROT_WRITE, MAP_PRIVATE | MAP_ANONYMOUS, -1, 0);
      if (p == MAP_FAILED) throw std::bad_alloc();
      data_ = static_cast<float*>(p);
    } else {
      data_ = static_cast<float*>(std::calloc(size, sizeof(float)));
      if (data_ == nullptr) throw std::bad_alloc();
    }
  }
  ZeroedFloats(ZeroedFloats&& other) noexcept
      : data_(std::exchange(other.data_, nullptr)), size_(std::exchange(other.size_, 0)) {}
  ZeroedFloats& operator=(ZeroedFloats&& other) noexcept {
    if (this != &other) {
      Release();
      data_ = std::exchange(other.data_, nullptr);
      size_ = std::exchange(other.size_, 0);
    }
    return *this;
  }
  ZeroedFloats(const ZeroedFloats&) = delete;
  ZeroedFloats& operator=(const ZeroedFloats&) = delete;
  ~ZeroedFloats() { Release(); }

  size_t size() const { return size_; }
  float* data() { return data_; }
  const float* data() const { return data_; }
  float& operator[](size_t i) { return data_[i]; }
  float operator[](size_t i) const { return data_[i]; }
  std::span<float> span() { return {data_, size_}; }
  std::span<const float> span() const { return {data_, size_}; }

 private:
  // Mapped from 1 MiB up (one mmap per stream or worker, never per stack); below, and in
  // AddressSanitizer builds so that its bounds checks cover the array, calloc.
  bool Mapped() const { return !kAddressSanitizer && size_ * sizeof(float) >= (size_t{1} << 20); }
  void Release() {
    if (data_ == nullptr) return;
    if (Mapped()) {
      munmap(data_, size_ * sizeof(float));
    } else {
      std::free(data_);
    }
    data_ = nullptr;
    size_ = 0;
  }

  float* data_ = nullptr;
  size_t size_ = 0;
};

}  // namespace neuropose::events
