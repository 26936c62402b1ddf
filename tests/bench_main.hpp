#pragma once
// The main() of every benchmark program: one core unless SRD_THREADS says otherwise (the targets
// are one-core figures), then Google Benchmark with the program's own registrations.

#include <algorithm>
#include <cstdlib>

#include <benchmark/benchmark.h>
#include <tbb/global_control.h>

namespace srd::bench {

template <class Register>
int run(int argc, char** argv, Register register_all) {
  const char* threads = std::getenv("SRD_THREADS");
  tbb::global_control parallelism(tbb::global_control::max_allowed_parallelism,
                                  threads != nullptr ? std::max(1, std::atoi(threads)) : 1);
  benchmark::Initialize(&argc, argv);
  register_all();
  benchmark::RunSpecifiedBenchmarks();
  benchmark::Shutdown();
  return 0;
}

}  // namespace srd::bench
