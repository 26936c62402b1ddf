#pragma once
// Typed errors of core. Every boundary maps ErrorKind exactly once: the CLI to exit codes
// (client/exit_codes), the server to gRPC status codes. Kinds follow abseil's status codes.

#include <stdexcept>
#include <string>

namespace srd {

enum class ErrorKind {
  kInvalidArgument,    // bad input: malformed file, invalid mesh, bad parameter
  kNotPositiveDefinite,// a matrix that must be SPD is not (disconnected mesh, bad weights)
  kNotFound,           // a file or record that does not exist
  kFailedPrecondition, // valid input the method cannot handle (e.g. fewer than 4 extreme points)
  kResourceExhausted,  // a configured limit was exceeded
  kInternal,           // a bug or a library failure
  kDataLoss,           // stored data that fails its checksum or does not parse (issue 19)
};

class Error : public std::runtime_error {
 public:
  Error(ErrorKind kind, const std::string& message) : std::runtime_error(message), kind_(kind) {}
  ErrorKind kind() const { return kind_; }

 private:
  ErrorKind kind_;
};

inline Error invalid_argument(const std::string& message) {
  return Error(ErrorKind::kInvalidArgument, message);
}

}  // namespace srd
