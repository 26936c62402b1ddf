#include "server/status.hpp"

namespace srd::server {

void check(const rocksdb::Status& status, const std::string& what) {
  if (status.ok()) return;
  ErrorKind kind = ErrorKind::kInternal;
  if (status.IsNotFound()) kind = ErrorKind::kNotFound;
  else if (status.IsCorruption()) kind = ErrorKind::kDataLoss;  // a block failed its checksum
  else if (status.IsNoSpace() || status.IsMemoryLimit()) kind = ErrorKind::kResourceExhausted;
  else if (status.IsBusy() || status.IsTimedOut() || status.IsTryAgain()) kind = ErrorKind::kResourceExhausted;
  else if (status.IsInvalidArgument()) kind = ErrorKind::kFailedPrecondition;  // a DB opened wrongly
  else if (status.IsIOError() && status.ToString().find("lock") != std::string::npos)
    kind = ErrorKind::kFailedPrecondition;  // another process holds the database
  throw Error(kind, "store: " + what + ": " + status.ToString());
}

grpc::StatusCode grpc_code(ErrorKind kind) {
  switch (kind) {
    case ErrorKind::kInvalidArgument: return grpc::StatusCode::INVALID_ARGUMENT;
    case ErrorKind::kNotPositiveDefinite: return grpc::StatusCode::INVALID_ARGUMENT;  // a mesh the solver rejects
    case ErrorKind::kNotFound: return grpc::StatusCode::NOT_FOUND;
    case ErrorKind::kFailedPrecondition: return grpc::StatusCode::FAILED_PRECONDITION;
    case ErrorKind::kResourceExhausted: return grpc::StatusCode::RESOURCE_EXHAUSTED;
    case ErrorKind::kInternal: return grpc::StatusCode::INTERNAL;
    case ErrorKind::kDataLoss: return grpc::StatusCode::DATA_LOSS;
  }
  return grpc::StatusCode::INTERNAL;
}

const char* status_code_name(grpc::StatusCode code) {
  switch (code) {
    case grpc::OK: return "OK";
    case grpc::CANCELLED: return "CANCELLED";
    case grpc::INVALID_ARGUMENT: return "INVALID_ARGUMENT";
    case grpc::DEADLINE_EXCEEDED: return "DEADLINE_EXCEEDED";
    case grpc::NOT_FOUND: return "NOT_FOUND";
    case grpc::ALREADY_EXISTS: return "ALREADY_EXISTS";
    case grpc::RESOURCE_EXHAUSTED: return "RESOURCE_EXHAUSTED";
    case grpc::FAILED_PRECONDITION: return "FAILED_PRECONDITION";
    case grpc::INTERNAL: return "INTERNAL";
    case grpc::UNAVAILABLE: return "UNAVAILABLE";
    default: return "ERROR";
  }
}

}  // namespace srd::server
