#include "client/eval_feature_cache.hpp"

#include <filesystem>
#include <fstream>

#include "core/error.hpp"
#include "core/mesh_check.hpp"
#include "core/mesh_io.hpp"
#include "server/convert.hpp"
#include "srd/v1/srd.pb.h"

namespace srd::cli {

ShapeFeatures cached_mesh_features(int mesh, const eval::ShrecData& data, FeatureOptions options,
                                   const std::string& cache_dir) {
  options.dense_data = false;
  const FeatureParameters parameters = feature_parameters(options);
  const std::string path = cache_dir.empty() ? "" : cache_dir + "/" + std::to_string(mesh) + ".pb";
  if (!path.empty()) {
    std::ifstream in(path, std::ios::binary);
    v1::ShapeFeatures proto;
    if (in && proto.ParseFromIstream(&in)) {
      ShapeFeatures f = server::from_proto(proto);
      if (f.parameters == parameters) return f;
    }
  }
  ShapeFeatures f = compute_features(prepare_mesh(read_mesh(data.mesh_path(mesh))), options);
  if (!path.empty()) {
    std::filesystem::create_directories(cache_dir);
    std::ofstream out(path + ".tmp", std::ios::binary);
    if (!server::to_proto(f).SerializeToOstream(&out)) throw Error(ErrorKind::kInternal, "cannot write " + path);
    out.close();
    std::filesystem::rename(path + ".tmp", path);
  }
  return f;
}

}  // namespace srd::cli
