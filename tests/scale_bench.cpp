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
//    of --queries stored ids from one client (p50, p99); then 8 clients for --seconds (qps).
// The last line with --json: one object with shapes, startup_s, rss_mb, retrieve_p50_ms,
// retrieve_p99_ms, qps_8_clients (and the other figures measured).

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

double rss_mb(pid_t pid) {
  std::ifstream status("/proc/" + std::to_string(pid) + "/status");
  for (std::string line; std::getline(status, line);)
    if (line.rfind("VmRSS:", 0) == 0) return std::stod(line.substr(6)) / 1024.0;
  return -1;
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

}  // namespace

int main(int argc, char** argv) {
  CLI::App app{"scale_bench: srd-server at N stored shapes (docs/scale.md)"};
  int64_t shapes = 10000;
  bool json = false, keep = false, reuse = false;
  std::string db;
  int shrec = 40, queries = 300, recall_queries = 200, seconds = 10, clients = 8;
  std::vector<std::string> server_flags;
  app.add_option("--shapes", shapes, "stored shapes")->check(CLI::PositiveNumber);
  app.add_flag("--json", json, "last line: one JSON object");
  app.add_option("--db", db, "store directory (default: a temporary one, removed after)");
  app.add_flag("--keep", keep, "keep the store");
  app.add_flag("--reuse", reuse, "use the store at --db as it is (made by an earlier --keep run)");
  app.add_option("--shrec", shrec, "SHREC'07 meshes among the bases (first by model number)");
  app.add_option("--queries", queries, "sequential Retrieve calls (p50, p99)");
  app.add_option("--recall-queries", recall_queries, "stored shapes whose candidates are checked");
  app.add_option("--seconds", seconds, "duration of the concurrent run");
  app.add_option("--clients", clients, "concurrent clients");
  app.add_option("--server-flag", server_flags, "extra srd-server flag (repeatable)");
  int64_t ann_threshold = server::IndexOptions{}.ann_threshold;
  app.add_option("--ann-threshold", ann_threshold,
                 "compatible shapes from which the graph serves, in process and in srd-server (its --ann-threshold)");
  CLI11_PARSE(app, argc, argv);
  server_flags.push_back("--ann-threshold");
  server_flags.push_back(std::to_string(ann_threshold));
  server::IndexOptions index_options;
  index_options.ann_threshold = ann_threshold;

  const bool temporary = db.empty();
  if (temporary) db = (fs::temp_directory_path() / ("srd-scale-" + std::to_string(getpid()))).string();
  const FeatureParameters parameters = feature_parameters(FeatureOptions{});
  double ingest_s = 0;
  int bases_count = 0;
  if (!reuse) {
    fs::remove_all(db);
    auto t = Clock::now();
    const std::vector<Base> bases = base_features(shrec);
    bases_count = static_cast<int>(bases.size());
    std::fprintf(stderr, "%d bases in %.1f s\n", bases_count, seconds_since(t));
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
    ingest_s = seconds_since(t);
    std::fprintf(stderr, "\r%lld shapes written in %.1f s\n", static_cast<long long>(shapes), ingest_s);
  }

  // The prefilter's recall, in process.
  double recall = -1, index_load_s = 0, records_read_s = 0, graph_build_s = -1, graph_save_s = -1, graph_load_s = -1;
  std::vector<double> stage_ms(4, 0.0);
  std::vector<double> record_bytes(6, 0.0);  // KB: total, sparse distances, embedding, tuple SRDs, gradients, input ids
  int records_measured = 0;
  {
    server::ShapeStore store(db, parameters);
    auto t = Clock::now();
    server::ShapeIndex index(parameters, index_options);
    std::vector<server::EntryPtr> entries;
    store.for_each_index([&](const v1::IndexRecord& r) { entries.push_back(index.make_entry(r)); });
    shapes = static_cast<int64_t>(entries.size());
    records_read_s = seconds_since(t);
    // The graph as srd-server's first start makes it: built (when none is saved) and saved.
    const auto built = index.load(entries, store);
    index_load_s = seconds_since(t);
    if (built.graph == server::ShapeIndex::LoadReport::Graph::kBuilt) graph_build_s = built.graph_s, graph_save_s = built.save_s;
    std::fprintf(stderr, "index of %lld: records read in %.2f s, loaded in %.2f s (%s), graph %.1f MB%s\n",
                 static_cast<long long>(shapes), records_read_s, index_load_s, index.ann_active() ? "HNSW" : "exact",
                 index.ann_memory_bytes() / 1048576.0,
                 built.graph == server::ShapeIndex::LoadReport::Graph::kBuilt
                     ? (", built in " + std::to_string(built.graph_s) + " s, saved in " + std::to_string(built.save_s) + " s").c_str()
                     : built.graph == server::ShapeIndex::LoadReport::Graph::kLoaded ? ", loaded from its saved file" : "");
    if (index.ann_active()) {  // what the next start does: the saved graph loaded (digest, read, reconcile)
      server::ShapeIndex again(parameters, index_options);
      std::vector<server::EntryPtr> copies = entries;
      const auto loaded = again.load(std::move(copies), store);
      graph_load_s = loaded.graph == server::ShapeIndex::LoadReport::Graph::kLoaded ? loaded.graph_s : -1;
      std::fprintf(stderr, "the saved graph loaded in %.2f s (%lld reconciled)\n", graph_load_s,
                   static_cast<long long>(loaded.reconciled));
    }
    if (index.ann_active()) {
      std::mt19937 rng(7);
      int found = 0, wanted = 0;
      for (int q = 0; q < recall_queries; ++q) {
        const server::EntryPtr& e = entries[rng() % entries.size()];
        const auto exact = index.prefilter(e->descriptor, e->summary.id(), 40, true);
        const auto approx = index.prefilter(e->descriptor, e->summary.id(), 40);
        std::set<std::string> got;
        for (const auto& [entry, d] : approx.candidates) got.insert(entry->summary.id());
        for (const auto& [entry, d] : exact.candidates) found += static_cast<int>(got.count(entry->summary.id()));
        wanted += static_cast<int>(exact.candidates.size());
      }
      recall = static_cast<double>(found) / wanted;
      std::fprintf(stderr, "recall of the graph's 40 candidates against the exact scan: %.4f\n", recall);
    }
    // Where one Retrieve's time goes, in process, single-threaded, in CPU time: the prefilter, reading and
    // decoding the 40 candidates' features, and the rerank's 40 matches.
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
    // What a stored features record's bytes are (serialized, before compression), over the first
    // 30 records (one per base): the doubles (sparse distances, embedding) against the rest.
    for (int i = 0; i < std::min<int64_t>(30, shapes); ++i) {
      const v1::ShapeRecord r = *store.get(entries[static_cast<size_t>(i)]->summary.id());
      v1::ShapeFeatures f = r.features();
      const double total = static_cast<double>(f.ByteSizeLong());
      auto without = [&](auto clear) {
        v1::ShapeFeatures g = f;
        clear(g);
        return total - static_cast<double>(g.ByteSizeLong());
      };
      record_bytes[0] += total;
      record_bytes[1] += without([](v1::ShapeFeatures& g) { g.clear_sparse_distances(); });
      record_bytes[2] += without([](v1::ShapeFeatures& g) { g.clear_embedding(); });
      record_bytes[3] += without([](v1::ShapeFeatures& g) { g.clear_tuple_srd_histograms(); });
      record_bytes[4] += without([](v1::ShapeFeatures& g) { g.clear_sparse_gradients(), g.clear_sparse_normals(); });
      record_bytes[5] += without([](v1::ShapeFeatures& g) { g.clear_input_vertex(); });
      ++records_measured;
    }
    for (double& b : record_bytes) b /= std::max(records_measured, 1) * 1024.0;
    std::fprintf(stderr, "a features record, KB before compression: %.1f; sparse distances (doubles) %.1f, embedding "
                         "(doubles) %.1f, tuple SRDs %.1f, point gradients %.1f, input vertex ids %.1f\n",
                 record_bytes[0], record_bytes[1], record_bytes[2], record_bytes[3], record_bytes[4], record_bytes[5]);
    stage_ms = {percentile(prefilter_ms, 0.5), percentile(read_ms, 0.5), percentile(decode_ms, 0.5),
                percentile(rerank_ms, 0.5)};
    std::fprintf(stderr, "one Retrieve, medians (CPU ms, one thread): prefilter %.2f, read 40 records %.2f, decode %.2f, "
                         "rerank 40 matches %.2f\n", stage_ms[0], stage_ms[1], stage_ms[2], stage_ms[3]);
  }
  const int64_t disk = directory_bytes(db);

  auto t = Clock::now();
  test::ServerProcess server = start_server(db, server_flags, 600);
  const double startup_s = seconds_since(t);
  const double rss_start = rss_mb(server.pid);
  std::fprintf(stderr, "srd-server up in %.2f s, RSS %.0f MB\n", startup_s, rss_start);

  auto channel = grpc::CreateChannel(server.address, grpc::InsecureChannelCredentials());
  auto stub = v1::Srd::NewStub(channel);
  auto retrieve = [&](v1::Srd::Stub& s, int64_t i) {
    char id[32];
    std::snprintf(id, sizeof id, "s%08lld", static_cast<long long>(i));
    v1::RetrieveRequest r;
    r.mutable_query()->set_id(id);
    r.set_k(10);
    v1::RetrieveResponse response;
    grpc::ClientContext ctx;
    ctx.set_deadline(std::chrono::system_clock::now() + std::chrono::seconds(60));
    const grpc::Status st = s.Retrieve(&ctx, r, &response);
    if (!st.ok()) throw std::runtime_error("Retrieve " + std::string(id) + ": " + st.error_message());
    return response.reranked();
  };
  std::mt19937_64 rng(11);
  for (int i = 0; i < 5; ++i) retrieve(*stub, static_cast<int64_t>(rng() % shapes));  // warm-up
  std::vector<double> ms, reranked;
  const double cpu0 = process_cpu_s(server.pid);
  for (int q = 0; q < queries; ++q) {
    const auto s = Clock::now();
    reranked.push_back(retrieve(*stub, static_cast<int64_t>(rng() % shapes)));
    ms.push_back(seconds_since(s) * 1000);
  }
  const double server_cpu_ms = (process_cpu_s(server.pid) - cpu0) * 1000 / std::max(queries, 1);
  const double p50 = percentile(ms, 0.5), p99 = percentile(ms, 0.99);
  double reranked_mean = 0;
  for (double x : reranked) reranked_mean += x / std::max<size_t>(reranked.size(), 1);
  std::fprintf(stderr, "Retrieve k=10, one client: p50 %.2f ms, p99 %.2f ms; server CPU %.1f ms a call; %.1f reranked a call "
               "(median %.0f, p99 %.0f)\n", p50, p99, server_cpu_ms, reranked_mean, percentile(reranked, 0.5),
               percentile(reranked, 0.99));

  std::atomic<int64_t> done{0};
  std::atomic<bool> stop{false};
  std::vector<std::thread> threads;
  const auto c0 = Clock::now();
  for (int c = 0; c < clients; ++c)
    threads.emplace_back([&, c] {
      auto own = v1::Srd::NewStub(grpc::CreateChannel(server.address, grpc::InsecureChannelCredentials()));
      std::mt19937_64 r(100 + c);
      while (!stop) {
        retrieve(*own, static_cast<int64_t>(r() % shapes));
        ++done;
      }
    });
  std::this_thread::sleep_for(std::chrono::seconds(seconds));
  stop = true;
  for (auto& th : threads) th.join();
  const double qps = done / seconds_since(c0);
  const double rss_end = rss_mb(server.pid);
  std::fprintf(stderr, "%d clients: %.1f Retrieve/s; RSS after %.0f MB\n", clients, qps, rss_end);
  kill(server.pid, SIGTERM);
  waitpid(server.pid, nullptr, 0);
  if (temporary && !keep) fs::remove_all(db);

  double load = 0;
  if (std::ifstream l("/proc/loadavg"); l) l >> load;
  if (!json) {
    std::printf("%lld shapes: start-up %.2f s, RSS %.0f MB, Retrieve k=10 p50 %.2f ms p99 %.2f ms, %.1f qps with %d clients\n",
                static_cast<long long>(shapes), startup_s, rss_start, p50, p99, qps, clients);
    return 0;
  }
  std::printf(
      "{\"shapes\": %lld, \"startup_s\": %.3f, \"rss_mb\": %.1f, \"retrieve_p50_ms\": %.3f, \"retrieve_p99_ms\": %.3f, "
      "\"qps_8_clients\": %.2f, \"clients\": %d, \"rss_after_queries_mb\": %.1f, \"recall_40\": %.4f, "
      "\"index_load_s\": %.3f, \"disk_mb\": %.1f, \"disk_kb_per_shape\": %.1f, \"write_s\": %.1f, \"bases\": %d, "
      "\"prefilter_ms\": %.3f, \"read_ms\": %.2f, \"decode_ms\": %.2f, \"rerank_ms\": %.2f, \"load_average\": %.2f, \"server_cpu_ms_per_retrieve\": %.2f, "
      "\"records_read_s\": %.3f, \"graph_build_s\": %.3f, \"graph_save_s\": %.3f, \"graph_load_s\": %.3f, "
      "\"reranked_mean\": %.1f, \"reranked_p99\": %.0f, \"record_kb\": %.1f, \"record_kb_sparse_distances\": %.1f, "
      "\"record_kb_embedding\": %.1f}\n",
      static_cast<long long>(shapes), startup_s, rss_start, p50, p99, qps, clients, rss_end, recall, index_load_s,
      disk / 1048576.0, disk / 1024.0 / static_cast<double>(shapes), ingest_s, bases_count, stage_ms[0], stage_ms[1],
      stage_ms[2], stage_ms[3], load, server_cpu_ms, records_read_s, graph_build_s, graph_save_s, graph_load_s,
      reranked_mean, percentile(reranked, 0.99), record_bytes[0], record_bytes[1], record_bytes[2]);
  return 0;
}
