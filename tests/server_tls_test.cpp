// TLS and token authentication through the real binaries (issue 19): srd-server with a
// certificate made at run time and a token file, the srd CLI with --tls-ca and --token-file or
// SRD_TOKEN; mutual TLS; the refusal of a plaintext listen beyond loopback. The token check's
// unit behaviour (server/auth.hpp) is tested first.

#include <signal.h>

#include <string>

#include <gtest/gtest.h>

#include "server/auth.hpp"
#include "tests/server_fixtures.hpp"
#include "tests/server_processes.hpp"
#include "tests/test_certificates.hpp"

namespace srd {
namespace {

using test::CliRun;
using test::srd_cli;

constexpr const char* kToken = "srd-test-token-0123456789abcdef";
constexpr const char* kRotatedToken = "srd-second-token-fedcba9876543210";

TEST(BearerToken, AcceptsEveryConfiguredTokenAndNothingElse) {
  server::BearerTokenProcessor processor({kToken, kRotatedToken});
  EXPECT_TRUE(processor.accepts(kToken));
  EXPECT_TRUE(processor.accepts(kRotatedToken));
  EXPECT_FALSE(processor.accepts(""));
  EXPECT_FALSE(processor.accepts(std::string(kToken) + "x"));  // a longer token with the right prefix
  EXPECT_FALSE(processor.accepts(std::string(kToken).substr(0, 20)));
  std::string flipped = kToken;
  flipped.back() ^= 1;
  EXPECT_FALSE(processor.accepts(flipped));
}

TEST(BearerToken, HealthIsOpenEverythingElseNeedsTheHeader) {
  server::BearerTokenProcessor processor({kToken});
  auto run = [&](std::vector<std::pair<std::string, std::string>> headers) {
    std::vector<std::string> storage;  // string_ref points into these
    for (auto& [k, v] : headers) storage.push_back(k), storage.push_back(v);
    grpc::AuthMetadataProcessor::InputMetadata in;
    for (size_t i = 0; i < storage.size(); i += 2) in.emplace(storage[i], storage[i + 1]);
    grpc::AuthMetadataProcessor::OutputMetadata consumed, response;
    const grpc::Status s = processor.Process(in, nullptr, &consumed, &response);
    return std::make_pair(s, consumed.size());
  };
  EXPECT_TRUE(run({{":path", "/grpc.health.v1.Health/Check"}}).first.ok());
  auto [missing, c0] = run({{":path", "/srd.v1.Srd/List"}});
  EXPECT_EQ(missing.error_code(), grpc::StatusCode::UNAUTHENTICATED);
  EXPECT_EQ(run({{":path", "/grpc.reflection.v1alpha.ServerReflection/ServerReflectionInfo"}}).first.error_code(),
            grpc::StatusCode::UNAUTHENTICATED);  // reflection is not open
  auto [good, consumed] = run({{":path", "/srd.v1.Srd/List"}, {"authorization", std::string("Bearer ") + kToken}});
  EXPECT_TRUE(good.ok());
  EXPECT_EQ(consumed, 1u);  // the handlers never see the token
  EXPECT_EQ(run({{":path", "/srd.v1.Srd/List"}, {"authorization", std::string("bearer ") + kToken}}).first.error_code(),
            grpc::StatusCode::UNAUTHENTICATED);
}

TEST(ListenSecurity, LoopbackAddresses) {
  for (const char* a : {"127.0.0.1:0", "127.3.4.5:80", "localhost:1", "[::1]:50051", "unix:/tmp/srd.sock"})
    EXPECT_TRUE(server::is_loopback_listen(a)) << a;
  for (const char* a : {"0.0.0.0:50051", "[::]:50051", "10.0.0.1:1", "example.org:50051", "127.0.0.1.example.org:1",
                        "128.0.0.1:1", ":50051"})
    EXPECT_FALSE(server::is_loopback_listen(a)) << a;
}

class TlsProcess : public ::testing::Test {
 protected:
  static void SetUpTestSuite() {
    dir_ = new test::TempDir;
    certs_ = new test::TestCertificates(test::make_certificates(dir_->path()));
    tokens_ = test::write_file(dir_->sub("tokens"), std::string("# srd tokens\n") + kToken + "\n\n  " + kRotatedToken + "\n");
    good_token_ = test::write_file(dir_->sub("good"), std::string(kRotatedToken) + "\n");
    bad_token_ = test::write_file(dir_->sub("bad"), "srd-test-token-0123456789abcdeX\n");
  }
  static void TearDownTestSuite() {
    delete certs_;
    delete dir_;
  }
  void TearDown() override {
    for (const auto& s : started_) {
      kill(s.pid, SIGTERM);
      EXPECT_EQ(test::wait_exit(s.pid, 30), 0);
    }
  }
  test::ServerProcess start(const std::string& name, std::vector<std::string> extra,
                            const std::string& listen = "127.0.0.1:0") {
    started_.push_back(test::start_server(dir_->sub(name), listen, extra));
    return started_.back();
  }

