#pragma once
// srd-server as an RAII object (docs/design.md §6-7): construct with options and it serves (the bound
// port is readable, so tests listen on 127.0.0.1:0); destroy it and it shuts down gracefully —
// no new calls, running ones get `shutdown_grace` to finish, queued feature computations drain.

#include <algorithm>
#include <chrono>
#include <memory>
#include <string>

#include "core/features.hpp"
#include "server/shape_index.hpp"
#include "server/shape_store.hpp"
#include "core/retrieval.hpp"

namespace srd::server {

// ServerOptions::heap_reserve_mb's default: sized from the store (heap_reserve_for).
inline constexpr int kHeapReserveAuto = -1;
// What a serving node's heap grows by beyond its block cache (the decoded features of the calls
// in flight, the allocator's thread caches): RSS after the calls less RSS at start less the cache,
// 49-71 MB at 10k and 100k stored shapes (docs/scale.md, "Heap reserve").
inline constexpr int kServingHeapMb = 64;

// The MB ServerOptions::heap_reserve_mb asks for on a store whose features family's SST files
// take `features_bytes`, with a block cache of `block_cache_bytes`: `requested` when it is not
// kHeapReserveAuto; for auto, when the family is at least as large as the cache (the cache will
// fill), the cache's MB (rounded up) + kServingHeapMb, else 0 (a smaller store's node never grows
// to that size).
int heap_reserve_for(int requested, int64_t features_bytes, int64_t block_cache_bytes);

struct ServerOptions {
  std::string db_path;                   // RocksDB directory (created when missing)
  std::string listen = "127.0.0.1:0";    // host:port; port 0 picks a free one
  // The viewer and its JSON API over HTTP (server/http_api.hpp) on host:port; empty: off.
  std::string http_listen;
  FeatureOptions features;               // the server's feature parameters (and dense data)
  int ingest_workers = 2;                // threads of the feature-computation arena
  // Back-pressure: feature computations running or queued at most; a unary Ingest beyond it is
  // answered RESOURCE_EXHAUSTED, an IngestStream reads no further item until a slot is free.
  int max_in_flight = 8;
  int stream_window = 4;                 // items of one IngestStream in flight at most
  int max_message_bytes = 64 << 20;      // received messages (gRPC answers RESOURCE_EXHAUSTED)
  int max_vertices = 300000;             // per mesh (RESOURCE_EXHAUSTED)
  int max_k = 100;                       // Retrieve k (INVALID_ARGUMENT beyond)
  int max_consensus_ids = 64;            // Match consensus_ids (INVALID_ARGUMENT beyond)
  int max_rerank = 256;                  // Retrieve candidates reranked by match cost
  // Retrieve's default weight w of the extreme assignment's geodesic distortion (how far it is
  // from an isometry) in the rerank score  SRD cost per cyclic tuple + w · distortion; not the
  // matcher's partial-search distortion weight (PartialAssignmentOptions, 0.2). Measured on the
  // generated set (4 poses and mirrors of a humanoid with a 1.3× left arm, chirality SAME):
  // same-handed poses rank above mirrors in 42 of 96 pairs at w = 0, 92 at 2, 96 at 4; on the
  // 20 SHREC'07 hands and their mirrors the SRD alone separates hands by chirality in 60% of
  // pairs, 55% at w = 2 (README.md, the service).
  double rerank_distortion_weight = 2.0;
  StoreOptions store;   // the block cache and write buffers (server/shape_store.hpp)
  // Shapes whose dense distances, recomputed from the stored mesh for a dense map, are kept
  // (server/dense_distances.hpp): about V × n × 4 bytes each, 4.4 MB at 11k vertices.
  int dense_cache_shapes = 4;
  // Retrieve calls (k = 10, by stored ids spread over the store) run at start before the service
  // listens, so that its first clients' calls run at a serving node's speed (a new process's heap
  // and block cache fault in fresh pages; docs/scale.md); their time is in the start-up. 0: none.
  int warmup_queries = 0;
  // MB of heap touched at start, in 1 MB blocks, and freed, with tcmalloc's gradual release turned
  // off: the allocator keeps those pages, and the first clients' calls reuse them instead of
  // faulting fresh ones (12 µs a page on this machine; docs/scale.md, "Heap reserve"). An ingest's
  // release (release_free_memory) still hands them back. 0: none (the default: the RSS after a
  // start is then what loading costs); kHeapReserveAuto: the block cache's size and the serving
  // heap's when the features family the cache reads is at least as large as the cache (a serving
  // node grows to that), none for a smaller store (heap_reserve_for).
  int heap_reserve_mb = 0;
  IndexOptions index;   // the prefilter's exact scan / HNSW threshold (server/shape_index.hpp)
  // Retrieve's query expansion and the weight of the match in its fused score (core/retrieval.hpp).
  RetrievalOptions retrieval;
  // Transport security (server/auth.hpp): PEM files; no certificate serves plaintext, which a
  // listen beyond loopback refuses unless `insecure`. A client CA requires and verifies client
  // certificates (mutual TLS); a token file makes every call but the health check carry
  // "authorization: Bearer TOKEN" (UNAUTHENTICATED otherwise).
  std::string tls_cert_file;
  std::string tls_key_file;
  std::string tls_client_ca_file;
  std::string auth_token_file;
  bool insecure = false;
  bool log_requests = true;              // one line per request on stderr
  std::chrono::milliseconds shutdown_grace{5000};
};

// The pool Retrieve asks the HNSW graph for (its query expansion and candidates come from it):
// max(4 · max_rerank, 1024) nearest.
inline int retrieve_graph_pool(const ServerOptions& options) { return std::max(4 * options.max_rerank, 1024); }

class Server {
 public:
  // Opens the store, loads its index, binds and starts serving. Throws srd::Error.
  explicit Server(ServerOptions options);
  ~Server();
  Server(const Server&) = delete;
  Server& operator=(const Server&) = delete;

  int port() const;             // the bound port
  std::string address() const;  // "host:port" with the bound port
  // The HTTP listener's "host:port" (server/http_api.hpp); empty when http_listen is.
  std::string http_address() const;

 private:
  struct Impl;
  std::unique_ptr<Impl> impl_;
};

}  // namespace srd::server
