// Benchmarks of the matcher issue: per-stage features times, and the match of two precomputed
// ShapeFeatures (median, p99; 1 and 2 threads).
//
// Floors, measured in the same run on the same mesh (docs/design.md §6): the bare CHOLMOD factorization
// of the grounded Laplacian plus the bare eigensolve (laplacian_spectrum with the features'
// options): counters floor_ms and x_floor. And the bare factorization alone as the scale issue
// states it, Laplacian + analyze + factorize (cotangent_laplacian, GroundedLaplacian): counters
// bare_factorization_ms and x_bare_factorization, the features' target being ≤ 5×. The features
// benchmarks time the wall clock (two threads shorten it, not the CPU time) and the floors
// their median wall clock on the main thread. Run `build/tests/features_bench` (SRD_THREADS=2
// for two threads); not part of ctest.

#include <algorithm>
#include <chrono>
#include <cstdlib>
#include <ctime>
#include <filesystem>
#include <map>
#include <memory>
#include <string>
#include <vector>

#include <benchmark/benchmark.h>

#include "tests/bench_main.hpp"
#include <tbb/global_control.h>

#include "core/features.hpp"
#include "core/grounded_laplacian.hpp"
#include "core/matcher.hpp"
#include "core/mesh_check.hpp"
#include "core/mesh_io.hpp"
#include "core/retrieval.hpp"
#include "core/shapes.hpp"
#include "core/spectrum.hpp"

