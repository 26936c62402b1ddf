// srd-router --shards A,B,C --listen ADDR: the srd.v1.Srd service over srd-server shards
// (server/router.hpp), until SIGTERM or SIGINT, then drains and exits 0. Like srd-server it prints
// "listening HOST:PORT" on stdout once it serves, so callers can pass port 0, and takes the same
// TLS and token flags (a plaintext listen beyond loopback refused without --insecure); the
// --shard-tls-* and --shard-token-file flags secure its channels to the shards.

#include <csignal>
#include <cstdio>
#include <exception>
#include <memory>
#include <optional>
#include <sstream>

#include <CLI/CLI.hpp>
#include <pthread.h>

#include "core/error.hpp"
#include "server/router.hpp"
#include "server/serve.hpp"

int main(int argc, char** argv) {
  CLI::App app{"srd-router: one srd.v1.Srd service over several srd-server shards (rendezvous placement by id)"};
  srd::server::RouterOptions options;
  options.listen = "127.0.0.1:50050";
  std::string shards, shard_template, previous_shards;
  int shard_count = 0;
  int read_ms = static_cast<int>(options.read_deadline.count());
  int write_ms = static_cast<int>(options.write_deadline.count());
  app.add_option("--shards", shards, "the shards' host:port, comma-separated (placement hashes these names)");
  app.add_option("--shard-template", shard_template,
                 "instead of --shards: a name with {i}, e.g. srd-shard-{i}.srd-shard:50051 (StatefulSet pods)");
  app.add_option("--shard-count", shard_count, "with --shard-template: shards 0 .. count-1");
  app.add_option("--previous-shards", previous_shards,
                 "while srd rebalance moves shapes from these shards (host:port, comma-separated) to --shards: "
                 "a read its owner answers NOT_FOUND is asked of its owner under this set");
  app.add_option("--listen", options.listen, "host:port to listen on (port 0: any free port)")->capture_default_str();
  app.add_option("--shard-deadline-ms", read_ms, "per-shard deadline of reads (Retrieve's scatter, Get, List, Match)")
      ->check(CLI::PositiveNumber)->capture_default_str();
  app.add_option("--write-deadline-ms", write_ms, "per-shard deadline of Ingest and Delete")
      ->check(CLI::PositiveNumber)->capture_default_str();
  app.add_option("--max-k", options.max_k,
                 "Retrieve k limit")
      ->capture_default_str();
  app.add_option("--stream-window", options.stream_window, "IngestStream items in flight per shard")->capture_default_str();
  // The listening side: the same flags and rules as srd-server's (server/auth.hpp).
  srd::server::add_listen_security_flags(app, options, "router");
  // The channels to the shards: the same as the srd CLI's --tls-ca, --tls-cert, --tls-key, --token-file.
  app.add_option("--shard-tls-ca", options.shard_tls_ca_file,
                 "PEM CA certificates to verify the shards' TLS certificates with (TLS to the shards on)")
      ->check(CLI::ExistingFile);
  app.add_option("--shard-tls-cert", options.shard_tls_cert_file,
                 "PEM client certificate the router shows the shards (their --tls-client-ca; with --shard-tls-ca)")
      ->check(CLI::ExistingFile);
  app.add_option("--shard-tls-key", options.shard_tls_key_file, "PEM private key of --shard-tls-cert")
      ->check(CLI::ExistingFile);
  app.add_option("--shard-token-file", options.shard_token_file,
                 "file whose first line is the bearer token sent to the shards (needs --shard-tls-ca)")
      ->check(CLI::ExistingFile);
  bool quiet = false;
  if (const std::optional<int> exit_code = srd::server::parse_flags(app, argc, argv, quiet)) return *exit_code;
  options.log_requests = !quiet;
  options.read_deadline = std::chrono::milliseconds(read_ms);
  options.write_deadline = std::chrono::milliseconds(write_ms);

  return srd::server::serve_until_signal("srd-router", [&] {
    if (shards.empty() == shard_template.empty())
      throw srd::invalid_argument("give the shards by --shards or by --shard-template with --shard-count");
    if (!shards.empty()) {
      std::stringstream in(shards);
      for (std::string name; std::getline(in, name, ',');) options.shards.push_back(name);
    } else {
      options.shards = srd::server::expand_shard_template(shard_template, shard_count);
    }
    std::stringstream before(previous_shards);
    for (std::string name; std::getline(before, name, ',');) options.previous_shards.push_back(name);
    return std::make_unique<srd::server::Router>(options);
  });
}
