#pragma once
// The features cache of `srd eval retrieval --cache` and `srd eval correspondence --cache`: one
// SHREC'07 mesh's features without dense data, in the store's proto encoding (DIR/<mesh>.pb,
// outside the repository), reused when they were computed with the same parameters.
#include <string>

#include "client/eval/shrec.hpp"
#include "core/features.hpp"

namespace srd::cli {

// From `cache_dir` when it holds them with these parameters, else computed (and written there;
// an empty `cache_dir`: computed, nothing written). `options.dense_data` is ignored (off).
ShapeFeatures cached_mesh_features(int mesh, const eval::ShrecData& data, FeatureOptions options,
                                   const std::string& cache_dir);

}  // namespace srd::cli