namespace srd {
namespace {

double wall_ms() {
  timespec ts;
  clock_gettime(CLOCK_MONOTONIC, &ts);
  return ts.tv_sec * 1e3 + ts.tv_nsec * 1e-6;
}

template <class F>
double median_ms(F&& f, int repeats = 5) {
  std::vector<double> t;
  for (int i = 0; i < repeats; ++i) {
    const double start = wall_ms();
    f();
    t.push_back(wall_ms() - start);
  }
  std::nth_element(t.begin(), t.begin() + repeats / 2, t.end());
  return t[repeats / 2];
}

struct BenchShape {
  std::string name;
  PreparedMesh prepared;
  double factorization_ms = 0, eigensolve_ms = 0, bare_factorization_ms = 0;
  ShapeFeatures features;
  double floor_ms() const { return factorization_ms + eigensolve_ms; }
};

std::vector<std::unique_ptr<BenchShape>>& shapes() {
  static std::vector<std::unique_ptr<BenchShape>> all = [] {
    std::vector<std::unique_ptr<BenchShape>> out;
    // SRD_FEATURES_SHAPES=shrec_8,shrec_292 keeps only those shapes (the floors of all of them,
    // torus_100k's above all, take minutes to measure on a loaded machine).
    const char* only = std::getenv("SRD_FEATURES_SHAPES");
    const auto wanted = [&](const std::string& name) {
      if (only == nullptr) return true;
      const std::string list = "," + std::string(only) + ",";
      return list.find("," + name + ",") != std::string::npos;
    };
    auto add = [&](std::string name, const Mesh& mesh) {
      if (!wanted(name)) return;
      auto s = std::make_unique<BenchShape>();
      s->name = std::move(name);
      s->prepared = prepare_mesh(mesh);
      const SparseMatrix L = cotangent_laplacian(s->prepared.mesh), M = mass_matrix(s->prepared.mesh);
      s->factorization_ms = median_ms([&] { GroundedLaplacian g(L, 0); benchmark::DoNotOptimize(&g); });
      s->bare_factorization_ms = median_ms([&] {
        const SparseMatrix laplacian = cotangent_laplacian(s->prepared.mesh);
        GroundedLaplacian g(laplacian, 0);
        benchmark::DoNotOptimize(&g);
      });
      const FeatureOptions options;
      s->eigensolve_ms = median_ms([&] { benchmark::DoNotOptimize(laplacian_spectrum(L, M, options.spectrum)); }, 3);
      s->features = compute_features(s->prepared, options);
      out.push_back(std::move(s));
    };
    if (wanted("torus_10k")) add("torus_10k", torus(125, 80));
    if (wanted("torus_20k")) add("torus_20k", torus(200, 100));
    if (wanted("torus_100k")) add("torus_100k", torus(500, 200));
    if (wanted("humanoid_L3")) add("humanoid_L3", humanoid({3, {}}).mesh);
    if (wanted("humanoid_L3_posed")) {  // the retrieval pair: a pose of the chiral humanoid
      HumanoidOptions posed{3, {}};
      posed.pose.left_shoulder = 0.6, posed.pose.right_knee = 0.5, posed.left_arm_scale = 1.3;
      add("humanoid_L3_posed", humanoid(posed).mesh);
    }
    // scale_bench's degenerate bases: their spectra's multiple eigenvalues multiply the sign
    // search's candidates (320 and 192 against 64 on the bodies), the tail of its Retrieve.
    if (wanted("sphere_L3")) add("sphere_L3", icosphere(3));
    if (wanted("torus_40_14")) add("torus_40_14", torus(40, 14, 1.0, 0.3));
    for (int id : {8, 292, 1, 2, 13, 15, 181, 185}) {
      const std::string path = std::string(SRD_DATA_DIR) + "/shrec07/meshes/" + std::to_string(id) + ".off";
      if (std::filesystem::exists(path)) add("shrec_" + std::to_string(id), read_mesh(path));
    }
    return out;
  }();
  return all;
}

const BenchShape* find(const std::string& name) {
  for (const auto& s : shapes()) if (s->name == name) return s.get();
  return nullptr;
}

void floor_counters(benchmark::State& state, const BenchShape& s) {
  state.counters["vertices"] = s.prepared.mesh.num_vertices();
  state.counters["factorization_ms"] = s.factorization_ms;
  state.counters["eigensolve_ms"] = s.eigensolve_ms;
  state.counters["floor_ms"] = s.floor_ms();
  state.counters["x_floor"] = benchmark::Counter(1e-3 * s.floor_ms() * static_cast<double>(state.iterations()),
                                                 benchmark::Counter::kIsRate | benchmark::Counter::kInvert);
  state.counters["bare_factorization_ms"] = s.bare_factorization_ms;
  state.counters["x_bare_factorization"] =
      benchmark::Counter(1e-3 * s.bare_factorization_ms * static_cast<double>(state.iterations()),
                         benchmark::Counter::kIsRate | benchmark::Counter::kInvert);
}

// The whole per-shape pipeline; each stage's mean CPU ms as a counter.
void BM_Features(benchmark::State& state, const BenchShape* s) {
  std::map<std::string, double> stages;
  for (auto _ : state) {
    const ShapeFeatures f = compute_features(s->prepared);
    for (const auto& [name, ms] : f.timings_ms) stages[name] += ms;
    state.counters["extreme"] = f.num_extreme();
    state.counters["sparse"] = static_cast<double>(f.sparse.size());
  }
  for (const auto& [name, ms] : stages) state.counters["ms_" + name] = ms / static_cast<double>(state.iterations());
  floor_counters(state, *s);
}

void BM_FeaturesWithoutDenseData(benchmark::State& state, const BenchShape* s) {
  FeatureOptions options;
  options.dense_data = false;
  for (auto _ : state) benchmark::DoNotOptimize(compute_features(s->prepared, options));
  floor_counters(state, *s);
}

// A match of two precomputed ShapeFeatures: wall-clock p50/p99 over the iterations. Its target
// is absolute (≤ 1 ms median); the per-shape floor does not apply to it.
void BM_Match(benchmark::State& state, const BenchShape* a, const BenchShape* b, MatchMethod method, bool dense,
              bool orient_embedding, double limb_frame_side) {
  MatchOptions options;
  options.method = method;
  options.dense = dense;
  options.orient_embedding = orient_embedding;
  options.limb_frame_side = limb_frame_side;
  const Matcher matcher(options);
  std::vector<double> times;
  for (auto _ : state) {
    const auto start = std::chrono::steady_clock::now();
    benchmark::DoNotOptimize(matcher.match(a->features, b->features));
    times.push_back(std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - start).count());
  }
  std::sort(times.begin(), times.end());
  state.counters["p50_ms"] = times[times.size() / 2];
  state.counters["p99_ms"] = times[std::min(times.size() - 1, times.size() * 99 / 100)];
  state.counters["source_extreme"] = a->features.num_extreme();
  state.counters["target_extreme"] = b->features.num_extreme();
  state.counters["limb_frame_replaced"] = matcher.match(a->features, b->features).limb_frame_replaced;
}

// The rerank's match (core/retrieval.hpp rerank_match_options(): chirality kAny, no dense map), with
// each stage's mean ms (MatchResult::timings_ms) as a counter.
MatchOptions rerank_options() {
  MatchOptions options;
  options.chirality = Chirality::kAny;
  return options;
}

void BM_MatchAny(benchmark::State& state, const BenchShape* a, const BenchShape* b) {
  const Matcher matcher(rerank_options());
  std::vector<double> times;
  std::map<std::string, double> stages;
  for (auto _ : state) {
    const auto start = std::chrono::steady_clock::now();
    const MatchResult r = matcher.match(a->features, b->features);
    times.push_back(std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - start).count());
    for (const auto& [name, ms] : r.timings_ms) stages[name] += ms;
    state.counters["candidates"] = static_cast<double>(r.candidates.size());
  }
  std::sort(times.begin(), times.end());
  state.counters["p50_ms"] = times[times.size() / 2];
  state.counters["p99_ms"] = times[std::min(times.size() - 1, times.size() * 99 / 100)];
  for (const auto& [name, ms] : stages) state.counters["ms_" + name] = ms / static_cast<double>(state.iterations());
  state.counters["source_extreme"] = a->features.num_extreme();
  state.counters["target_extreme"] = b->features.num_extreme();
}

