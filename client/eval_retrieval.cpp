// srd eval retrieval: the SHREC'07 retrieval benchmark (docs/retrieval.md) over every mesh of the
// chosen classes, in stages: every mesh's features (in parallel; optionally cached on disk in the
// store's proto encoding) → every ordered pair matched once (chirality any: the rerank's match)
// → per method a distance from every query to every other mesh → each query's ranking → the
// Princeton Shape Benchmark scores overall, per class and per half (meshes 1-10 of each class,
// where parameters are chosen, and 11-20), the precision-recall curve, the confusion table.

#include <algorithm>
#include <atomic>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <map>
#include <memory>
#include <mutex>
#include <numeric>
#include <cmath>
#include <string>
#include <utility>
#include <vector>

#include <Eigen/Core>
#include <nlohmann/json.hpp>
#include <tbb/parallel_for.h>

#include "client/commands.hpp"
#include "client/eval/retrieval.hpp"
#include "client/eval/shrec.hpp"
#include "client/eval_commands.hpp"
#include "client/eval_feature_cache.hpp"
#include "core/error.hpp"
#include "core/features.hpp"
#include "core/mesh_check.hpp"
#include "core/mesh_io.hpp"
#include "core/retrieval.hpp"
#include "server/server.hpp"
#include "server/convert.hpp"
#include "srd/v1/srd.pb.h"