  static test::TempDir* dir_;
  static test::TestCertificates* certs_;
  static std::string tokens_, good_token_, bad_token_;
  std::vector<test::ServerProcess> started_;
};
test::TempDir* TlsProcess::dir_ = nullptr;
test::TestCertificates* TlsProcess::certs_ = nullptr;
std::string TlsProcess::tokens_, TlsProcess::good_token_, TlsProcess::bad_token_;

TEST_F(TlsProcess, TokenServerHealthOpenListNeedsTheToken) {
  const auto server = start("db-token", {"--tls-cert", certs_->server_cert, "--tls-key", certs_->server_key,
                                         "--auth-token-file", tokens_});
  const std::string at = " --server " + server.address + " --timeout 20";
  const std::string tls = " --tls-ca " + certs_->server_cert;

  CliRun health = srd_cli("health" + at + tls);  // open without a token
  EXPECT_EQ(health.exit_code, 0) << health.err;
  EXPECT_NE(health.out.find("SERVING"), std::string::npos);

  CliRun plaintext = srd_cli("health" + at);  // a plaintext client cannot talk to a TLS server
  EXPECT_EQ(plaintext.exit_code, 1);
  EXPECT_NE(plaintext.err.find("UNAVAILABLE"), std::string::npos) << plaintext.err;

  CliRun wrong_ca = srd_cli("health" + at + " --tls-ca " + certs_->other_cert);  // not the server's CA
  EXPECT_EQ(wrong_ca.exit_code, 1);
  EXPECT_NE(wrong_ca.err.find("UNAVAILABLE"), std::string::npos) << wrong_ca.err;

  CliRun no_token = srd_cli("list" + at + tls);
  EXPECT_EQ(no_token.exit_code, 3);
  EXPECT_NE(no_token.err.find("UNAUTHENTICATED: no token"), std::string::npos) << no_token.err;

  CliRun bad_token = srd_cli("list" + at + tls + " --token-file " + bad_token_);
  EXPECT_EQ(bad_token.exit_code, 3);
  EXPECT_NE(bad_token.err.find("UNAUTHENTICATED: invalid token"), std::string::npos) << bad_token.err;

  CliRun listed = srd_cli("list --json" + at + tls + " --token-file " + good_token_);
  EXPECT_EQ(listed.exit_code, 0) << listed.err;
  EXPECT_EQ(listed.out, "[]\n");

  CliRun from_env = srd_cli("list" + at + tls, std::string("SRD_TOKEN=") + kToken);
  EXPECT_EQ(from_env.exit_code, 0) << from_env.err;
  CliRun wrong_env = srd_cli("list" + at + tls, "SRD_TOKEN=not-the-token-at-all");
  EXPECT_EQ(wrong_env.exit_code, 3) << wrong_env.err;

  // srd match --server carries the same options.
  CliRun match = srd_cli("match a b --server " + server.address + tls + " --token-file " + good_token_);
  EXPECT_EQ(match.exit_code, 3);  // authenticated: the server answers NOT_FOUND, not UNAUTHENTICATED
  EXPECT_NE(match.err.find("NOT_FOUND"), std::string::npos) << match.err;

  CliRun token_plain = srd_cli("list" + at + " --token-file " + good_token_);  // a token never goes out in plaintext
  EXPECT_EQ(token_plain.exit_code, 3);
  EXPECT_NE(token_plain.err.find("a token is sent only over TLS"), std::string::npos) << token_plain.err;
}

TEST_F(TlsProcess, MutualTlsNeedsTheClientCertificate) {
  const auto server = start("db-mtls", {"--tls-cert", certs_->server_cert, "--tls-key", certs_->server_key,
                                        "--tls-client-ca", certs_->client_cert});
  const std::string at = " --server " + server.address + " --timeout 20 --tls-ca " + certs_->server_cert;
  CliRun with_cert = srd_cli("list --json" + at + " --tls-cert " + certs_->client_cert + " --tls-key " + certs_->client_key);
  EXPECT_EQ(with_cert.exit_code, 0) << with_cert.err;
  CliRun without = srd_cli("health" + at);
  EXPECT_EQ(without.exit_code, 1);
  EXPECT_NE(without.err.find("UNAVAILABLE"), std::string::npos) << without.err;
  CliRun other = srd_cli("health" + at + " --tls-cert " + certs_->other_cert + " --tls-key " + certs_->other_key);
  EXPECT_EQ(other.exit_code, 1);  // a certificate the client CA did not sign
}

TEST_F(TlsProcess, PlaintextListenBeyondLoopbackIsRefused) {
  const std::string binary = std::string(SRD_BINARY_DIR) + "/server/srd-server --db " + dir_->sub("db-open");
  test::CliRun refused = test::run_command(binary + " --listen 0.0.0.0:0");
  EXPECT_EQ(refused.exit_code, 1);
  EXPECT_EQ(refused.err,
            "srd-server: refusing to listen on 0.0.0.0:0 without TLS: give --tls-cert and --tls-key, or --insecure to "
            "serve plaintext beyond this machine\n");
  EXPECT_EQ(refused.out, "");
  // With --insecure it serves (stopped by the fixture), and with TLS it needs no flag.
  EXPECT_EQ(start("db-insecure", {"--insecure"}, "0.0.0.0:0").address.rfind("0.0.0.0:", 0), 0u);
  EXPECT_EQ(start("db-tls-open", {"--tls-cert", certs_->server_cert, "--tls-key", certs_->server_key}, "0.0.0.0:0")
                .address.rfind("0.0.0.0:", 0),
            0u);
  test::CliRun tokens_without_tls = test::run_command(binary + " --auth-token-file " + tokens_);
  EXPECT_EQ(tokens_without_tls.exit_code, 1);
  EXPECT_NE(tokens_without_tls.err.find("token authentication needs TLS"), std::string::npos) << tokens_without_tls.err;
}

}  // namespace
}  // namespace srd
