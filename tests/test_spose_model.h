// A small SPose model with random weights for the built-in scene's camera, and the scene's
// first events: what the daemon's event-path tests serve and send.
#pragma once

#include <string>
#include <vector>

#include <gtest/gtest.h>

#include "events/event.h"
#include "sim/default_scene.h"
#include "sim/event_simulator.h"
#include "tests/random_spose_model.h"

namespace neuropose::test_support {

// The random-weight test model (tests/random_spose_model.h) as `root/testnet`.
inline std::string WriteTestModel(const std::string& root) {
  absl::StatusOr<std::string> dir = WriteRandomSPoseModel(root);
  EXPECT_TRUE(dir.ok()) << dir.status();
  return dir.ok() ? *dir : "";
}

// The built-in scene's first 0.25 s of events.
inline std::vector<events::CdEvent> SceneEvents() {
  events::CollectingSink sink;
  EXPECT_TRUE(sim::Simulate(sim::DefaultScene(), {}, sink, [](const sim::TruthRecord&) {}).ok());
  std::vector<events::CdEvent> out;
  for (const events::CdEvent& e : sink.events) {
    if (e.t_us - sink.events.front().t_us < 250'000) out.push_back(e);
  }
  return out;
}

}  // namespace neuropose::test_support