// Matcher::decide with the rerank's options: what Retrieve's rerank runs per candidate
// (core/retrieval.hpp rerank(); docs/design.md §6.8).
void BM_DecideAny(benchmark::State& state, const BenchShape* a, const BenchShape* b) {
  const Matcher matcher(rerank_options());
  std::vector<double> times;
  for (auto _ : state) {
    const auto start = std::chrono::steady_clock::now();
    benchmark::DoNotOptimize(matcher.decide(a->features, b->features));
    times.push_back(std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - start).count());
  }
  std::sort(times.begin(), times.end());
  state.counters["p50_ms"] = times[times.size() / 2];
  state.counters["p99_ms"] = times[std::min(times.size() - 1, times.size() * 99 / 100)];
}

// core retrieval_vector of one shape's features: what Retrieve computes for its query and the
// store for each shape it indexes; since docs/design.md §6.11 it holds the kernel spectrum's
// eigensolve of the n × n sparse affinity (counter `sparse`: n).
void BM_RetrievalVector(benchmark::State& state, const BenchShape* s) {
  std::vector<double> times;
  for (auto _ : state) {
    const auto start = std::chrono::steady_clock::now();
    benchmark::DoNotOptimize(retrieval_vector(s->features));
    times.push_back(std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - start).count());
  }
  std::sort(times.begin(), times.end());
  state.counters["p50_ms"] = times[times.size() / 2];
  state.counters["sparse"] = static_cast<double>(s->features.sparse.size());
}

