// srd-server --db DIR --listen ADDR [--tls-cert F --tls-key F [--tls-client-ca F] [--auth-token-file F]]
// [--insecure] [--http ADDR]: serves until SIGTERM or SIGINT, then drains and exits 0. A plaintext listen
// beyond loopback is refused (exit 1, one line) unless --insecure (server/auth.hpp).
// The bound address is printed on stdout ("listening HOST:PORT") once it serves, so callers can
// pass port 0 and read the port; with --http the viewer's address follows ("http HOST:PORT").

#include <csignal>
#include <cstdio>
#include <exception>
#include <memory>
#include <optional>

#include <CLI/CLI.hpp>
#include <pthread.h>

#include "core/enum_names.hpp"
#include "core/error.hpp"
#include "server/serve.hpp"
#include "server/server.hpp"

int main(int argc, char** argv) {
  CLI::App app{"srd-server: shape store, matching and retrieval over gRPC (health and reflection on)"};
  srd::server::ServerOptions options;
  options.listen = "127.0.0.1:50051";
  app.add_option("--db", options.db_path, "RocksDB directory (created when missing)")->required();
  app.add_option("--listen", options.listen, "host:port to listen on (port 0: any free port)")->capture_default_str();
  app.add_option("--http", options.http_listen,
                 "host:port of the viewer and its JSON API over HTTP (port 0: any free port; off unless given; "
                 "HTTPS with --tls-cert, tokens as for gRPC; docs/viewer.md)");
  app.add_option("--workers", options.ingest_workers, "feature-computation threads")->capture_default_str();
  app.add_option("--max-in-flight", options.max_in_flight, "feature computations running or queued")->capture_default_str();
  app.add_option("--max-vertices", options.max_vertices, "vertices per mesh")->capture_default_str();
  app.add_option("--max-k", options.max_k, "Retrieve k limit")->capture_default_str();
  app.add_option("--max-consensus-ids", options.max_consensus_ids, "Match consensus_ids limit")->capture_default_str();
  app.add_option("--rerank-distortion-weight,--distortion-weight", options.rerank_distortion_weight,
                 "Retrieve's default weight of the extreme assignment's distortion beside the SRD cost in the rerank score")
      ->check(CLI::NonNegativeNumber)->capture_default_str();
  app.add_option("--retrieval-query-expansion", options.retrieval.query_expansion,
                 "Retrieve: the query's nearest stored shapes that vote on every distance (0: none)")
      ->check(CLI::Range(0, 64))->capture_default_str();
  std::string collection_rerank = "k-reciprocal";
  int collection_pool = srd::kChosenCollectionRerank.pool;
  app.add_option("--retrieval-collection-rerank", collection_rerank,
                 "Retrieve: re-rank the nearest by their k-reciprocal neighbours among them (docs/design.md §6.10; "
                 "replaces the query expansion), or none (the query expansion)")
      ->check(CLI::IsMember({"none", "k-reciprocal"}))
      ->capture_default_str();
  app.add_option("--retrieval-collection-pool", collection_pool,
                 "Retrieve: how many of the nearest by retrieval distance the collection re-rank re-ranks")
      ->check(CLI::Range(2, 4096))
      ->capture_default_str();
  app.add_option("--retrieval-rerank-weight", options.retrieval.rerank_weight,
                 "Retrieve: the weight of the match's rerank score beside the retrieval distance (0: no matches)")
      ->check(CLI::NonNegativeNumber)->capture_default_str();
  app.add_option("--dense-basis", options.features.dense_basis,
                 "eigenvectors kept per shape for the ZoomOut refinement of dense maps (0: none)")->capture_default_str();
  app.add_option_function<std::string>(
         "--binning", [&options](const std::string& name) { options.features.srd.soft_bins = srd::parse_binning(name); },
         "SRD histogram binning: soft (bilinear, circular across +-pi) or hard")
      ->check(CLI::IsMember(srd::enum_names(srd::kBinningNames)))
      ->default_str(srd::binning_name(options.features.srd.soft_bins));
  app.add_option("--gradient-weight", options.features.srd.gradient_weight,
                 "SRD: exponent of the faces' gradient-confidence weight (0: area only)")->capture_default_str();
  app.add_option("--hks-time", options.features.hks_time_factor, "HKS time of the sparse and extreme points, in units of 1/lambda_1")
      ->check(CLI::PositiveNumber)->capture_default_str();
  app.add_option("--sparse-points", options.features.sampling.target_sparse_points, "about this many sparse points")
      ->capture_default_str();
  int64_t block_cache_mb = options.store.block_cache_bytes >> 20;
  app.add_option("--block-cache-mb", block_cache_mb,
                 "RocksDB block cache (MB) through which Match and Retrieve read the stored features")
      ->check(CLI::NonNegativeNumber)->capture_default_str();
  app.add_option("--dense-cache", options.dense_cache_shapes,
                 "shapes whose dense distances, recomputed from the stored mesh for dense maps, are kept (0: none)")
      ->check(CLI::NonNegativeNumber)->capture_default_str();
  app.add_option("--ann-threshold", options.index.ann_threshold,
                 "compatible shapes from which Retrieve's prefilter asks the HNSW graph instead of scanning")
      ->check(CLI::NonNegativeNumber)->capture_default_str();
  app.add_option("--ann-ef", options.index.ann.ef_search, "HNSW search list size (recall against time)")
      ->check(CLI::PositiveNumber)->capture_default_str();
  app.add_option("--warmup-queries", options.warmup_queries,
                 "Retrieve calls run at start, before listening, so the first clients' calls run warm (0: none)")
      ->check(CLI::NonNegativeNumber)->capture_default_str();
  std::string heap_reserve = "0";
  app.add_option("--heap-reserve-mb", heap_reserve,
                 "MB of heap touched at start and kept by the allocator, so the first clients' calls fault no fresh "
                 "pages (0: none; auto: the block cache's size + 64 MB when the stored features fill the cache, else none)")
      ->check(CLI::IsMember({"auto"}) | CLI::Range(0, 65536))
      ->capture_default_str();
  srd::server::add_listen_security_flags(app, options, "server");
  bool quiet = false;
  if (const std::optional<int> exit_code = srd::server::parse_flags(app, argc, argv, quiet)) return *exit_code;
  options.log_requests = !quiet;
  options.store.block_cache_bytes = block_cache_mb << 20;
  options.heap_reserve_mb = heap_reserve == "auto" ? srd::server::kHeapReserveAuto : std::stoi(heap_reserve);
  if (collection_rerank == "none") options.retrieval.collection = {};
  options.retrieval.collection.pool = collection_pool;

  return srd::server::serve_until_signal("srd-server",
                                         [&] { return std::make_unique<srd::server::Server>(options); });
}
