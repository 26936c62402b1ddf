// scale_bench --shapes N [--json]: one srd-server node at N stored shapes (docs/scale.md).
//
// 1. Base features: the generated humanoid in 4 poses (left arm 1.3×) and their mirrors, a
//    sphere and a torus, and the first --shrec SHREC'07 meshes by model number (when the data is
//    there), computed without dense data.
// 2. N records, record i a copy of base i mod B with documented perturbations (seeded by i):
//    every sparse point's HKS scaled by one factor 1 + 0.05·g (g standard normal; the order of
//    the points is kept), and every tuple-SRD histogram's cell c scaled by 1 + 0.2·g_c (36 factors
//    per record, clamped at 0.05), so each record has its own prefilter descriptor and its own
//    rerank costs. No dense data (Retrieve never reads it). Written through ShapeStore::put_batch
//    (the real store API; 64 shapes per synced batch), with their index records.
// 3. In process, as srd-server's first start: the store's index records loaded into a ShapeIndex,
//    the HNSW graph built (at or above the threshold) and saved with the store (graph_build_s,
//    graph_save_s), then loaded again from its saved file as the next start does (graph_load_s).
//    The prefilter's recall:
//    for --recall-queries stored shapes the HNSW graph's 40 candidates (Retrieve k = 10's count)
//    against the exact scan's.
// 4. srd-server started on the store: start-up time (spawn to "listening"), RSS; Retrieve k = 10
//    of --queries stored ids from one client (p50, p99) right after the start (first_*), then
//    again after --warmup more calls (retrieve_*: a node in service); then 8 clients for
//    --seconds (qps).
// The last line with --json: one object with shapes, startup_s, rss_mb, retrieve_p50_ms,
// retrieve_p99_ms, qps_8_clients (and the other figures measured).
//
// Each stage is a function that returns its figures: write_store (1, 2), measure_in_process (3),
// measure_server (4), then print_result; main parses the options and calls them in turn.

#include <poll.h>
#include <time.h>
#include <signal.h>
#include <sys/wait.h>
#include <unistd.h>

#include <algorithm>
#include <atomic>
#include <chrono>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <random>
#include <set>
#include <sstream>
#include <string>
#include <thread>
#include <vector>

#include <CLI/CLI.hpp>
#include <grpcpp/grpcpp.h>
#include <tbb/parallel_for.h>

#include "core/features.hpp"
#include "core/mesh_check.hpp"
#include "core/mesh_io.hpp"
#include "core/retrieval.hpp"
#include "core/shapes.hpp"
#include "server/convert.hpp"
#include "server/shape_index.hpp"
#include "server/server.hpp"
#include "server/shape_store.hpp"
#include "srd/v1/srd.grpc.pb.h"
#include "tests/server_processes.hpp"

namespace fs = std::filesystem;
using namespace srd;
using Clock = std::chrono::steady_clock;

