// Work done by a neuromorphic network, in the network's own terms. Executors accumulate it;
// energy and latency models (e.g. the Loihi 2 model) price it.
#pragma once

#include <cstdint>

namespace neuropose::cost {

struct WorkCounts {
  // Barrier-synchronized time steps of the whole network.
  int64_t time_steps = 0;
  // Neuron updates of the layer the orchestration neuron has invoked in that step.
  int64_t neuron_updates_active = 0;
  // Updates of suppressed neurons, which hardware still services every step.
  int64_t neuron_updates_inactive = 0;
  // Synaptic operations: one per (sending neuron, receiving neuron) pair per message.
  int64_t synaptic_ops = 0;
  // Messages sent (graded spikes with a non-zero payload, or binary spikes).
  int64_t spikes = 0;

  WorkCounts& operator+=(const WorkCounts& other) {
    time_steps += other.time_steps;
    neuron_updates_active += other.neuron_updates_active;
    neuron_updates_inactive += other.neuron_updates_inactive;
    synaptic_ops += other.synaptic_ops;
    spikes += other.spikes;
    return *this;
  }
  // The work of `times` repetitions of this work.
  WorkCounts Repeated(int64_t times) const {
    return {time_steps * times, neuron_updates_active * times, neuron_updates_inactive * times,
            synaptic_ops * times, spikes * times};
  }
  friend bool operator==(const WorkCounts&, const WorkCounts&) = default;
};

}  // namespace neuropose::cost
