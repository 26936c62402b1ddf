#include "core/error.hpp"

namespace srd {

const char* error_kind_name(ErrorKind kind) {
  switch (kind) {
    case ErrorKind::kInvalidArgument: return "invalid argument";
    case ErrorKind::kNotPositiveDefinite: return "not positive definite";
    case ErrorKind::kNotFound: return "not found";
    case ErrorKind::kFailedPrecondition: return "failed precondition";
    case ErrorKind::kResourceExhausted: return "resource exhausted";
    case ErrorKind::kInternal: return "internal";
    case ErrorKind::kDataLoss: return "data loss";
  }
  return "unknown";
}

}  // namespace srd
