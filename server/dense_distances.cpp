#include "server/dense_distances.hpp"

#include <string>

#include "core/error.hpp"
#include "server/convert.hpp"

namespace srd::server {

DenseDistances::DenseDistances(int capacity) : capacity_(capacity) {
  if (capacity < 0) throw invalid_argument("the dense distance cache must not be negative, got " + std::to_string(capacity));
}

Mesh stored_mesh(const v1::DenseData& dense, const ShapeFeatures& features) {
  const v1::TriangleMesh& t = dense.mesh();
  const int nv = features.num_vertices, nf = features.num_faces;
  if (t.vertices_size() != 3 * nv || t.faces_size() != 3 * nf)
    throw Error(ErrorKind::kInternal, "stored dense data: a mesh of " + std::to_string(t.vertices_size()) +
                                          " coordinates and " + std::to_string(t.faces_size()) +
                                          " face indices for features of " + std::to_string(nv) + " vertices and " +
                                          std::to_string(nf) + " faces");
  Mesh mesh;
  mesh.vertices = Eigen::Map<const Eigen::Matrix<double, Eigen::Dynamic, 3, Eigen::RowMajor>>(t.vertices().data(), nv, 3);
  mesh.faces = Eigen::Map<const Eigen::Matrix<int, Eigen::Dynamic, 3, Eigen::RowMajor>>(t.faces().data(), nf, 3);
  if (nf > 0 && (mesh.faces.minCoeff() < 0 || mesh.faces.maxCoeff() >= nv))
    throw Error(ErrorKind::kInternal, "stored dense data: a face names a vertex out of range");
  return mesh;
}

namespace {

bool same_mesh(const Mesh& a, const Mesh& b) {
  return a.vertices.rows() == b.vertices.rows() && a.faces.rows() == b.faces.rows() && a.vertices == b.vertices &&
         a.faces == b.faces;
}

}  // namespace

void DenseDistances::attach(const std::string& id, const v1::DenseData& dense, ShapeFeatures& features) {
  attach_dense(dense, features);  // the sizes, the distances when stored, the ZoomOut basis
  if (dense.rows() == 0 || features.has_dense_data()) return;
  features.vertex_sparse_distances = *distances(id, stored_mesh(dense, features), features.sparse);
}

std::shared_ptr<const Eigen::MatrixXf> DenseDistances::distances(const std::string& id, const Mesh& mesh,
                                                                 const std::vector<int>& sparse) {
  {
    std::lock_guard lock(mutex_);
    for (auto it = entries_.begin(); it != entries_.end(); ++it)
      if (it->id == id && it->sparse == sparse && same_mesh(it->mesh, mesh)) {
        entries_.splice(entries_.begin(), entries_, it);
        ++hits_;
        return it->distances;
      }
  }
  // Outside the lock: a recomputation is the pipeline's geodesic stage (hundreds of ms).
  auto computed = std::make_shared<const Eigen::MatrixXf>(vertex_sparse_distances(mesh, sparse));
  std::lock_guard lock(mutex_);
  ++recomputed_;
  if (capacity_ == 0) return computed;
  entries_.remove_if([&](const Entry& e) { return e.id == id; });  // a replaced shape's, or a concurrent miss's
  entries_.push_front(Entry{id, mesh, sparse, computed});
  while (static_cast<int>(entries_.size()) > capacity_) entries_.pop_back();
  return computed;
}

int64_t DenseDistances::hits() const {
  std::lock_guard lock(mutex_);
  return hits_;
}

int64_t DenseDistances::recomputed() const {
  std::lock_guard lock(mutex_);
  return recomputed_;
}

}  // namespace srd::server
