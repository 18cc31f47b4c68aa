// RETURN_IF_ERROR and ASSIGN_OR_RETURN: Debian's Abseil 20220623 has neither.
#pragma once

#include "absl/status/status.h"
#include "absl/status/statusor.h"

#define PREDRECON_CONCAT_INNER_(a, b) a##b
#define PREDRECON_CONCAT_(a, b) PREDRECON_CONCAT_INNER_(a, b)

// Returns the status of `expr` from the enclosing function when it is not OK.
#define RETURN_IF_ERROR(expr)                                   \
  do {                                                          \
    ::absl::Status predrecon_status_ = (expr);                  \
    if (!predrecon_status_.ok()) return predrecon_status_;      \
  } while (0)

// `lhs = value of expr` when `expr` (an absl::StatusOr) is OK; otherwise
// returns its status. `lhs` may declare a variable: ASSIGN_OR_RETURN(auto x, F());
#define ASSIGN_OR_RETURN(lhs, expr) \
  PREDRECON_ASSIGN_OR_RETURN_IMPL_(PREDRECON_CONCAT_(predrecon_statusor_, __LINE__), lhs, expr)

#define PREDRECON_ASSIGN_OR_RETURN_IMPL_(statusor, lhs, expr) \
  auto statusor = (expr);                                      \
  if (!statusor.ok()) return std::move(statusor).status();     \
  lhs = std::move(statusor).value()
