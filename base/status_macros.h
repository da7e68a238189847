// Early returns on error for absl::Status and absl::StatusOr, which Debian 12's Abseil
// (20220623) does not provide yet.
//
//   RETURN_IF_ERROR(WriteHeader(out));               // returns the Status unless it is OK
//   ASSIGN_OR_RETURN(Mesh mesh, LoadMesh(path));     // declares `mesh`, or returns the error
//   ASSIGN_OR_RETURN(config.camera, LoadCamera(p));  // or assigns to what exists
//
// Both work in any function whose return type an absl::Status converts to (Status, StatusOr).
// The expression is evaluated once; `lhs` may not contain an unparenthesized comma.
#pragma once

#include <utility>

#include "absl/status/status.h"
#include "absl/status/statusor.h"

#define RETURN_IF_ERROR(expr)                                               \
  do {                                                                      \
    if (absl::Status neuropose_status_ = (expr); !neuropose_status_.ok()) { \
      return neuropose_status_;                                             \
    }                                                                       \
  } while (false)

#define ASSIGN_OR_RETURN(lhs, rexpr) \
  NEUROPOSE_ASSIGN_OR_RETURN_(NEUROPOSE_STATUS_CONCAT_(neuropose_statusor_, __LINE__), lhs, rexpr)

// Implementation details.
#define NEUROPOSE_ASSIGN_OR_RETURN_(statusor, lhs, rexpr)  \
  auto statusor = (rexpr);                                 \
  if (!statusor.ok()) return std::move(statusor).status(); \
  lhs = *std::move(statusor)
#define NEUROPOSE_STATUS_CONCAT_INNER_(a, b) a##b
#define NEUROPOSE_STATUS_CONCAT_(a, b) NEUROPOSE_STATUS_CONCAT_INNER_(a, b)
