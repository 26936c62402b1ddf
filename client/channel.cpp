#include "client/channel.hpp"

#include <cstdlib>
#include <fstream>
#include <sstream>

#include <grpcpp/create_channel.h>
#include <grpcpp/security/credentials.h>
#include <grpcpp/support/channel_arguments.h>

#include "core/error.hpp"
#include "server/serve.hpp"

namespace srd::cli {
namespace {

// Adds the bearer token to every call's metadata.
class BearerTokenPlugin final : public grpc::MetadataCredentialsPlugin {
 public:
  explicit BearerTokenPlugin(std::string token) : header_("Bearer " + std::move(token)) {}
  bool IsBlocking() const override { return false; }
  const char* GetType() const override { return "srd-bearer-token"; }
  grpc::Status GetMetadata(grpc::string_ref, grpc::string_ref, const grpc::AuthContext&,
                           std::multimap<grpc::string, grpc::string>* metadata) override {
    metadata->emplace("authorization", header_);
    return grpc::Status::OK;
  }

 private:
  const std::string header_;
};

}  // namespace

void add_channel_options(CLI::App* cmd, ChannelOptions& o) {
  cmd->add_option("--tls-ca", o.tls_ca_file, "PEM CA certificates to verify srd-server's TLS certificate with (TLS on)");
  cmd->add_option("--tls-cert", o.tls_cert_file, "PEM client certificate (mutual TLS; with --tls-key and --tls-ca)");
  cmd->add_option("--tls-key", o.tls_key_file, "PEM private key of --tls-cert");
  cmd->add_option("--token-file", o.token_file,
                  "file whose first line is the bearer token (default: the SRD_TOKEN environment variable; needs TLS)");
}

std::string client_token(const ChannelOptions& o) {
  if (!o.token_file.empty()) {
    std::istringstream in(server::read_config_file(o.token_file, "token file"));
    std::string line;
    while (std::getline(in, line)) {
      const size_t begin = line.find_first_not_of(" \t\r");
      if (begin == std::string::npos || line[begin] == '#') continue;
      return line.substr(begin, line.find_last_not_of(" \t\r") - begin + 1);
    }
    throw invalid_argument(o.token_file + " holds no token");
  }
  const char* env = o.token_from_environment ? std::getenv("SRD_TOKEN") : nullptr;
  return env ? env : "";
}

std::shared_ptr<grpc::Channel> make_channel(const std::string& address, const ChannelOptions& o) {
  grpc::ChannelArguments args;
  args.SetMaxReceiveMessageSize(256 << 20);
  args.SetMaxSendMessageSize(256 << 20);
  return make_channel(address, o, args);
}

std::shared_ptr<grpc::Channel> make_channel(const std::string& address, const ChannelOptions& o,
                                            const grpc::ChannelArguments& args) {
  const std::string token = client_token(o);
  if (o.tls_ca_file.empty()) {
    if (!o.tls_cert_file.empty() || !o.tls_key_file.empty())
      throw invalid_argument("--tls-cert/--tls-key need --tls-ca (the CA that signed the server's certificate)");
    if (!token.empty())
      throw invalid_argument("a token is sent only over TLS: give --tls-ca (or unset SRD_TOKEN for a plaintext server)");
    return grpc::CreateCustomChannel(address, grpc::InsecureChannelCredentials(), args);
  }
  if (o.tls_cert_file.empty() != o.tls_key_file.empty())
    throw invalid_argument("mutual TLS needs both --tls-cert and --tls-key");
  grpc::SslCredentialsOptions ssl;
  ssl.pem_root_certs = server::read_config_file(o.tls_ca_file, "TLS CA");
  if (!o.tls_cert_file.empty()) {
    ssl.pem_cert_chain = server::read_config_file(o.tls_cert_file, "TLS client certificate");
    ssl.pem_private_key = server::read_config_file(o.tls_key_file, "TLS client key");
  }
  std::shared_ptr<grpc::ChannelCredentials> credentials = grpc::SslCredentials(ssl);
  if (!token.empty())
    credentials = grpc::CompositeChannelCredentials(
        credentials, grpc::MetadataCredentialsFromPlugin(std::make_unique<BearerTokenPlugin>(token)));
  return grpc::CreateCustomChannel(address, credentials, args);
}

}  // namespace srd::cli
