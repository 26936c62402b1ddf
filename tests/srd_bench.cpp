// Benchmarks of the SRD foundation (issue: harmonic fields + SRDs ≤ 1.5× the bare factorization).
//
// Every figure is printed beside its floor, measured in the same run on the same mesh: the bare
// CHOLMOD analyze + factorize of the grounded cotangent Laplacian with the settings the code
// uses (docs/design.md §6). Counters: floor_ms (median of 5 bare factorizations) and x_floor (this
// benchmark's mean time / floor). Not part of ctest; run `build/tests/srd_bench`.

#include <algorithm>
#include <chrono>
#include <ctime>
#include <cstdlib>
#include <filesystem>
#include <map>
#include <memory>
#include <string>
#include <vector>

#include <benchmark/benchmark.h>

#include "tests/bench_main.hpp"
#include <tbb/global_control.h>

#include "core/grounded_laplacian.hpp"
#include "core/harmonic.hpp"
#include "core/laplacian.hpp"
#include "core/mesh_check.hpp"
#include "core/mesh_io.hpp"
#include "core/shapes.hpp"
#include "core/srd.hpp"

namespace srd {
namespace {

struct BenchMesh {
  std::string name;
  std::string path;  // empty for generated meshes
  Mesh mesh;         // prepared: area 1, outward
  SparseMatrix L;
  double floor_ms = 0;
};

// Process CPU time, like Google Benchmark's CPU column that x_floor divides: robust to the
// machine's other load.
double cpu_ms() {
  timespec ts;
  clock_gettime(CLOCK_PROCESS_CPUTIME_ID, &ts);
  return ts.tv_sec * 1e3 + ts.tv_nsec * 1e-6;
}

double bare_factorization_ms(const SparseMatrix& L, CholeskyMethod method) {
  std::vector<double> times;
  for (int i = 0; i < 5; ++i) {
    const double start = cpu_ms();
    const GroundedLaplacian factor(L, 0, {method});
    benchmark::DoNotOptimize(&factor);
    times.push_back(cpu_ms() - start);
  }
  std::nth_element(times.begin(), times.begin() + 2, times.end());
  return times[2];
}

std::vector<std::unique_ptr<BenchMesh>>& meshes() {
  static std::vector<std::unique_ptr<BenchMesh>> all = [] {
    std::vector<std::unique_ptr<BenchMesh>> out;
    auto add = [&](std::string name, std::string path, Mesh mesh) {
      auto m = std::make_unique<BenchMesh>();
      m->name = std::move(name);
      m->path = std::move(path);
      m->mesh = prepare_mesh(mesh).mesh;
      m->L = cotangent_laplacian(m->mesh);
      m->floor_ms = bare_factorization_ms(m->L, CholeskyOptions{}.method);
      out.push_back(std::move(m));
    };
    add("torus_10k", "", torus(125, 80));
    add("torus_20k", "", torus(200, 100));
    add("torus_100k", "", torus(500, 200));
    add("humanoid_L3", "", humanoid({3, {}}).mesh);
    add("humanoid_L4", "", humanoid({4, {}}).mesh);
    for (int id : {8, 292}) {
      const std::string path = std::string(SRD_DATA_DIR) + "/shrec07/meshes/" + std::to_string(id) + ".off";
      if (std::filesystem::exists(path)) add("shrec_" + std::to_string(id), path, read_mesh(path));
    }
    return out;
  }();
  return all;
}

// Sources spread over the mesh: farthest-point order by Euclidean distance, deterministic.
std::vector<int> spread_sources(const Mesh& mesh, int count) {
  std::vector<int> sources = {0};
  Eigen::VectorXd nearest = (mesh.vertices.rowwise() - mesh.vertices.row(0)).rowwise().norm();
  while (static_cast<int>(sources.size()) < count) {
    Eigen::Index next;
    nearest.maxCoeff(&next);
    sources.push_back(static_cast<int>(next));
    nearest = nearest.cwiseMin((mesh.vertices.rowwise() - mesh.vertices.row(next)).rowwise().norm());
  }
  return sources;
}

void set_counters(benchmark::State& state, const BenchMesh& m) {
  state.counters["vertices"] = m.mesh.num_vertices();
  state.counters["floor_ms"] = m.floor_ms;
  state.counters["x_floor"] = benchmark::Counter(1e-3 * m.floor_ms * static_cast<double>(state.iterations()),
                                                 benchmark::Counter::kIsRate |
                                                     benchmark::Counter::kInvert);
}

void BM_Load(benchmark::State& state, const BenchMesh* m) {
  for (auto _ : state) benchmark::DoNotOptimize(read_mesh(m->path));
  set_counters(state, *m);
}

void BM_Prepare(benchmark::State& state, const BenchMesh* m) {
  for (auto _ : state) benchmark::DoNotOptimize(prepare_mesh(m->mesh));
  set_counters(state, *m);
}

void BM_Laplacian(benchmark::State& state, const BenchMesh* m) {
  for (auto _ : state) benchmark::DoNotOptimize(cotangent_laplacian(m->mesh));
  set_counters(state, *m);
}

// The floor itself, per method, so the choice of CHOLMOD's strategy is a measurement.
void BM_Factorization(benchmark::State& state, const BenchMesh* m, CholeskyMethod method) {
  for (auto _ : state) {
    const GroundedLaplacian factor(m->L, 0, {method});
    benchmark::DoNotOptimize(&factor);
    state.counters["supernodal"] = factor.factor().is_supernodal();
  }
  set_counters(state, *m);
}

// One factorization and one multi-column solve: all pairs of `n` sources.
void BM_HarmonicFields(benchmark::State& state, const BenchMesh* m) {
  const std::vector<int> sources = spread_sources(m->mesh, static_cast<int>(state.range(0)));
  for (auto _ : state) {
    const GroundedLaplacian poisson(m->L, sources[0]);
    const HarmonicFields fields(poisson, sources);
    benchmark::DoNotOptimize(fields.green().data());
  }
  set_counters(state, *m);
}

// Harmonic fields, gradients and the SRDs of all n cyclic tuples T_i = (e_i, …, e_{i+3}).
void BM_HarmonicAndCyclicSrds(benchmark::State& state, const BenchMesh* m) {
  const int n = static_cast<int>(state.range(0));
  const std::vector<int> sources = spread_sources(m->mesh, n);
  for (auto _ : state) {
    const GroundedLaplacian poisson(m->L, sources[0]);
    const HarmonicFields fields(poisson, sources);
    const PairGradients gradients(m->mesh, fields);
    for (int i = 0; i < n; ++i)
      benchmark::DoNotOptimize(
          gradients.descriptor(i, (i + 1) % n, (i + 2) % n, (i + 3) % n).histogram.data());
  }
  set_counters(state, *m);
}

// SRDs alone, from precomputed harmonic fields.
void BM_CyclicSrdsOnly(benchmark::State& state, const BenchMesh* m) {
  const int n = static_cast<int>(state.range(0));
  const std::vector<int> sources = spread_sources(m->mesh, n);
  const GroundedLaplacian poisson(m->L, sources[0]);
  const HarmonicFields fields(poisson, sources);
  for (auto _ : state) {
    const PairGradients gradients(m->mesh, fields);
    for (int i = 0; i < n; ++i)
      benchmark::DoNotOptimize(
          gradients.descriptor(i, (i + 1) % n, (i + 2) % n, (i + 3) % n).histogram.data());
  }
  set_counters(state, *m);
}

void register_all() {
  for (const auto& owned : meshes()) {
    const BenchMesh* m = owned.get();
    if (!m->path.empty())
      benchmark::RegisterBenchmark(("Load/" + m->name).c_str(), BM_Load, m)->Unit(benchmark::kMillisecond);
    benchmark::RegisterBenchmark(("Prepare/" + m->name).c_str(), BM_Prepare, m)->Unit(benchmark::kMillisecond);
    benchmark::RegisterBenchmark(("Laplacian/" + m->name).c_str(), BM_Laplacian, m)->Unit(benchmark::kMillisecond);
    const std::pair<const char*, CholeskyMethod> methods[] = {{"auto", CholeskyMethod::kAuto},
                                                              {"simplicial", CholeskyMethod::kSimplicial},
                                                              {"supernodal", CholeskyMethod::kSupernodal}};
    for (const auto& [label, method] : methods)
      benchmark::RegisterBenchmark(("Factorization_" + std::string(label) + "/" + m->name).c_str(),
                                   BM_Factorization, m, method)->Unit(benchmark::kMillisecond);
    benchmark::RegisterBenchmark(("HarmonicFields/" + m->name).c_str(), BM_HarmonicFields, m)
        ->Arg(5)->Arg(7)->Arg(10)->Unit(benchmark::kMillisecond);
    benchmark::RegisterBenchmark(("HarmonicAndCyclicSrds/" + m->name).c_str(), BM_HarmonicAndCyclicSrds, m)
        ->Arg(5)->Arg(7)->Arg(10)->Unit(benchmark::kMillisecond);
    benchmark::RegisterBenchmark(("CyclicSrdsOnly/" + m->name).c_str(), BM_CyclicSrdsOnly, m)
        ->Arg(5)->Arg(7)->Arg(10)->Unit(benchmark::kMillisecond);
  }
}

}  // namespace
}  // namespace srd

int main(int argc, char** argv) { return srd::bench::run(argc, argv, srd::register_all); }
