#pragma once
// The transport security of srd-server (issue 19): TLS credentials, bearer-token authentication
// and the rule against an open plaintext listen. Kept out of the service handlers: the token is
// checked by a grpc::AuthMetadataProcessor that gRPC runs before any handler sees the call.
//
// Choices:
//  - Tokens: a file of one token per line; blank lines and lines starting with '#' are ignored,
//    surrounding spaces and tabs trimmed; a token is 16 to 4096 printable ASCII characters
//    without spaces (it travels as an HTTP/2 header value); the file must hold at least one.
//    Several tokens allow rotation (add the new one, move clients, drop the old one).
//  - The client sends "authorization: Bearer TOKEN". The server compares SHA-256 digests of the
//    presented token and of every configured token with CRYPTO_memcmp, all of them, so neither
//    the length nor the position of a mismatch nor which token matched shows in the time taken.
//  - Open without a token: the gRPC health service (grpc.health.v1.Health), so load balancers and
//    `srd health` probe without a secret. Reflection is NOT open: it lists the API, and a caller
//    allowed to use the API can pass the token to grpcurl (-H 'authorization: Bearer ...').
//  - Tokens need TLS: a bearer token over plaintext can be read on the wire, and gRPC runs an
//    AuthMetadataProcessor only on secure credentials, so --auth-token-file without
//    --tls-cert/--tls-key is refused.
//  - A listen address that is not loopback (127.0.0.0/8, ::1, localhost, unix:) needs TLS
//    unless `insecure` is set.

#include <array>
#include <memory>
#include <string>
#include <vector>

#include <grpcpp/security/auth_metadata_processor.h>
#include <grpcpp/security/server_credentials.h>

namespace srd::server {

struct ServerOptions;

// The bearer tokens of `path` (format above). Throws srd::Error: kNotFound when the file cannot
// be read, kInvalidArgument naming the line of a malformed token or an empty file.
std::vector<std::string> read_token_file(const std::string& path);

// The SHA-256 digest of `text`.
std::array<unsigned char, 32> sha256(const std::string& text);

// Checks "authorization: Bearer TOKEN" against the configured tokens before any handler runs:
// UNAUTHENTICATED when it is missing, not a Bearer credential, or no configured token.
class BearerTokenProcessor final : public grpc::AuthMetadataProcessor {
 public:
  explicit BearerTokenProcessor(const std::vector<std::string>& tokens);

  // True when `token` is one of the configured tokens; constant time in the token's content
  // and length (every configured digest is compared).
  bool accepts(const std::string& token) const;

  bool IsBlocking() const override { return false; }  // a few digests: no need for a thread hop
  grpc::Status Process(const InputMetadata& auth_metadata, grpc::AuthContext* context,
                       OutputMetadata* consumed_auth_metadata, OutputMetadata* response_metadata) override;

 private:
  std::vector<std::array<unsigned char, 32>> digests_;
};

// True when `listen` ("host:port", "[v6]:port" or "unix:path") only reaches this machine.
bool is_loopback_listen(const std::string& listen);

// The listening credentials of `options`: plaintext, or TLS from the PEM files (with the client
// certificate required and verified against tls_client_ca_file when given), with the bearer-token
// processor when auth_token_file is set. Throws srd::Error: kNotFound for an unreadable file,
// kInvalidArgument for a file that is no PEM certificate / key, a key that does not belong to
// the certificate, or a key without a certificate; kFailedPrecondition for a non-loopback
// plaintext listen without `insecure`, or tokens without TLS.
std::shared_ptr<grpc::ServerCredentials> server_credentials(const ServerOptions& options);

}  // namespace srd::server
