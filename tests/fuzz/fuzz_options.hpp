#pragma once
// The feature options of fuzz_features' valid shape and of its seed records (fuzz_seeds): equal
// parameters, so a mutated record reaches the matcher past its compatibility check; 30 sparse and
// at most 8 extreme points keep a record near 15 KB and a match fast under the sanitizers.

#include "core/features.hpp"

namespace srd::fuzz {

inline FeatureOptions feature_options() {
  FeatureOptions options;
  options.dense_data = false;
  options.sampling.target_sparse_points = 30;
  options.sampling.max_extreme_points = 8;
  return options;
}

}  // namespace srd::fuzz
