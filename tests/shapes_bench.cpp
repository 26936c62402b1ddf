// Benchmarks of the generated shapes (core/shapes.hpp): the humanoid's first call at a level,
// which builds and caches that level's subdivision plan, and each further pose, which only
// applies the cached stencils; the icosphere and the torus beside them.
//
// Floor, measured in the same run on the same output: copying the generated mesh's vertex and
// face arrays, the least that any generator of that mesh must write. Counters: floor_ms (median
// of 5 copies), x_floor (this benchmark's CPU time / floor), vertices. The first-call benchmarks
// are registered first and run once (Iterations(1)): the plan cache lives as long as the
// process, so only the first call at a level is cold (with --benchmark_repetitions the later
// repetitions are warm). Measured on the 2-core build machine, load ~25 (CPU time): level 3
// first call 7.3 ms, next pose 0.36 ms (12× the floor); level 4 27.9 ms and 1.6 ms (14×); wall
// time there was 3-4× the CPU time. Not part of ctest; run `build/tests/shapes_bench`.

#include <algorithm>
#include <ctime>
#include <vector>

#include <benchmark/benchmark.h>

#include "core/shapes.hpp"
#include "tests/bench_main.hpp"

namespace srd {
namespace {

// Process CPU time, like Google Benchmark's CPU column that x_floor divides.
double cpu_ms() { return 1e3 * static_cast<double>(std::clock()) / CLOCKS_PER_SEC; }

double copy_floor_ms(const Mesh& mesh) {
  std::vector<double> times;
  for (int i = 0; i < 5; ++i) {
    const double start = cpu_ms();
    Mesh copy = mesh;
    benchmark::DoNotOptimize(copy.vertices.data());
    benchmark::DoNotOptimize(copy.faces.data());
    times.push_back(cpu_ms() - start);
  }
  std::nth_element(times.begin(), times.begin() + 2, times.end());
  return times[2];
}

void set_counters(benchmark::State& state, const Mesh& mesh) {
  const double floor_ms = copy_floor_ms(mesh);
  state.counters["vertices"] = mesh.num_vertices();
  state.counters["floor_ms"] = floor_ms;
  state.counters["x_floor"] = benchmark::Counter(1e-3 * floor_ms * static_cast<double>(state.iterations()),
                                                 benchmark::Counter::kIsRate | benchmark::Counter::kInvert);
}

// Bends of 20-60° at every joint, as the matching tests use.
constexpr HumanoidPose kBent = {.left_shoulder = 0.87, .right_shoulder = -0.70, .left_elbow = 1.05,
                                .right_elbow = 0.79, .left_hip = 0.87, .right_hip = -0.70,
                                .left_knee = 1.05, .right_knee = 0.79, .neck = 0.35};

void BM_HumanoidFirstCall(benchmark::State& state) {
  const int level = static_cast<int>(state.range(0));
  Humanoid h;
  for (auto _ : state) h = humanoid({.subdivisions = level, .pose = {}});
  set_counters(state, h.mesh);
}

void BM_HumanoidPose(benchmark::State& state) {
  const int level = static_cast<int>(state.range(0));
  Humanoid h = humanoid({.subdivisions = level, .pose = {}});  // the plan is cached from here on
  for (auto _ : state) h = humanoid({.subdivisions = level, .pose = kBent});
  set_counters(state, h.mesh);
}

void BM_Icosphere(benchmark::State& state) {
  Mesh mesh;
  for (auto _ : state) mesh = icosphere(static_cast<int>(state.range(0)));
  set_counters(state, mesh);
}

void BM_Torus(benchmark::State& state) {
  Mesh mesh;
  for (auto _ : state) mesh = torus(static_cast<int>(state.range(0)), static_cast<int>(state.range(0)) / 2);
  set_counters(state, mesh);
}

void register_all() {
  benchmark::RegisterBenchmark("HumanoidFirstCall", BM_HumanoidFirstCall)
      ->Arg(3)->Arg(4)->Iterations(1)->Unit(benchmark::kMillisecond);
  benchmark::RegisterBenchmark("HumanoidPose", BM_HumanoidPose)->Arg(3)->Arg(4)->Unit(benchmark::kMillisecond);
  benchmark::RegisterBenchmark("Icosphere", BM_Icosphere)->Arg(4)->Arg(5)->Unit(benchmark::kMillisecond);
  benchmark::RegisterBenchmark("Torus", BM_Torus)->Arg(200)->Arg(400)->Unit(benchmark::kMillisecond);
}

}  // namespace
}  // namespace srd

int main(int argc, char** argv) { return srd::bench::run(argc, argv, srd::register_all); }
