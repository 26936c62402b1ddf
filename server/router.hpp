#pragma once
// srd-router: the srd.v1.Srd service in front of N srd-server shards (docs/deploy.md), so that
// every client works unchanged. An RAII object like srd::server::Server: construct it and it
// serves (the bound port is readable), destroy it and it drains.
//
// Placement: rendezvous (highest-random-weight) hashing of the shape id over the shard names as
// given (placement_hash). Ingest, IngestStream, Get, Delete, Export and Import go to the owner
// (reads fall back to the owner under previous_shards during a rebalance); List is merged in
// id order with paging, Stats summed; Retrieve runs one server's steps over every shard in three
// phases (the answer of one server holding every shape; docs/design.md §6.2); Match runs on one shard with the
// other side's features inline (ShapeRef.features).

#include <chrono>
#include <cstdint>
#include <memory>
#include <string>
#include <string_view>
#include <vector>

#include "server/placement.hpp"  // placement_hash, owner_of

namespace srd::server {

struct RouterOptions {
  std::vector<std::string> shards;      // the shards' host:port, in any order (names are hashed)
  // While `srd rebalance` moves shapes from these shards to `shards` (docs/deploy.md): a read by id
  // (Get, Export, Match's and a stored Retrieve query's features) that its owner answers NOT_FOUND
  // is asked of its owner under this set; Delete deletes on both. Empty: no move under way.
  std::vector<std::string> previous_shards;
  std::string listen = "127.0.0.1:0";   // host:port; port 0 picks a free one
  // Per shard call: reads (Get, List, Stats, Match, Retrieve's scatter) and writes (Ingest, whose
  // feature computation takes seconds). A client's own earlier deadline wins.
  std::chrono::milliseconds read_deadline{30000};
  std::chrono::milliseconds write_deadline{300000};
  std::chrono::milliseconds health_interval{1000};  // how often the shards' health is checked
  int max_k = 100;       // Retrieve k (INVALID_ARGUMENT beyond)
  int stream_window = 4;                 // IngestStream items in flight per shard
  int max_message_bytes = 64 << 20;      // received and sent messages
  bool log_requests = true;              // one line per request on stderr
  std::chrono::milliseconds shutdown_grace{5000};
  // The listening side, as srd-server's (server/auth.hpp): TLS from PEM files, mutual TLS with a
  // client CA, bearer tokens (every call but the health check), and no plaintext listen beyond
  // loopback unless `insecure`.
  std::string tls_cert_file;
  std::string tls_key_file;
  std::string tls_client_ca_file;
  std::string auth_token_file;
  bool insecure = false;
  // The channels to the shards, as the srd CLI's (client/channel.hpp): TLS verified against
  // shard_tls_ca_file, a client certificate for mutual TLS, and the bearer token of
  // shard_token_file (first non-comment line; never SRD_TOKEN) on every call. One set for all
  // shards. The client's own token ends at the router: it is checked there and not forwarded.
  std::string shard_tls_ca_file;
  std::string shard_tls_cert_file;
  std::string shard_tls_key_file;
  std::string shard_token_file;
  // A shard the router believes SERVING (its last health check) whose channel is not connected
  // (a reconnect after a restart, at most 1 s of backoff) is waited for this long before a call
  // is sent to it, so the first calls after a restart do not fail; a shard seen down fails fast.
  std::chrono::milliseconds reconnect_wait{2000};
};

// "srd-shard-{i}.srd-shard:50051" with count 3 → srd-shard-0.srd-shard:50051, ... (the
// StatefulSet's pod DNS names). kInvalidArgument without exactly one "{i}" or with count < 1.
std::vector<std::string> expand_shard_template(const std::string& pattern, int count);

class Router {
 public:
  // Connects to the shards (lazily: a shard may start later) and starts serving. Throws srd::Error.
  explicit Router(RouterOptions options);
  ~Router();
  Router(const Router&) = delete;
  Router& operator=(const Router&) = delete;

  int port() const;
  std::string address() const;  // "host:port" with the bound port

 private:
  struct Impl;
  std::unique_ptr<Impl> impl_;
};

}  // namespace srd::server
