#pragma once
// The main loop shared by srd-server and srd-router: block SIGTERM and SIGINT in every thread
// (gRPC's and TBB's threads inherit the mask), start the service, print "listening HOST:PORT" on
// stdout (tests and scripts read the bound port from it) — and "http HOST:PORT" on the next line
// when the service has an HTTP listener (srd-server --http) — wait for a signal, and return, which
// destroys the service: a graceful drain (docs/design.md §6). Errors are one line on stderr.

#include <pthread.h>

#include <csignal>
#include <cstdio>
#include <exception>
#include <fstream>
#include <sstream>
#include <optional>
#include <string>

#include <CLI/CLI.hpp>

#include "core/error.hpp"

namespace srd::server {

// `start()` returns the running service (anything with address()); the exit code: 0 after a
// signal, 1 when it failed. Call before starting any thread.
template <class Start>
int serve_until_signal(const char* program, Start start) {
  sigset_t signals;
  sigemptyset(&signals);
  sigaddset(&signals, SIGTERM);
  sigaddset(&signals, SIGINT);
  pthread_sigmask(SIG_BLOCK, &signals, nullptr);
  try {
    auto service = start();
    std::printf("listening %s\n", service->address().c_str());
    if constexpr (requires { service->http_address(); })
      if (const std::string http = service->http_address(); !http.empty()) std::printf("http %s\n", http.c_str());
    std::fflush(stdout);
    int signal = 0;
    sigwait(&signals, &signal);
    std::fprintf(stderr, "%s: %s, draining\n", program, signal == SIGTERM ? "SIGTERM" : "SIGINT");
  } catch (const Error& e) {
    std::fprintf(stderr, "%s: %s\n", program, e.what());
    return 1;
  } catch (const std::exception& e) {
    std::fprintf(stderr, "%s: internal error: %s\n", program, e.what());
    return 1;
  }
  std::fprintf(stderr, "%s: stopped\n", program);
  return 0;
}

// The listening side's security flags, the same on srd-server and srd-router (server/auth.hpp):
// --tls-cert, --tls-key, --tls-client-ca, --auth-token-file, --insecure; `who` names the process
// in the certificate's help ("server", "router").
template <class Options>
void add_listen_security_flags(CLI::App& app, Options& options, const std::string& who) {
  app.add_option("--tls-cert", options.tls_cert_file, "PEM certificate (chain) of the " + who + ": serve TLS")
      ->check(CLI::ExistingFile);
  app.add_option("--tls-key", options.tls_key_file, "PEM private key of --tls-cert")->check(CLI::ExistingFile);
  app.add_option("--tls-client-ca", options.tls_client_ca_file,
                 "PEM CA certificates: require client certificates signed by them (mutual TLS)")
      ->check(CLI::ExistingFile);
  app.add_option("--auth-token-file", options.auth_token_file,
                 "bearer tokens, one per line ('#' comments): every call but the health check must carry one (needs TLS)")
      ->check(CLI::ExistingFile);
  app.add_flag("--insecure", options.insecure, "allow a plaintext listen on a non-loopback address");
}

// Parses a main's flags with `--quiet` added (no per-request log lines, into `quiet`); an exit code
// when the program must stop instead: 0 after --help, 2 for a usage error.
inline std::optional<int> parse_flags(CLI::App& app, int argc, char** argv, bool& quiet) {
  app.add_flag("--quiet", quiet, "no per-request log lines");
  try {
    app.parse(argc, argv);
  } catch (const CLI::ParseError& e) {
    return app.exit(e) == 0 ? 0 : 2;
  }
  return std::nullopt;
}

// The bytes of a file the service or its client is configured with (certificates, keys, tokens);
// kNotFound naming `what` and the path when it cannot be read.
inline std::string read_config_file(const std::string& path, const std::string& what) {
  std::ifstream in(path, std::ios::binary);
  if (!in) throw Error(ErrorKind::kNotFound, "cannot read " + what + " " + path);
  std::ostringstream bytes;
  bytes << in.rdbuf();
  return bytes.str();
}

}  // namespace srd::server
