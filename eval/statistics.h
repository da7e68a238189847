// Summary statistics the experiments report.
#pragma once

#include <vector>

namespace neuropose::eval {

struct MeanStd {
  double mean = 0;
  double std = 0;
};

// Mean and sample standard deviation (n - 1; 0 for fewer than two values).
MeanStd Summarize(const std::vector<double>& values);

// The median, the mean of the two middle values for an even count; 0 when empty.
double Median(std::vector<double> values);

}  // namespace neuropose::eval
