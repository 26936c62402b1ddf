#pragma once
// The server's two error mappings, each in one place (docs/design.md §6): RocksDB Status → srd::Error
// (the store throws), srd::Error kind → grpc::StatusCode (the handlers answer).

#include <exception>
#include <string>

#include <grpcpp/support/status.h>
#include <rocksdb/status.h>

#include "core/error.hpp"

namespace srd::server {

// Throws srd::Error when `status` is not OK: corruption (a checksum mismatch) is kDataLoss, I/O
// errors are kInternal, a full
// disk or a busy/locked database kResourceExhausted / kFailedPrecondition.
void check(const rocksdb::Status& status, const std::string& what);

grpc::StatusCode grpc_code(ErrorKind kind);

// The code's name as gRPC spells it ("FAILED_PRECONDITION"), for log lines.
const char* status_code_name(grpc::StatusCode code);

// Runs `work` and maps what it throws: srd::Error by kind, std::bad_alloc to RESOURCE_EXHAUSTED,
// anything else to INTERNAL.
template <class Work>
grpc::Status mapped_status(Work&& work) {
  try {
    work();
    return grpc::Status::OK;
  } catch (const Error& e) {
    return grpc::Status(grpc_code(e.kind()), e.what());
  } catch (const std::bad_alloc&) {
    return grpc::Status(grpc::StatusCode::RESOURCE_EXHAUSTED, "out of memory");
  } catch (const std::exception& e) {
    return grpc::Status(grpc::StatusCode::INTERNAL, std::string("internal error: ") + e.what());
  }
}

}  // namespace srd::server
