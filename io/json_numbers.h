// Reading numeric matrices out of JSON documents (problem lines, datasets, configs), with
// errors that name the offending field.
#pragma once

#include <string>

#include <Eigen/Core>
#include <nlohmann/json.hpp>

#include "absl/status/statusor.h"

namespace neuropose::io {

// An array of `cols`-number arrays, e.g. [[u, v], ...] or a 3x3 matrix. `rows` < 0 accepts any
// count. INVALID_ARGUMENT, naming `field` and the index, for a wrong shape or a non-number;
// non-finite values cannot be written in JSON, so every number read is finite.
absl::StatusOr<Eigen::MatrixXd> ReadNumberRows(const nlohmann::json& value,
                                               const std::string& field, int rows, int cols);

// The 3x3 matrix at doc[field]; INVALID_ARGUMENT naming the field when it is absent or is not one.
absl::StatusOr<Eigen::Matrix3d> ReadMatrix3(const nlohmann::json& doc, const char* field);

// The inverse: a matrix as an array of rows, e.g. R as [[r00, r01, r02], ...].
nlohmann::json NumberRows(const Eigen::MatrixXd& matrix);

}  // namespace neuropose::io
