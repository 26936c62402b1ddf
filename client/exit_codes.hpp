#pragma once
// The CLI's one mapping from core's error kinds to exit codes (docs/design.md §6):
// 0 ok, 1 internal, 2 usage, 3 bad input.

#include "core/error.hpp"

namespace srd::cli {

inline constexpr int kExitOk = 0;
inline constexpr int kExitInternal = 1;
inline constexpr int kExitUsage = 2;
inline constexpr int kExitBadInput = 3;

inline int exit_code(ErrorKind kind) {
  switch (kind) {
    case ErrorKind::kInvalidArgument:
    case ErrorKind::kNotFound:
    case ErrorKind::kNotPositiveDefinite:
    case ErrorKind::kFailedPrecondition:
    case ErrorKind::kResourceExhausted:
      return kExitBadInput;
    case ErrorKind::kInternal:
    case ErrorKind::kDataLoss:  // the server's store is damaged: not the caller's input
      return kExitInternal;
  }
  return kExitInternal;
}

}  // namespace srd::cli
