#pragma once
// The client's channel to srd-server (issue 19): plaintext, or TLS verified against --tls-ca
// (with --tls-cert/--tls-key a client certificate for mutual TLS), and a bearer token from
// --token-file or the SRD_TOKEN environment variable sent as "authorization: Bearer TOKEN" on
// every call (grpc::MetadataCredentialsPlugin). gRPC sends call credentials only over TLS, so a
// token without --tls-ca is refused rather than silently dropped.

#include <memory>
#include <string>

#include <CLI/CLI.hpp>
#include <grpcpp/channel.h>
#include <grpcpp/support/channel_arguments.h>

namespace srd::cli {

struct ChannelOptions {
  std::string tls_ca_file;      // PEM roots the server's certificate must chain to: TLS on
  std::string tls_cert_file;    // client certificate (mutual TLS)
  std::string tls_key_file;     // its key
  std::string token_file;       // the token's first non-comment line; else SRD_TOKEN
  bool token_from_environment = true;  // false: SRD_TOKEN is not read (srd-router's shard channels)
};

// --tls-ca, --tls-cert, --tls-key, --token-file on `cmd`.
void add_channel_options(CLI::App* cmd, ChannelOptions& options);

// The token to send: --token-file's, else $SRD_TOKEN, else empty. Throws srd::Error
// (kNotFound: unreadable file, kInvalidArgument: no token in it).
std::string client_token(const ChannelOptions& options);

// A channel to `address` (host:port) with those credentials and the CLI's message limits.
// Throws srd::Error: kNotFound for an unreadable PEM file, kInvalidArgument for a client
// certificate without its key (or the reverse), or a token without TLS.
std::shared_ptr<grpc::Channel> make_channel(const std::string& address, const ChannelOptions& options);

// The same with the caller's channel arguments (message limits, reconnect backoff) instead of
// the CLI's; srd-router's channels to its shards.
std::shared_ptr<grpc::Channel> make_channel(const std::string& address, const ChannelOptions& options,
                                            const grpc::ChannelArguments& args);

}  // namespace srd::cli