namespace {

double seconds_since(Clock::time_point t) { return std::chrono::duration<double>(Clock::now() - t).count(); }

// This thread's CPU time (ms): the stage costs below stay meaningful on a loaded machine.
double thread_cpu_ms() {
  timespec ts{};
  clock_gettime(CLOCK_THREAD_CPUTIME_ID, &ts);
  return ts.tv_sec * 1e3 + ts.tv_nsec / 1e6;
}

// The CPU seconds a process has used (user + system, /proc/PID/stat fields 14 and 15).
double process_cpu_s(pid_t pid) {
  std::ifstream stat("/proc/" + std::to_string(pid) + "/stat");
  std::string all((std::istreambuf_iterator<char>(stat)), std::istreambuf_iterator<char>());
  std::istringstream rest(all.substr(all.rfind(')') + 2));
  std::string field;
  double utime = 0, stime = 0;
  for (int i = 3; i <= 15 && rest >> field; ++i) {
    if (i == 14) utime = std::stod(field);
    if (i == 15) stime = std::stod(field);
  }
  return (utime + stime) / static_cast<double>(sysconf(_SC_CLK_TCK));
}

double percentile(std::vector<double> v, double p) {
  if (v.empty()) return 0;
  std::sort(v.begin(), v.end());
  return v[std::min(v.size() - 1, static_cast<size_t>(p * (v.size() - 1) + 0.5))];
}

struct Base {
  std::string name;
  ShapeFeatures features;
};

std::vector<Base> base_features(int shrec) {
  std::vector<std::pair<std::string, Mesh>> meshes;
  for (int p = 0; p < 4; ++p) {
    HumanoidOptions o;
    o.subdivisions = 2;
    o.left_arm_scale = 1.3;
    o.pose.left_shoulder = 0.3 * p, o.pose.right_elbow = 0.4 * p, o.pose.left_knee = 0.2 * p;
    const Humanoid h = humanoid(o);
    meshes.emplace_back("humanoid-" + std::to_string(p), h.mesh);
    meshes.emplace_back("humanoid-" + std::to_string(p) + "-mirror", mirrored(h).mesh);
  }
  meshes.emplace_back("sphere", icosphere(3));
  meshes.emplace_back("torus", torus(40, 14, 1.0, 0.3));
  const fs::path dir = fs::path(SRD_DATA_DIR) / "shrec07" / "meshes";
  for (int model = 1; model <= 400 && shrec > 0; ++model) {
    const fs::path f = dir / (std::to_string(model) + ".off");
    if (!fs::exists(f)) continue;
    meshes.emplace_back("shrec-" + std::to_string(model), read_mesh(f.string()));
    --shrec;
  }
  std::vector<Base> out(meshes.size());
  FeatureOptions options;
  options.dense_data = false;
  tbb::parallel_for(size_t{0}, meshes.size(), [&](size_t i) {
    out[i] = {meshes[i].first, compute_features(prepare_mesh(meshes[i].second), options)};
  });
  return out;
}

// Record i: base i mod B, perturbed as the header says.
server::ShapeStore::Shape perturbed(const std::vector<Base>& bases, int64_t i) {
  const Base& base = bases[static_cast<size_t>(i % static_cast<int64_t>(bases.size()))];
  std::mt19937_64 rng(static_cast<uint64_t>(i) * 0x9E3779B97F4A7C15ull + 17);
  std::normal_distribution<double> g(0, 1);
  ShapeFeatures f = base.features;
  const double hks = std::max(0.5, 1 + 0.05 * g(rng));
  f.sparse_hks *= hks;
  if (f.tuple_srds.bins() > 0) {
    const int cells = f.tuple_srds.bins() * f.tuple_srds.bins();
    std::vector<float> factor(static_cast<size_t>(cells));
    for (float& x : factor) x = static_cast<float>(std::max(0.05, 1 + 0.2 * g(rng)));
    std::vector<float> h = f.tuple_srds.histograms();
    for (size_t j = 0; j < h.size(); ++j) h[j] *= factor[j % static_cast<size_t>(cells)];
    f.tuple_srds = TupleDescriptors(f.tuple_srds.num_points(), f.tuple_srds.bins(), std::move(h));
  }
  server::ShapeStore::Shape s;
  char id[32];
  std::snprintf(id, sizeof id, "s%08lld", static_cast<long long>(i));
  v1::ShapeSummary& summary = *s.record.mutable_summary();
  summary.set_id(id);
  summary.set_source_name(base.name);
  summary.set_num_input_vertices(f.num_input_vertices);
  summary.set_num_vertices(f.num_vertices);
  summary.set_num_faces(f.num_faces);
  summary.set_num_sparse(static_cast<int>(f.sparse.size()));
  summary.set_num_extreme(f.num_extreme());
  summary.set_parameters_match(true);
  *s.record.mutable_features() = server::to_proto(f);
  s.index = server::index_record(summary, f);
  return s;
}

test::ServerProcess start_server(const std::string& db, const std::vector<std::string>& extra, int timeout_s) {
  std::vector<std::string> args = {"--db", db, "--listen", "127.0.0.1:0", "--quiet"};
  args.insert(args.end(), extra.begin(), extra.end());
  return test::start_process("srd-server", args, timeout_s);
}

int64_t directory_bytes(const fs::path& dir) {
  int64_t total = 0;
  for (const auto& e : fs::recursive_directory_iterator(dir))
    if (e.is_regular_file()) total += static_cast<int64_t>(e.file_size());
  return total;
}
// The command line (main's options; --server-flag gets --ann-threshold appended after parsing).
struct Options {
  int64_t shapes = 10000;
  bool json = false, keep = false, reuse = false;
  std::string db;
  int shrec = 40, queries = 300, recall_queries = 200, seconds = 10, clients = 8;
  std::vector<std::string> server_flags;
  std::string trace;  // one line a sequential Retrieve: first/warm, id, ms, reranked
  int warmup = 1000;  // calls between the first and the warm measured ones
  int64_t ann_threshold = server::IndexOptions{}.ann_threshold;
};

// Stage 2: the store at `db` (removed first) with `shapes` perturbed records, in synced batches.
struct Ingest {
  double write_s = 0;  // records computed and written, after the bases
  int bases = 0;
};

Ingest write_store(const std::string& db, const FeatureParameters& parameters, int64_t shapes, int shrec) {
  fs::remove_all(db);
  Ingest out;
  auto t = Clock::now();
  const std::vector<Base> bases = base_features(shrec);
  out.bases = static_cast<int>(bases.size());
  std::fprintf(stderr, "%d bases in %.1f s\n", out.bases, seconds_since(t));
  t = Clock::now();
  server::ShapeStore store(db, parameters);
  constexpr int kBatch = 64;
  std::vector<server::ShapeStore::Shape> batch(kBatch);
  for (int64_t i = 0; i < shapes; i += kBatch) {
    const int n = static_cast<int>(std::min<int64_t>(kBatch, shapes - i));
    batch.resize(static_cast<size_t>(n));
    tbb::parallel_for(0, n, [&](int j) { batch[static_cast<size_t>(j)] = perturbed(bases, i + j); });
    store.put_batch(batch);
    if ((i / kBatch) % 200 == 0) std::fprintf(stderr, "\r%lld shapes written", static_cast<long long>(i + n));
  }
  out.write_s = seconds_since(t);
  std::fprintf(stderr, "\r%lld shapes written in %.1f s\n", static_cast<long long>(shapes), out.write_s);
  return out;
}

// Stage 3, in process: everything measured on the store without srd-server.
struct Recall {  // prefilter_recall's
  double asked_40 = -1, served = -1;  // -1: no graph
};
struct InProcess {
  int64_t shapes = 0;  // the index records read from the store
  double records_read_s = 0, index_load_s = 0;
  double graph_build_s = -1, graph_save_s = -1, graph_load_s = -1;  // -1: not built / not loaded
  Recall recall;
  std::vector<double> stage_ms = std::vector<double>(4, 0.0);  // CPU medians: prefilter, read, decode, rerank
  std::vector<double> record_kb = std::vector<double>(6, 0.0);  // total, sparse distances, embedding, tuple SRDs,
                                                                // gradients, input ids
};

// The index loaded as srd-server's first start loads it (the graph built when none is saved, and
// saved), then, with a graph, loaded again from its saved file as the next start does.
void load_index(server::ShapeStore& store, const FeatureParameters& parameters,
                const server::IndexOptions& index_options, server::ShapeIndex& index,
                std::vector<server::EntryPtr>& entries, InProcess& out) {
  auto t = Clock::now();
  store.for_each_index([&](const v1::IndexRecord& r) { entries.push_back(index.make_entry(r)); });
  out.shapes = static_cast<int64_t>(entries.size());
  out.records_read_s = seconds_since(t);
  const auto built = index.load(entries, store);
  out.index_load_s = seconds_since(t);
  if (built.graph == server::ShapeIndex::LoadReport::Graph::kBuilt) out.graph_build_s = built.graph_s, out.graph_save_s = built.save_s;
  std::fprintf(stderr, "index of %lld: records read in %.2f s, loaded in %.2f s (%s), graph %.1f MB%s\n",
               static_cast<long long>(out.shapes), out.records_read_s, out.index_load_s,
               index.ann_active() ? "HNSW" : "exact", index.ann_memory_bytes() / 1048576.0,
               built.graph == server::ShapeIndex::LoadReport::Graph::kBuilt
                   ? (", built in " + std::to_string(built.graph_s) + " s, saved in " + std::to_string(built.save_s) + " s").c_str()
                   : built.graph == server::ShapeIndex::LoadReport::Graph::kLoaded ? ", loaded from its saved file" : "");
  if (!index.ann_active()) return;
  server::ShapeIndex again(parameters, index_options);  // digest, read, reconcile
  std::vector<server::EntryPtr> copies = entries;
  const auto loaded = again.load(std::move(copies), store);
  out.graph_load_s = loaded.graph == server::ShapeIndex::LoadReport::Graph::kLoaded ? loaded.graph_s : -1;
  std::fprintf(stderr, "the saved graph loaded in %.2f s (%lld reconciled)\n", out.graph_load_s,
               static_cast<long long>(loaded.reconciled));
}

// The prefilter's recall: for `queries` stored shapes (seed 7), against the exact scan's 40 nearest
// (Retrieve k = 10's count), the graph's 40 when asked for 40 (hnswlib's ef_search 256: the
// strictest reading), and the first 40 of the pool srd-server's Retrieve asks it for
// (server::retrieve_graph_pool, 1024: the candidate list Retrieve serves from).
Recall prefilter_recall(const server::ShapeIndex& index, const std::vector<server::EntryPtr>& entries, int queries) {
  std::mt19937 rng(7);
  const int pool = server::retrieve_graph_pool(server::ServerOptions{});
  int found_40 = 0, found_served = 0, wanted = 0;
  auto ids = [](const server::ShapeIndex::Prefiltered& p, size_t n) {
    std::set<std::string> out;
    for (size_t i = 0; i < std::min(n, p.candidates.size()); ++i) out.insert(p.candidates[i].first->summary.id());
    return out;
  };
  for (int q = 0; q < queries; ++q) {
    const server::EntryPtr& e = entries[rng() % entries.size()];
    const auto exact = index.prefilter(e->descriptor, e->summary.id(), 40, true);
    const std::set<std::string> got_40 = ids(index.prefilter(e->descriptor, e->summary.id(), 40), 40);
    const std::set<std::string> got_served = ids(index.prefilter(e->descriptor, e->summary.id(), pool), 40);
    for (const auto& [entry, d] : exact.candidates) {
      found_40 += static_cast<int>(got_40.count(entry->summary.id()));
      found_served += static_cast<int>(got_served.count(entry->summary.id()));
    }
    wanted += static_cast<int>(exact.candidates.size());
  }
  const Recall r{static_cast<double>(found_40) / wanted, static_cast<double>(found_served) / wanted};
  std::fprintf(stderr, "recall against the exact scan's 40: the graph asked for 40 %.4f, the first 40 of Retrieve's "
                       "pool of %d %.4f\n", r.asked_40, pool, r.served);
  return r;
}

// Where one Retrieve's time goes, in process, single-threaded, in CPU time, over 20 stored shapes
// (seed 3): the medians of the prefilter, reading and decoding the 40 candidates' features, and the
// rerank's 40 matches.
std::vector<double> retrieve_stage_ms(const server::ShapeIndex& index, server::ShapeStore& store,
                                      const std::vector<server::EntryPtr>& entries) {
  std::mt19937 rng(3);
  std::vector<double> prefilter_ms, read_ms, decode_ms, rerank_ms;
  for (int q = 0; q < 20; ++q) {
    const server::EntryPtr& e = entries[rng() % entries.size()];
    const ShapeFeatures query = server::from_proto(store.get(e->summary.id())->features());
    double s0 = thread_cpu_ms();
    // The service's pool (shape_service_retrieve.cpp: max(4 · max_rerank, 1024) through the
    // graph, every compatible shape by the exact scan), then the 40 read and matched here.
    index.prefilter(e->descriptor, e->summary.id(), index.ann_active() ? 1024 : 0);
    prefilter_ms.push_back(thread_cpu_ms() - s0);
    const auto pre = index.prefilter(e->descriptor, e->summary.id(), 40);
    s0 = thread_cpu_ms();
    std::vector<v1::ShapeRecord> records;
    for (const auto& [entry, d] : pre.candidates) records.push_back(*store.get(entry->summary.id()));
    read_ms.push_back(thread_cpu_ms() - s0);
    s0 = thread_cpu_ms();
    std::vector<ShapeFeatures> decoded;
    for (const auto& r : records) decoded.push_back(server::from_proto(r.features()));
    decode_ms.push_back(thread_cpu_ms() - s0);
    std::vector<const ShapeFeatures*> pointers;
    for (const auto& f : decoded) pointers.push_back(&f);
    // The matches one at a time on this thread (rerank() of one candidate runs inline): one
    // kAny match each, as the service's rerank runs.
    s0 = thread_cpu_ms();
    for (const ShapeFeatures* f : pointers) rerank(query, {f}, 2.0);
    rerank_ms.push_back(thread_cpu_ms() - s0);
  }
  return {percentile(prefilter_ms, 0.5), percentile(read_ms, 0.5), percentile(decode_ms, 0.5),
          percentile(rerank_ms, 0.5)};
}

// What a stored features record's bytes are (KB, serialized, before compression), the mean over
// the first 30 records (one per base): the doubles (sparse distances, embedding) against the rest.
std::vector<double> record_kb(server::ShapeStore& store, const std::vector<server::EntryPtr>& entries) {
  std::vector<double> kb(6, 0.0);
  int measured = 0;
  for (int i = 0; i < std::min<int64_t>(30, static_cast<int64_t>(entries.size())); ++i) {
    const v1::ShapeRecord r = *store.get(entries[static_cast<size_t>(i)]->summary.id());
    v1::ShapeFeatures f = r.features();
    const double total = static_cast<double>(f.ByteSizeLong());
    auto without = [&](auto clear) {
      v1::ShapeFeatures g = f;
      clear(g);
      return total - static_cast<double>(g.ByteSizeLong());
    };
    kb[0] += total;
    kb[1] += without([](v1::ShapeFeatures& g) {  // schema 5 writes the strict upper triangle in floats (field 27)
      g.clear_sparse_distances(), g.clear_sparse_distances_upper(), g.clear_sparse_distances_upper_float();
    });
    kb[2] += without([](v1::ShapeFeatures& g) { g.clear_embedding(); });
    kb[3] += without([](v1::ShapeFeatures& g) { g.clear_tuple_srd_histograms(); });
    kb[4] += without([](v1::ShapeFeatures& g) { g.clear_sparse_gradients(), g.clear_sparse_normals(); });
    kb[5] += without([](v1::ShapeFeatures& g) { g.clear_input_vertex(), g.clear_input_vertex_delta(); });
    ++measured;
  }
  for (double& b : kb) b /= std::max(measured, 1) * 1024.0;
  std::fprintf(stderr, "a features record, KB before compression: %.1f; sparse distances %.1f, embedding "
                       "(doubles) %.1f, tuple SRDs %.1f, point gradients %.1f, input vertex ids %.1f\n",
               kb[0], kb[1], kb[2], kb[3], kb[4], kb[5]);
  return kb;
}

InProcess measure_in_process(const std::string& db, const FeatureParameters& parameters,
                             const server::IndexOptions& index_options, int recall_queries) {
  InProcess out;
  server::ShapeStore store(db, parameters);
  server::ShapeIndex index(parameters, index_options);
  std::vector<server::EntryPtr> entries;
  load_index(store, parameters, index_options, index, entries, out);
  if (index.ann_active()) out.recall = prefilter_recall(index, entries, recall_queries);
  out.stage_ms = retrieve_stage_ms(index, store, entries);
  out.record_kb = record_kb(store, entries);
  std::fprintf(stderr, "one Retrieve, medians (CPU ms, one thread): prefilter %.2f, read 40 records %.2f, decode %.2f, "
                       "rerank 40 matches %.2f\n", out.stage_ms[0], out.stage_ms[1], out.stage_ms[2], out.stage_ms[3]);
  return out;
}

// Stage 4: srd-server on the store.
struct Sequential {  // Retrieve k = 10 from one client
  double p50_ms = 0, p99_ms = 0, server_cpu_ms = 0;  // latency; the server's CPU time a call
  double reranked_mean = 0, reranked_p99 = 0;
};

// The headline is `warm`, a node in service: a new srd-server's calls are slower while its heap
// and block cache grow to their working size (docs/scale.md: about 500 calls, each new page a
// fault). `first` are the calls right after the start.
struct SequentialRuns {
  Sequential first, warm;
};

struct Served {
  double startup_s = 0, rss_start_mb = 0, rss_end_mb = 0;
  SequentialRuns sequential;
  double qps = 0;  // concurrent clients
};

// Retrieve k = 10 of stored shape i; its count of reranked candidates.
int retrieve(v1::Srd::Stub& stub, int64_t i) {
  char id[32];
  std::snprintf(id, sizeof id, "s%08lld", static_cast<long long>(i));
  v1::RetrieveRequest r;
  r.mutable_query()->set_id(id);
  r.set_k(10);
  v1::RetrieveResponse response;
  grpc::ClientContext ctx;
  ctx.set_deadline(std::chrono::system_clock::now() + std::chrono::seconds(60));
  const grpc::Status st = stub.Retrieve(&ctx, r, &response);
  if (!st.ok()) throw std::runtime_error("Retrieve " + std::string(id) + ": " + st.error_message());
  return response.reranked();
}

// From one client: `queries` Retrieve calls of random stored ids drawn from `rng`, their latency
// and the server's CPU time a call; the trace gets a line a call (`label`, stored id, ms, reranked).
Sequential measured_retrieves(v1::Srd::Stub& stub, const test::ServerProcess& server, std::mt19937_64& rng,
                              int64_t shapes, int queries, const char* label, std::ofstream* trace) {
  Sequential out;
  std::vector<double> ms, reranked;
  const double cpu0 = process_cpu_s(server.pid);
  for (int q = 0; q < queries; ++q) {
    const int64_t id = static_cast<int64_t>(rng() % shapes);
    const auto s = Clock::now();
    reranked.push_back(retrieve(stub, id));
    ms.push_back(seconds_since(s) * 1000);
    if (trace != nullptr) *trace << label << ' ' << id << ' ' << ms.back() << ' ' << reranked.back() << '\n';
  }
  out.server_cpu_ms = (process_cpu_s(server.pid) - cpu0) * 1000 / std::max(queries, 1);
  out.p50_ms = percentile(ms, 0.5), out.p99_ms = percentile(ms, 0.99);
  for (double x : reranked) out.reranked_mean += x / std::max<size_t>(reranked.size(), 1);
  out.reranked_p99 = percentile(reranked, 0.99);
  std::fprintf(stderr, "Retrieve k=10, one client, %s: p50 %.2f ms, p99 %.2f ms; server CPU %.1f ms a call; %.1f reranked a "
               "call (median %.0f, p99 %.0f)\n", label, out.p50_ms, out.p99_ms, out.server_cpu_ms, out.reranked_mean,
               percentile(reranked, 0.5), out.reranked_p99);
  return out;
}

// The sequential calls twice, from one client (ids seeded 11, after 5 unmeasured calls): right
// after the start (`first`), then after `warmup` more calls (`warm`).
SequentialRuns sequential_retrieves(const test::ServerProcess& server, int64_t shapes, int queries, int warmup,
                                    const std::string& trace) {
  auto stub = v1::Srd::NewStub(grpc::CreateChannel(server.address, grpc::InsecureChannelCredentials()));
  std::mt19937_64 rng(11);
  for (int i = 0; i < 5; ++i) retrieve(*stub, static_cast<int64_t>(rng() % shapes));
  std::ofstream trace_file;
  if (!trace.empty()) trace_file.open(trace);
  std::ofstream* t = trace.empty() ? nullptr : &trace_file;
  SequentialRuns out;
  out.first = measured_retrieves(*stub, server, rng, shapes, queries, "first", t);
  for (int i = 0; i < warmup; ++i) retrieve(*stub, static_cast<int64_t>(rng() % shapes));
  out.warm = measured_retrieves(*stub, server, rng, shapes, queries, "warm", t);
  return out;
}

// `clients` clients, each on its own channel (seed 100 + c), calling Retrieve for `seconds`: calls a second.
double concurrent_qps(const std::string& address, int64_t shapes, int clients, int seconds) {
  std::atomic<int64_t> done{0};
  std::atomic<bool> stop{false};
  std::vector<std::thread> threads;
  const auto c0 = Clock::now();
  for (int c = 0; c < clients; ++c)
    threads.emplace_back([&, c] {
      auto own = v1::Srd::NewStub(grpc::CreateChannel(address, grpc::InsecureChannelCredentials()));
      std::mt19937_64 r(100 + c);
      while (!stop) {
        retrieve(*own, static_cast<int64_t>(r() % shapes));
        ++done;
      }
    });
  std::this_thread::sleep_for(std::chrono::seconds(seconds));
  stop = true;
  for (auto& th : threads) th.join();
  return done / seconds_since(c0);
}

Served measure_server(const Options& o, int64_t shapes) {
  Served out;
  auto t = Clock::now();
  test::ServerProcess server = start_server(o.db, o.server_flags, 600);
  out.startup_s = seconds_since(t);
  out.rss_start_mb = test::rss_mb(server.pid);
  std::fprintf(stderr, "srd-server up in %.2f s, RSS %.0f MB\n", out.startup_s, out.rss_start_mb);
  out.sequential = sequential_retrieves(server, shapes, o.queries, o.warmup, o.trace);
  out.qps = concurrent_qps(server.address, shapes, o.clients, o.seconds);
  out.rss_end_mb = test::rss_mb(server.pid);
  std::fprintf(stderr, "%d clients: %.1f Retrieve/s; RSS after %.0f MB\n", o.clients, out.qps, out.rss_end_mb);
  kill(server.pid, SIGTERM);
  waitpid(server.pid, nullptr, 0);
  return out;
}

// The last line: the summary, or with --json one object of every figure.
void print_result(const Options& o, const Ingest& ingest, const InProcess& in, int64_t disk, const Served& s) {
  double load = 0;
  if (std::ifstream l("/proc/loadavg"); l) l >> load;
  const Sequential& q = s.sequential.warm;
  const Sequential& first = s.sequential.first;
  if (!o.json) {
    std::printf("%lld shapes: start-up %.2f s, RSS %.0f MB, Retrieve k=10 p50 %.2f ms p99 %.2f ms (right after the start "
                "%.2f / %.2f ms), %.1f qps with %d clients\n",
                static_cast<long long>(in.shapes), s.startup_s, s.rss_start_mb, q.p50_ms, q.p99_ms, first.p50_ms, first.p99_ms,
                s.qps, o.clients);
    return;
  }
  std::printf(
      "{\"shapes\": %lld, \"startup_s\": %.3f, \"rss_mb\": %.1f, \"retrieve_p50_ms\": %.3f, \"retrieve_p99_ms\": %.3f, "
      "\"first_p50_ms\": %.3f, \"first_p99_ms\": %.3f, \"warmup_calls\": %d, "
      "\"qps_8_clients\": %.2f, \"clients\": %d, \"rss_after_queries_mb\": %.1f, \"recall_40\": %.4f, \"recall_40_served\": %.4f, "
      "\"index_load_s\": %.3f, \"disk_mb\": %.1f, \"disk_kb_per_shape\": %.1f, \"write_s\": %.1f, \"bases\": %d, "
      "\"prefilter_ms\": %.3f, \"read_ms\": %.2f, \"decode_ms\": %.2f, \"rerank_ms\": %.2f, \"load_average\": %.2f, \"server_cpu_ms_per_retrieve\": %.2f, "
      "\"records_read_s\": %.3f, \"graph_build_s\": %.3f, \"graph_save_s\": %.3f, \"graph_load_s\": %.3f, "
      "\"reranked_mean\": %.1f, \"reranked_p99\": %.0f, \"record_kb\": %.1f, \"record_kb_sparse_distances\": %.1f, "
      "\"record_kb_embedding\": %.1f}\n",
      static_cast<long long>(in.shapes), s.startup_s, s.rss_start_mb, q.p50_ms, q.p99_ms, first.p50_ms, first.p99_ms, o.warmup,
      s.qps, o.clients, s.rss_end_mb, in.recall.asked_40, in.recall.served, in.index_load_s, disk / 1048576.0, disk / 1024.0 / static_cast<double>(in.shapes), ingest.write_s,
      ingest.bases, in.stage_ms[0], in.stage_ms[1], in.stage_ms[2], in.stage_ms[3], load, q.server_cpu_ms,
      in.records_read_s, in.graph_build_s, in.graph_save_s, in.graph_load_s, q.reranked_mean, q.reranked_p99,
      in.record_kb[0], in.record_kb[1], in.record_kb[2]);
}

}  // namespace

