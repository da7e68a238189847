#include "spose/input_frames.h"

#include <algorithm>

namespace neuropose::spose {

void PoolFrame(const events::EventStack& stack, int frame, int pool, float scale,
               std::vector<float>& hwc) {
  const int H = (stack.height + pool - 1) / pool;
  const int W = (stack.width + pool - 1) / pool;
  hwc.assign(static_cast<size_t>(H) * W * 2, 0.f);
  for (int c = 0; c < 2; ++c) {
    for (int y = 0; y < stack.height; ++y) {
      for (int x = 0; x < stack.width; ++x) {
        const float count = stack.at(frame, c, y, x);
        if (count != 0)
          hwc[(static_cast<size_t>(y / pool) * W + x / pool) * 2 + c] += count * scale;
      }
    }
  }
}

}  // namespace neuropose::spose
