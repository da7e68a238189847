#include "io/json_numbers.h"

#include "absl/strings/str_cat.h"

namespace neuropose::io {

absl::StatusOr<Eigen::MatrixXd> ReadNumberRows(const nlohmann::json& value,
                                               const std::string& field, int rows, int cols) {
  if (!value.is_array()) {
    return absl::InvalidArgumentError(absl::StrCat("\"", field, "\" must be an array"));
  }
  if (rows >= 0 && value.size() != static_cast<size_t>(rows)) {
    return absl::InvalidArgumentError(
        absl::StrCat("\"", field, "\" has ", value.size(), " rows, expected ", rows));
  }
  Eigen::MatrixXd matrix(static_cast<Eigen::Index>(value.size()), cols);
  for (size_t r = 0; r < value.size(); ++r) {
    const nlohmann::json& row = value[r];
    if (!row.is_array() || row.size() != static_cast<size_t>(cols)) {
      return absl::InvalidArgumentError(
          absl::StrCat("\"", field, "\"[", r, "] must be an array of ", cols, " numbers"));
    }
    for (int c = 0; c < cols; ++c) {
      const nlohmann::json& entry = row[static_cast<size_t>(c)];
      if (!entry.is_number()) {
        return absl::InvalidArgumentError(
            absl::StrCat("\"", field, "\"[", r, "] must hold numbers"));
      }
      matrix(static_cast<Eigen::Index>(r), c) = entry.get<double>();
    }
  }
  return matrix;
}

absl::StatusOr<Eigen::Matrix3d> ReadMatrix3(const nlohmann::json& doc, const char* field) {
  if (!doc.contains(field)) return absl::InvalidArgumentError(absl::StrCat("no \"", field, "\""));
  absl::StatusOr<Eigen::MatrixXd> m = ReadNumberRows(doc[field], field, 3, 3);
  if (!m.ok()) return m.status();
  return Eigen::Matrix3d(*m);
}

nlohmann::json NumberRows(const Eigen::MatrixXd& matrix) {
  nlohmann::json rows = nlohmann::json::array();
  for (Eigen::Index r = 0; r < matrix.rows(); ++r) {
    nlohmann::json row = nlohmann::json::array();
    for (Eigen::Index c = 0; c < matrix.cols(); ++c) row.push_back(matrix(r, c));
    rows.push_back(std::move(row));
  }
  return rows;
}

}  // namespace neuropose::io
