#include "server/auth.hpp"

#include <cstdio>
#include <fstream>
#include <sstream>

#include <grpcpp/security/server_credentials.h>
#include <openssl/bio.h>
#include <openssl/crypto.h>
#include <openssl/evp.h>
#include <openssl/pem.h>
#include <openssl/x509.h>

#include "core/error.hpp"
#include "server/serve.hpp"
#include "server/server.hpp"

namespace srd::server {
namespace {

constexpr size_t kMinTokenLength = 16;
constexpr size_t kMaxTokenLength = 4096;
constexpr const char* kOpenPathPrefix = "/grpc.health.v1.Health/";

std::string trimmed(const std::string& s) {
  const size_t begin = s.find_first_not_of(" \t\r");
  if (begin == std::string::npos) return {};
  return s.substr(begin, s.find_last_not_of(" \t\r") - begin + 1);
}

struct BioFree {
  void operator()(BIO* b) const { BIO_free(b); }
};
struct X509Free {
  void operator()(X509* x) const { X509_free(x); }
};
struct KeyFree {
  void operator()(EVP_PKEY* k) const { EVP_PKEY_free(k); }
};
using BioPtr = std::unique_ptr<BIO, BioFree>;

BioPtr memory_bio(const std::string& pem) { return BioPtr(BIO_new_mem_buf(pem.data(), static_cast<int>(pem.size()))); }

// The first certificate of `pem`, or kInvalidArgument naming the file.
std::unique_ptr<X509, X509Free> parse_certificate(const std::string& pem, const std::string& path) {
  BioPtr bio = memory_bio(pem);
  std::unique_ptr<X509, X509Free> cert(PEM_read_bio_X509(bio.get(), nullptr, nullptr, nullptr));
  if (!cert) throw invalid_argument(path + " holds no PEM certificate");
  return cert;
}

std::unique_ptr<EVP_PKEY, KeyFree> parse_private_key(const std::string& pem, const std::string& path) {
  BioPtr bio = memory_bio(pem);
  std::unique_ptr<EVP_PKEY, KeyFree> key(PEM_read_bio_PrivateKey(bio.get(), nullptr, nullptr, nullptr));
  if (!key) throw invalid_argument(path + " holds no unencrypted PEM private key");
  return key;
}

}  // namespace

std::vector<std::string> read_token_file(const std::string& path) {
  std::istringstream in(read_config_file(path, "token file"));
  std::vector<std::string> tokens;
  std::string line;
  for (int number = 1; std::getline(in, line); ++number) {
    const std::string token = trimmed(line);
    if (token.empty() || token[0] == '#') continue;
    const std::string where = path + " line " + std::to_string(number);
    if (token.size() < kMinTokenLength || token.size() > kMaxTokenLength)
      throw invalid_argument(where + ": a token has " + std::to_string(kMinTokenLength) + " to " +
                             std::to_string(kMaxTokenLength) + " characters, this one " + std::to_string(token.size()));
    for (unsigned char c : token)
      if (c <= 0x20 || c >= 0x7f) throw invalid_argument(where + ": a token is printable ASCII without spaces");
    tokens.push_back(token);
  }
  if (tokens.empty()) throw invalid_argument(path + " holds no token (one per line; '#' starts a comment)");
  return tokens;
}

std::array<unsigned char, 32> sha256(const std::string& text) {
  std::array<unsigned char, 32> digest{};
  unsigned int size = 0;
  if (EVP_Digest(text.data(), text.size(), digest.data(), &size, EVP_sha256(), nullptr) != 1 || size != digest.size())
    throw Error(ErrorKind::kInternal, "SHA-256 failed");
  return digest;
}

BearerTokenProcessor::BearerTokenProcessor(const std::vector<std::string>& tokens) {
  if (tokens.empty()) throw invalid_argument("token authentication needs at least one token");
  for (const auto& t : tokens) digests_.push_back(sha256(t));
}

bool BearerTokenProcessor::accepts(const std::string& token) const {
  const std::array<unsigned char, 32> presented = sha256(token);
  int matched = 0;  // no early exit: every digest is compared whatever matched before
  for (const auto& d : digests_) matched |= CRYPTO_memcmp(presented.data(), d.data(), d.size()) == 0;
  return matched != 0;
}

grpc::Status BearerTokenProcessor::Process(const InputMetadata& auth_metadata, grpc::AuthContext*,
                                           OutputMetadata* consumed_auth_metadata, OutputMetadata*) {
  const auto path = auth_metadata.find(":path");
  if (path != auth_metadata.end() && path->second.starts_with(kOpenPathPrefix)) return grpc::Status::OK;
  const auto header = auth_metadata.find("authorization");
  if (header == auth_metadata.end())
    return grpc::Status(grpc::StatusCode::UNAUTHENTICATED,
                        "no token: this server needs 'authorization: Bearer TOKEN' (srd --token-file FILE or SRD_TOKEN)");
  if (auth_metadata.count("authorization") > 1)
    return grpc::Status(grpc::StatusCode::UNAUTHENTICATED, "more than one authorization header");
  const std::string value(header->second.data(), header->second.size());
  constexpr std::string_view kScheme = "Bearer ";
  if (value.size() <= kScheme.size() || value.compare(0, kScheme.size(), kScheme) != 0)
    return grpc::Status(grpc::StatusCode::UNAUTHENTICATED, "the authorization header is not 'Bearer TOKEN'");
  if (!accepts(value.substr(kScheme.size())))
    return grpc::Status(grpc::StatusCode::UNAUTHENTICATED, "invalid token");
  consumed_auth_metadata->emplace("authorization", value);  // the handlers never see the secret
  return grpc::Status::OK;
}

bool is_loopback_listen(const std::string& listen) {
  if (listen.rfind("unix:", 0) == 0 || listen.rfind("unix-abstract:", 0) == 0) return true;
  std::string host = listen.substr(0, listen.rfind(':'));
  if (host.size() >= 2 && host.front() == '[' && host.back() == ']') host = host.substr(1, host.size() - 2);
  if (host == "localhost" || host == "::1") return true;
  // 127.0.0.0/8 written as a dotted quad.
  unsigned a = 0, b = 0, c = 0, d = 0;
  char end = 0;
  return std::sscanf(host.c_str(), "%u.%u.%u.%u%c", &a, &b, &c, &d, &end) == 4 && a == 127 && b < 256 && c < 256 &&
         d < 256;
}

std::shared_ptr<grpc::ServerCredentials> server_credentials(const ServerOptions& options) {
  const bool tls = !options.tls_cert_file.empty() || !options.tls_key_file.empty();
  if (!tls) {
    if (!options.tls_client_ca_file.empty())
      throw invalid_argument("a client CA (--tls-client-ca) needs the server's own --tls-cert and --tls-key");
    if (!options.auth_token_file.empty())
      throw Error(ErrorKind::kFailedPrecondition,
                  "token authentication needs TLS (--tls-cert, --tls-key): a bearer token over plaintext can be read on the wire");
    if (!options.insecure && !is_loopback_listen(options.listen))
      throw Error(ErrorKind::kFailedPrecondition,
                  "refusing to listen on " + options.listen +
                      " without TLS: give --tls-cert and --tls-key, or --insecure to serve plaintext beyond this machine");
    return grpc::InsecureServerCredentials();
  }
  if (options.tls_cert_file.empty() || options.tls_key_file.empty())
    throw invalid_argument("TLS needs both --tls-cert and --tls-key");
  const std::string cert_pem = read_config_file(options.tls_cert_file, "TLS certificate");
  const std::string key_pem = read_config_file(options.tls_key_file, "TLS key");
  const auto cert = parse_certificate(cert_pem, options.tls_cert_file);
  const auto key = parse_private_key(key_pem, options.tls_key_file);
  if (X509_check_private_key(cert.get(), key.get()) != 1)
    throw invalid_argument("the key " + options.tls_key_file + " does not belong to the certificate " +
                           options.tls_cert_file);

  grpc::SslServerCredentialsOptions ssl;
  ssl.pem_key_cert_pairs.push_back({key_pem, cert_pem});
  if (!options.tls_client_ca_file.empty()) {
    ssl.pem_root_certs = read_config_file(options.tls_client_ca_file, "TLS client CA");
    parse_certificate(ssl.pem_root_certs, options.tls_client_ca_file);
    ssl.client_certificate_request = GRPC_SSL_REQUEST_AND_REQUIRE_CLIENT_CERTIFICATE_AND_VERIFY;
  }
  std::shared_ptr<grpc::ServerCredentials> credentials = grpc::SslServerCredentials(ssl);
  if (!options.auth_token_file.empty())
    credentials->SetAuthMetadataProcessor(
        std::make_shared<BearerTokenProcessor>(read_token_file(options.auth_token_file)));
  return credentials;
}

}  // namespace srd::server
