// The real event recordings beside the project (../shared/data/events); tests skip when they
// are absent.
#pragma once

#include <algorithm>
#include <cstdint>
#include <string>
#include <vector>

#include <gtest/gtest.h>

#include "events/event.h"
#include "tests/shared_data.h"

namespace neuropose::test_support {

// ../shared/data/events/NAME, or "" when it is not there.
inline std::string RecordingPath(const std::string& name) {
  return SharedDataPath("events/" + name);
}

// evt3_sample.raw's reference figures (../shared/data/README.md): 219,596 events, the sums of x
// and y, the ON count and the first ten events. Checks `events` against them.
inline void ExpectEvt3SampleEvents(const std::vector<events::CdEvent>& events) {
  ASSERT_EQ(events.size(), 219596u);
  int64_t sum_x = 0, sum_y = 0, on = 0;
  for (const events::CdEvent& e : events) {
    sum_x += e.x;
    sum_y += e.y;
    on += e.polarity;
  }
  EXPECT_EQ(sum_x, 159113225);
  EXPECT_EQ(sum_y, 85638051);
  EXPECT_EQ(on, 115532);
  const std::vector<events::CdEvent> first_ten = {
      {11718656, 874, 200, 0},  {11718656, 806, 200, 1},  {11718656, 882, 201, 0},
      {11718656, 1085, 201, 1}, {11718656, 1235, 201, 1}, {11718656, 801, 203, 0},
      {11718656, 201, 203, 1},  {11718656, 559, 203, 1},  {11718656, 958, 203, 1},
      {11718656, 250, 202, 0}};
  EXPECT_TRUE(std::equal(first_ten.begin(), first_ten.end(), events.begin()));
}

}  // namespace neuropose::test_support