void register_all() {
  for (const auto& owned : shapes()) {
    const BenchShape* s = owned.get();
    benchmark::RegisterBenchmark(("Features/" + s->name).c_str(), BM_Features, s)
        ->Unit(benchmark::kMillisecond)->MinTime(1.0)->UseRealTime();
    benchmark::RegisterBenchmark(("FeaturesWithoutDenseData/" + s->name).c_str(), BM_FeaturesWithoutDenseData, s)
        ->Unit(benchmark::kMillisecond)->MinTime(1.0)->UseRealTime();
  }
  std::pair<const char*, const char*> pairs[] = {{"shrec_1", "shrec_2"}, {"shrec_8", "shrec_292"}, {"humanoid_L3", "humanoid_L3"}};
  for (const auto& [x, y] : pairs) {
    const BenchShape *a = find(x), *b = find(y);
    if (a == nullptr || b == nullptr) continue;
    const std::string label = std::string(x) + "_" + y;
    const double side = MatchOptions{}.limb_frame_side;  // the default: the limbs' frame on
    benchmark::RegisterBenchmark(("Match_paper/" + label).c_str(), BM_Match, a, b, MatchMethod::kPaper, false, true, side)
        ->Unit(benchmark::kMicrosecond)->Iterations(200);
    // MatchOptions::orient_embedding's cost: the same match keeping the lowest candidate index.
    benchmark::RegisterBenchmark(("Match_paper_unoriented/" + label).c_str(), BM_Match, a, b, MatchMethod::kPaper, false, false, side)
        ->Unit(benchmark::kMicrosecond)->Iterations(200);
    benchmark::RegisterBenchmark(("Match_exhaustive/" + label).c_str(), BM_Match, a, b, MatchMethod::kExhaustive, false, true, side)
        ->Unit(benchmark::kMicrosecond)->Iterations(50);
    benchmark::RegisterBenchmark(("Match_paper_dense/" + label).c_str(), BM_Match, a, b, MatchMethod::kPaper, true, true, side)
        ->Unit(benchmark::kMillisecond)->Iterations(5);
  }
  for (const char* name : {"shrec_1", "humanoid_L3"})
    if (const BenchShape* s = find(name))
      benchmark::RegisterBenchmark(("RetrievalVector/" + std::string(name)).c_str(), BM_RetrievalVector, s)
          ->Unit(benchmark::kMicrosecond)->Iterations(500);
  // MatchOptions::limb_frame_side's cost (docs/design.md §4.7), beside Match_paper in the same run;
  // shrec_13 → shrec_15 is a pair where it replaces the assignment.
  std::pair<const char*, const char*> limb_pairs[] = {{"shrec_1", "shrec_2"}, {"shrec_13", "shrec_15"}};
  for (const auto& [x, y] : limb_pairs) {
    const BenchShape *a = find(x), *b = find(y);
    if (a == nullptr || b == nullptr) continue;
    const std::string label = std::string(x) + "_" + y;
    for (double side : {0.0, kLimbFrameSide})
      benchmark::RegisterBenchmark(((side > 0 ? "Match_paper_limbs/" : "Match_paper_srd/") + label).c_str(), BM_Match, a,
                                   b, MatchMethod::kPaper, false, true, side)
          ->Unit(benchmark::kMicrosecond)->Iterations(300);
  }
  std::pair<const char*, const char*> any_pairs[] = {
      {"shrec_8", "shrec_15"}, {"shrec_181", "shrec_185"}, {"shrec_1", "shrec_2"}, {"humanoid_L3", "humanoid_L3_posed"},
      {"sphere_L3", "sphere_L3"}, {"torus_40_14", "torus_40_14"}};
  for (const auto& [x, y] : any_pairs) {
    const BenchShape *a = find(x), *b = find(y);
    if (a == nullptr || b == nullptr) continue;
    benchmark::RegisterBenchmark(("Match_any/" + std::string(x) + "_" + y).c_str(), BM_MatchAny, a, b)
        ->Unit(benchmark::kMicrosecond)->Iterations(300);
    benchmark::RegisterBenchmark(("Decide_any/" + std::string(x) + "_" + y).c_str(), BM_DecideAny, a, b)
        ->Unit(benchmark::kMicrosecond)->Iterations(300);
  }
}

}  // namespace
}  // namespace srd

int main(int argc, char** argv) { return srd::bench::run(argc, argv, srd::register_all); }