namespace srd::cli {
namespace {

using json = nlohmann::ordered_json;

struct RetrievalArgs {
  std::string data = std::string(SRD_DATA_DIR) + "/shrec07";
  std::string out, table, cache;
  std::string grid;  // a file for the in-sample grid of the collection-aware re-rankings
  std::vector<std::string> classes;  // empty: all 11
  FeatureOptions features;
};

struct MeshEntry {
  int mesh = 0, cls = 0;  // cls: position in the selected classes
  ShapeFeatures features;
  double seconds = 0;
};

// The features of one mesh: from the cache when it holds them with these parameters, else computed
// (and written there).
ShapeFeatures mesh_features(int mesh, const eval::ShrecData& data, const RetrievalArgs& args) {
  return cached_mesh_features(mesh, data, args.features, args.cache);
}

std::vector<MeshEntry> load_meshes(const RetrievalArgs& args, const eval::ShrecData& data,
                                   const std::vector<eval::ShrecClass>& classes) {
  std::vector<MeshEntry> meshes;
  for (int c = 0; c < static_cast<int>(classes.size()); ++c)
    for (int i = 0; i < 20; ++i) meshes.push_back({classes[c].first_mesh + i, c, {}, 0});
  std::mutex progress;
  std::atomic<int> done{0};
  tbb::parallel_for(0, static_cast<int>(meshes.size()), [&](int i) {
    const auto t0 = Clock::now();
    meshes[i].features = mesh_features(meshes[i].mesh, data, args);
    meshes[i].seconds = seconds_since(t0);
    std::lock_guard lock(progress);
    std::fprintf(stderr, "\r[%3d/%zu] features", ++done, meshes.size());
  });
  std::fprintf(stderr, "\n");
  return meshes;
}

// Every ordered pair matched once (chirality any, the rerank's match), from the cache when it
// holds this mesh list's.
std::vector<std::vector<RerankScore>> all_matches(const std::vector<MeshEntry>& meshes, const RetrievalArgs& args) {
  const int n = static_cast<int>(meshes.size());
  long sum = 0;
  for (const MeshEntry& m : meshes) sum += m.mesh;
  const std::string key = std::to_string(n) + "-" + std::to_string(meshes.front().mesh) + "-" +
                          std::to_string(meshes.back().mesh) + "-" + std::to_string(sum);
  // "kany-": the rerank's one kAny match (a cache of the former two one-sided matches is not read).
  const std::string path = args.cache.empty() ? "" : args.cache + "/matches-kany-" + key + ".bin";
  std::vector<std::vector<RerankScore>> matches(n, std::vector<RerankScore>(n));
  if (!path.empty()) {
    std::ifstream in(path, std::ios::binary);
    std::vector<double> raw(static_cast<size_t>(n) * n * 6);
    if (in && in.read(reinterpret_cast<char*>(raw.data()), static_cast<std::streamsize>(raw.size() * sizeof(double)))) {
      for (int i = 0; i < n; ++i)
        for (int j = 0; j < n; ++j) {
          const double* r = &raw[(static_cast<size_t>(i) * n + j) * 6];
          matches[i][j] = {r[0], r[1], r[2], r[3] != 0, r[4], r[5]};
        }
      return matches;
    }
  }
  std::atomic<int> done{0};
  tbb::parallel_for(0, n, [&](int i) {
    std::vector<const ShapeFeatures*> others;
    for (int j = 0; j < n; ++j) others.push_back(&meshes[j].features);
    matches[i] = rerank(meshes[i].features, others, server::ServerOptions{}.rerank_distortion_weight);
    std::fprintf(stderr, "\r[%3d/%d] matched", ++done, n);
  });
  std::fprintf(stderr, "\n");
  if (!path.empty()) {
    std::vector<double> raw;
    for (const auto& row : matches)
      for (const RerankScore& r : row)
        raw.insert(raw.end(), {r.score, r.srd_cost, r.distortion, r.mirrored ? 1.0 : 0.0, r.chirality_margin, r.chirality_frame});
    std::ofstream out(path, std::ios::binary);
    out.write(reinterpret_cast<const char*>(raw.data()), static_cast<std::streamsize>(raw.size() * sizeof(double)));
  }
  return matches;
}

using Matrix = std::vector<std::vector<double>>;

// Query expansion exactly as ShapeService::ranked_hits: each row q the mean of its distances and
// those of its m nearest others by `vector` (ties by position).
Matrix query_expanded(const Matrix& vector, int m) {
  const int n = static_cast<int>(vector.size());
  Matrix e(n);
  for (int q = 0; q < n; ++q) {
    std::vector<int> order;
    for (int j = 0; j < n; ++j)
      if (j != q) order.push_back(j);
    std::stable_sort(order.begin(), order.end(), [&](int a, int b) { return vector[q][a] < vector[q][b]; });
    std::vector<std::vector<double>> rows;
    for (int r = 0; r < std::min(m, n - 1); ++r) rows.push_back(vector[order[r]]);
    e[q] = expanded_distances(vector[q], rows);
  }
  return e;
}

// Each query's ranking of the other meshes by ascending `distance`, ties by position.
std::vector<std::vector<int>> rankings(const Matrix& distance) {
  const int n = static_cast<int>(distance.size());
  std::vector<std::vector<int>> out(n);
  for (int q = 0; q < n; ++q) {
    for (int j = 0; j < n; ++j)
      if (j != q) out[q].push_back(j);
    std::stable_sort(out[q].begin(), out[q].end(), [&](int a, int b) {
      const double x = std::isnan(distance[q][a]) ? INFINITY : distance[q][a];
      const double y = std::isnan(distance[q][b]) ? INFINITY : distance[q][b];
      return x < y;
    });
  }
  return out;
}

// Every query's collection-aware distances (core collection_reranked_distances: its pool of
// options.pool nearest by `vector`, ties by position, the pool's distances from the vectors, as
// a server computes them) as a distance row per query.
Matrix collection_distances(const Matrix& vector, const std::vector<std::vector<float>>& vectors,
                            const CollectionRerankOptions& options) {
  const int n = static_cast<int>(vector.size());
  Matrix out(n, std::vector<double>(n, 0.0));
  tbb::parallel_for(0, n, [&](int q) {
    std::vector<int> others;
    std::vector<double> raw;
    std::vector<const std::vector<float>*> v;
    for (int j = 0; j < n; ++j)
      if (j != q) others.push_back(j), raw.push_back(vector[q][j]), v.push_back(&vectors[j]);
    const std::vector<double> d = collection_reranked_distances(raw, v, options);
    for (size_t i = 0; i < others.size(); ++i) out[q][others[i]] = d[i];
  });
  return out;
}

// The collection-aware re-rankings compared (docs/retrieval.md, "Collection-aware re-ranking"):
// each method's parameters as chosen by the in-sample grid (--grid) over today's vector: by
// NN + FT + ST + DCG on the collection of meshes 1-10 of each class, and by that sum on 1-10 plus
// on 1-5 (the k-reciprocal's and the contextual's picks are the same by both rules; the
// diffusion's is the first rule's). Beside them, the k-reciprocal picks of the grid over the
// previous 47-float vector: "_1_10" by the first rule, "_k2_3" by the second.
std::vector<std::pair<std::string, CollectionRerankOptions>> collection_variants() {
  using enum CollectionRerank;
  return {{"k_reciprocal", kChosenCollectionRerank},
          {"k_reciprocal_1_10", {.method = kKReciprocal, .pool = 64, .k = 8, .k2 = 2, .lambda = 0}},
          {"k_reciprocal_k2_3", {.method = kKReciprocal, .pool = 96, .k = 6, .k2 = 3, .lambda = 0}},
          {"diffusion", {.method = kDiffusion, .pool = 96, .k = 3, .alpha = 0.95}},
          {"contextual", {.method = kContextual, .pool = 64, .k = 15}}};
}

// The methods, each a distance from every query to every mesh (the query's own entry unused).
std::vector<std::pair<std::string, Matrix>> method_distances(const std::vector<MeshEntry>& meshes,
                                                             const std::vector<std::vector<RerankScore>>& matches,
                                                             const RetrievalOptions& options) {
  const int n = static_cast<int>(meshes.size());
  auto matrix = [n](auto f) {
    Matrix m(n, std::vector<double>(n, 0.0));
    tbb::parallel_for(0, n, [&](int i) {
      for (int j = 0; j < n; ++j)
        if (i != j) m[i][j] = f(i, j);
    });
    return m;
  };
  std::vector<std::vector<float>> vectors(n);
  std::vector<GlobalDescriptor> previous(n);
  for (int i = 0; i < n; ++i) {
    vectors[i] = retrieval_vector(meshes[i].features, options.weights);
    previous[i] = global_descriptor(meshes[i].features, meshes[i].features.parameters);
  }
  const Matrix vector = matrix([&](int i, int j) { return retrieval_distance(vectors[i], vectors[j]); });
  const Matrix expanded_vector = query_expanded(vector, options.query_expansion);
  const Matrix score = matrix([&](int i, int j) { return matches[i][j].score; });
  // Retrieve's distance with `options`: the collection re-rank's (the default), or the expansion's.
  const Matrix retrieve_distance = options.collection.method != CollectionRerank::kNone
                                       ? collection_distances(vector, vectors, options.collection)
                                       : expanded_vector;
  auto fused = [&](const Matrix& base, double w) {
    return matrix([&, w](int i, int j) { return fused_score(base[i][j], matches[i][j], w); });
  };
  // The previous Retrieve: every candidate reranked (k = 219 reranks max(4k, 32), capped at 256),
  // by the rerank score, ties by the previous prefilter.
  const Matrix previous_prefilter =
      matrix([&](int i, int j) { return prefilter_distance(previous[i], previous[j], Chirality::kAny); });
  const Matrix previous_score = matrix([&](int i, int j) { return score[i][j] + 1e-9 * previous_prefilter[i][j] / (1 + previous_prefilter[i][j]); });
  std::vector<std::pair<std::string, Matrix>> out{
      {"shapedna_log", matrix([&](int i, int j) { return shape_dna_distance(meshes[i].features, meshes[j].features, ShapeDna::kLog); })},
      {"shapedna_over_index", matrix([&](int i, int j) { return shape_dna_distance(meshes[i].features, meshes[j].features, ShapeDna::kOverIndex); })},
      {"previous", previous_score},
      {"previous_prefilter", previous_prefilter},
      {"rerank_only", score},
      {"vector_only", vector},
      {"vector_expanded", expanded_vector},
      {"fused_w0.5", fused(expanded_vector, 0.5)},
      {"fused_w1", fused(expanded_vector, 1.0)},
  };
  for (const auto& [name, o] : collection_variants()) out.emplace_back(name, collection_distances(vector, vectors, o));
  // The previous default vector (47 floats: ShapeDNA ×2, the extremes' HKS ×1, the geodesic
  // histogram ×1; no kernel spectrum, no HKS quantiles), with its query expansion and with the
  // k-reciprocal re-rank, beside the new one in the same run (docs/retrieval.md).
  {
    RetrievalVectorWeights w47 = options.weights;
    w47.kernel_spectrum = 0, w47.hks_quantiles = 0;
    std::vector<std::vector<float>> v47(n);
    for (int i = 0; i < n; ++i) v47[i] = retrieval_vector(meshes[i].features, w47);
    const Matrix d47 = matrix([&](int i, int j) { return retrieval_distance(v47[i], v47[j]); });
    out.emplace_back("vector47_expanded", query_expanded(d47, options.query_expansion));
    // With the k-reciprocal re-rank chosen over it (pool 96, k1 6, k2 3, λ 0).
    out.emplace_back("k_reciprocal_vector47",
                     collection_distances(d47, v47, {.method = CollectionRerank::kKReciprocal, .pool = 96, .k = 6,
                                                     .k2 = 3, .lambda = 0}));
  }
  out.emplace_back("srd_retrieve", fused(retrieve_distance, options.rerank_weight));
  return out;
}

// The in-sample grid of the collection-aware re-rankings (docs/retrieval.md): the 110 meshes 1-10
// of each class alone, each querying the other 109, as the grid that chose the vector's weights;
// every configuration's NN / FT / ST / DCG, beside the vector alone, the vector with today's query
// expansion and ShapeDNA, written as a table sorted by NN + FT + ST + DCG within each method.
struct GridRow {
  std::string method, parameters;
  eval::RetrievalSummary s;
  double sum() const { return s.nn + s.first_tier + s.second_tier + s.dcg; }
};

// The grid over the collection of meshes 1 … per_class of each class, each querying the others.
std::vector<GridRow> grid_rows(const std::vector<MeshEntry>& all, const RetrievalOptions& options, int per_class) {
  std::vector<const MeshEntry*> meshes;
  for (const MeshEntry& m : all)
    if ((m.mesh - 1) % 20 < per_class) meshes.push_back(&m);
  const int n = static_cast<int>(meshes.size());
  std::vector<int> cls(n);
  std::vector<std::vector<float>> vectors(n);
  for (int i = 0; i < n; ++i) cls[i] = meshes[i]->cls, vectors[i] = retrieval_vector(meshes[i]->features, options.weights);
  Matrix vector(n, std::vector<double>(n, 0.0)), dna = vector;
  for (int i = 0; i < n; ++i)
    for (int j = 0; j < n; ++j)
      if (i != j) {
        vector[i][j] = retrieval_distance(vectors[i], vectors[j]);
        dna[i][j] = shape_dna_distance(meshes[i]->features, meshes[j]->features, ShapeDna::kLog);
      }
  const Matrix expanded = query_expanded(vector, options.query_expansion);
  using Row = GridRow;
  auto score = [&](const Matrix& distance) {
    const std::vector<std::vector<int>> ranked = rankings(distance);
    std::vector<eval::RetrievalScores> each(n);
    for (int q = 0; q < n; ++q) each[q] = eval::retrieval_scores(ranked[q], cls, q);
    return eval::summarise(each);
  };
  std::vector<Row> rows{{"shapedna_log", "", score(dna)},
                        {"vector_only", "", score(vector)},
                        {"vector_expanded", "expansion " + std::to_string(options.query_expansion), score(expanded)}};
  char text[256];
  for (int pool : {32, 64, 96})
    for (int k : {3, 4, 5, 6, 8, 10, 12})
      for (int k2 : {1, 2, 3, 4})
        for (double lambda : {0.0, 0.1, 0.2, 0.3, 0.5, 0.7}) {
          const CollectionRerankOptions o{.method = CollectionRerank::kKReciprocal, .pool = pool, .k = k, .k2 = k2, .lambda = lambda};
          std::snprintf(text, sizeof text, "pool %d, k1 %d, k2 %d, lambda %.1f", pool, k, k2, lambda);
          rows.push_back({"k_reciprocal", text, score(collection_distances(vector, vectors, o))});
        }
  for (int pool : {32, 64, 96})
    for (int k : {2, 3, 4, 5, 6, 8, 10, 15})
      for (double alpha : {0.5, 0.7, 0.8, 0.9, 0.95, 0.99}) {
        const CollectionRerankOptions o{.method = CollectionRerank::kDiffusion, .pool = pool, .k = k, .alpha = alpha};
        std::snprintf(text, sizeof text, "pool %d, k %d, alpha %.2f", pool, k, alpha);
        rows.push_back({"diffusion", text, score(collection_distances(vector, vectors, o))});
      }
  for (int pool : {32, 64, 96})
    for (int k : {1, 2, 3, 4, 5, 6, 8, 10, 15}) {
      const CollectionRerankOptions o{.method = CollectionRerank::kContextual, .pool = pool, .k = k};
      std::snprintf(text, sizeof text, "pool %d, k %d", pool, k);
      rows.push_back({"contextual", text, score(collection_distances(vector, vectors, o))});
    }
  return rows;
}

// The in-sample grid (docs/retrieval.md): every configuration on the collection of meshes 1-10
// of each class (the choice), and beside it on meshes 1-5 of each class (a collection half as
// large, classes of 5: whether the choice holds when the classes' size changes), sorted by
// NN + FT + ST + DCG on 1-10 within each method.
void run_grid(const std::vector<MeshEntry>& all, const RetrievalOptions& options, const std::string& path) {
  std::vector<GridRow> rows = grid_rows(all, options, 10);
  const std::vector<GridRow> half = grid_rows(all, options, 5);
  std::vector<double> half_sum(rows.size());
  for (size_t i = 0; i < rows.size(); ++i) half_sum[i] = half[i].sum();
  std::vector<size_t> order(rows.size());
  std::iota(order.begin(), order.end(), 0);
  std::stable_sort(order.begin() + 3, order.end(), [&](size_t a, size_t b) {
    return rows[a].method != rows[b].method ? rows[a].method < rows[b].method : rows[a].sum() > rows[b].sum();
  });
  std::string table =
      "| method | parameters | NN | FT | ST | E | DCG | NN+FT+ST+DCG | the sum on meshes 1-5 |\n"
      "| --- | --- | --- | --- | --- | --- | --- | --- | --- |\n";
  char text[256];
  for (size_t i : order) {
    const GridRow& r = rows[i];
    std::snprintf(text, sizeof text, "| %s | %s | %.3f | %.3f | %.3f | %.3f | %.3f | %.3f | %.3f |\n", r.method.c_str(),
                  r.parameters.c_str(), r.s.nn, r.s.first_tier, r.s.second_tier, r.s.e_measure, r.s.dcg, r.sum(),
                  half_sum[i]);
    table += text;
  }
  std::ofstream(path) << "In-sample grid: SHREC'07 meshes 1-10 of each class (" << rows[0].s.queries
                      << "), each querying the others; the last column on meshes 1-5 of each class ("
                      << half[0].s.queries << ").\n\n" << table;
}

json summary_json(const eval::RetrievalSummary& s) {
  return {{"queries", s.queries}, {"nn", s.nn}, {"first_tier", s.first_tier}, {"second_tier", s.second_tier},
          {"e_measure", s.e_measure}, {"dcg", s.dcg}, {"recall", s.recall}, {"precision", s.precision}};
}

EvalOutput run_retrieval(const RetrievalArgs& args) {
  const auto start = Clock::now();
  const eval::ShrecData data(args.data);
  std::vector<eval::ShrecClass> classes;
  if (args.classes.empty()) classes = eval::shrec_classes();
  for (const auto& name : args.classes) classes.push_back(eval::shrec_class(name));
  const std::vector<MeshEntry> meshes = load_meshes(args, data, classes);
  const int n = static_cast<int>(meshes.size());
  if (!args.grid.empty()) run_grid(meshes, RetrievalOptions{}, args.grid);
  const auto t_match = Clock::now();
  const std::vector<std::vector<RerankScore>> matches = all_matches(meshes, args);
  const double match_seconds = seconds_since(t_match);
  std::vector<int> cls(n);
  for (int i = 0; i < n; ++i) cls[i] = meshes[i].cls;
  const RetrievalOptions options;

  json methods = json::object();
  std::string table =
      "| method | queries | NN | FT | ST | E | DCG | NN 1-10 | FT 1-10 | ST 1-10 | DCG 1-10 | NN 11-20 | FT 11-20 | ST 11-20 | DCG 11-20 |\n"
      "| --- | --- | --- | --- | --- | --- | --- | --- | --- | --- | --- | --- | --- | --- | --- |\n";
  std::string per_class = "\n| class | method | NN | FT | ST | E | DCG |\n| --- | --- | --- | --- | --- | --- | --- |\n";
  std::string confusion;
  for (const auto& [name, distance] : method_distances(meshes, matches, options)) {
    const std::vector<std::vector<int>> ranked = rankings(distance);
    std::vector<eval::RetrievalScores> all(n);
    for (int q = 0; q < n; ++q) all[q] = eval::retrieval_scores(ranked[q], cls, q);
    auto subset = [&](auto keep) {
      std::vector<eval::RetrievalScores> s;
      for (int q = 0; q < n; ++q)
        if (keep(q)) s.push_back(all[q]);
      return eval::summarise(s);
    };
    const eval::RetrievalSummary overall = eval::summarise(all);
    const eval::RetrievalSummary in = subset([&](int q) { return (meshes[q].mesh - 1) % 20 < 10; });
    const eval::RetrievalSummary out = subset([&](int q) { return (meshes[q].mesh - 1) % 20 >= 10; });
    json m = {{"overall", summary_json(overall)}, {"meshes_1_10", summary_json(in)}, {"meshes_11_20", summary_json(out)}};
    char line[512];
    std::snprintf(line, sizeof line,
                  "| %s | %d | %.3f | %.3f | %.3f | %.3f | %.3f | %.3f | %.3f | %.3f | %.3f | %.3f | %.3f | %.3f | %.3f |\n",
                  name.c_str(), overall.queries, overall.nn, overall.first_tier, overall.second_tier, overall.e_measure,
                  overall.dcg, in.nn, in.first_tier, in.second_tier, in.dcg, out.nn, out.first_tier, out.second_tier,
                  out.dcg);
    table += line;
    json by_class = json::object();
    for (int c = 0; c < static_cast<int>(classes.size()); ++c) {
      const eval::RetrievalSummary s = subset([&](int q) { return cls[q] == c; });
      by_class[classes[c].name] = summary_json(s);
      if (name == "srd_retrieve" || name == "shapedna_log" || name == "k_reciprocal") {
        std::snprintf(line, sizeof line, "| %s | %s | %.3f | %.3f | %.3f | %.3f | %.3f |\n", classes[c].name.c_str(),
                      name.c_str(), s.nn, s.first_tier, s.second_tier, s.e_measure, s.dcg);
        per_class += line;
      }
    }
    m["classes"] = by_class;
    // Confusion: per query class, the classes of the first tier's answers (fractions).
    json conf = json::object();
    std::vector<std::vector<double>> counts(classes.size(), std::vector<double>(classes.size(), 0.0));
    for (int q = 0; q < n; ++q) {
      const int tier = static_cast<int>(std::count(cls.begin(), cls.end(), cls[q])) - 1;
      for (int r = 0; r < tier; ++r) counts[cls[q]][cls[ranked[q][r]]] += 1.0 / (tier * 20.0);
    }
    for (size_t c = 0; c < classes.size(); ++c) {
      json row = json::object();
      for (size_t d = 0; d < classes.size(); ++d) row[classes[d].name] = counts[c][d];
      conf[classes[c].name] = row;
    }
    m["first_tier_confusion"] = conf;
    if (name == "srd_retrieve" || name == "k_reciprocal") {
      confusion += "\nFirst-tier confusion of " + name + " (row: the query's class; column: the answers' class; % of the "
                  "first tier):\n\n| class |";
      for (const auto& c : classes) confusion += " " + c.name.substr(0, 5) + " |";
      confusion += "\n| --- |";
      for (size_t c = 0; c < classes.size(); ++c) confusion += " --- |";
      confusion += "\n";
      for (size_t c = 0; c < classes.size(); ++c) {
        confusion += "| " + classes[c].name + " |";
        for (size_t d = 0; d < classes.size(); ++d) {
          std::snprintf(line, sizeof line, " %.0f |", 100 * counts[c][d]);
          confusion += line;
        }
        confusion += "\n";
      }
    }
    methods[name] = m;
  }
  json out = {{"data", args.data},
              {"meshes", n},
              {"options", {{"weights", {{"shape_dna", options.weights.shape_dna}, {"hks", options.weights.hks},
                                        {"geodesic_histogram", options.weights.geodesic_histogram},
                                        {"kernel_spectrum", options.weights.kernel_spectrum},
                                        {"hks_quantiles", options.weights.hks_quantiles}}},
                           {"query_expansion", options.query_expansion}, {"rerank_weight", options.rerank_weight},
                           {"collection_rerank", static_cast<int>(options.collection.method)}}},
              {"match_seconds", match_seconds},
              {"methods", methods}};
  out["seconds"] = seconds_since(start);
  return {out, table + per_class + confusion};
}

}  // namespace

void add_eval_retrieval_command(CLI::App* eval) {
  auto args = std::make_shared<RetrievalArgs>();
  auto* cmd = add_eval_subcommand(eval, "retrieval", "the SHREC'07 retrieval benchmark (PSB scores) against ShapeDNA",
                                  args, run_retrieval, "retrieval", 1);
  std::vector<std::string> names;
  for (const auto& c : eval::shrec_classes()) names.push_back(c.name);
  cmd->add_option("--classes", args->classes, "SHREC'07 classes (default: all 11)")->delimiter(',')->check(CLI::IsMember(names));
  cmd->add_option("--cache", args->cache, "a folder for the meshes' features (the store's proto encoding), kept between runs");
  cmd->add_option("--grid", args->grid,
                  "write the in-sample grid of the collection-aware re-rankings (meshes 1-10 of each class) to this file");
  add_feature_options(cmd, args->features);
}

}  // namespace srd::cli