int main(int argc, char** argv) {
  CLI::App app{"scale_bench: srd-server at N stored shapes (docs/scale.md)"};
  Options o;
  app.add_option("--shapes", o.shapes, "stored shapes")->check(CLI::PositiveNumber);
  app.add_flag("--json", o.json, "last line: one JSON object");
  app.add_option("--db", o.db, "store directory (default: a temporary one, removed after)");
  app.add_flag("--keep", o.keep, "keep the store");
  app.add_flag("--reuse", o.reuse, "use the store at --db as it is (made by an earlier --keep run)");
  app.add_option("--shrec", o.shrec, "SHREC'07 meshes among the bases (first by model number)");
  app.add_option("--queries", o.queries, "sequential Retrieve calls (p50, p99)");
  app.add_option("--recall-queries", o.recall_queries, "stored shapes whose candidates are checked");
  app.add_option("--seconds", o.seconds, "duration of the concurrent run");
  app.add_option("--clients", o.clients, "concurrent clients");
  app.add_option("--trace", o.trace, "write each measured Retrieve's run (first/warm), stored id, latency (ms) and reranked count");
  app.add_option("--warmup", o.warmup, "Retrieve calls between the first --queries and the warm ones (the headline p50/p99)");
  app.add_option("--server-flag", o.server_flags, "extra srd-server flag (repeatable)");
  app.add_option("--ann-threshold", o.ann_threshold,
                 "compatible shapes from which the graph serves, in process and in srd-server (its --ann-threshold)");
  CLI11_PARSE(app, argc, argv);
  o.server_flags.push_back("--ann-threshold");
  o.server_flags.push_back(std::to_string(o.ann_threshold));
  server::IndexOptions index_options;
  index_options.ann_threshold = o.ann_threshold;

  const bool temporary = o.db.empty();
  if (temporary) o.db = (fs::temp_directory_path() / ("srd-scale-" + std::to_string(getpid()))).string();
  const FeatureParameters parameters = feature_parameters(FeatureOptions{});
  const Ingest ingest = o.reuse ? Ingest{} : write_store(o.db, parameters, o.shapes, o.shrec);
  const InProcess in = measure_in_process(o.db, parameters, index_options, o.recall_queries);
  const int64_t disk = directory_bytes(o.db);
  const Served served = measure_server(o, in.shapes);
  if (temporary && !o.keep) fs::remove_all(o.db);
  print_result(o, ingest, in, disk, served);
  return 0;
}
