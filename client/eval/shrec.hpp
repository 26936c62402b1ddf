#pragma once
// Readers for the SHREC'07 / BIM benchmark files (../shared/data/shrec07/README.md). The data is
// read in place, never copied into the repository.

#include <string>
#include <utility>
#include <vector>

#include "core/mesh_check.hpp"

namespace srd::eval {

struct ShrecClass {
  int id = 0;            // K in cK.info
  std::string name;
  int first_mesh = 0;    // meshes (K − 1)·20 + 1 … (K − 1)·20 + 20
};
// The 11 classes of the BIM benchmark, human, hand and armadillo first.
const std::vector<ShrecClass>& shrec_classes();
const ShrecClass& shrec_class(const std::string& name);  // throws kInvalidArgument
int shrec_class_of_mesh(int mesh);                       // K

class ShrecData {
 public:
  explicit ShrecData(std::string root);  // the folder holding meshes/, corrs/, bim/; throws kNotFound
  std::string mesh_path(int mesh) const;
  std::vector<int> labels(int mesh) const;               // corrs/N.vts: input vertex id per label
  // The vertices of the prepared mesh `prepared` (read from mesh_path(mesh)) of the given labels
  // in their order, or of every label when `which` is empty. Throws kInvalidArgument for a label
  // the mesh does not have, or one the preparation dropped.
  std::vector<int> label_vertices(int mesh, const PreparedMesh& prepared, const std::vector<int>& which = {}) const;
  std::vector<int> symmetric_label(int class_id) const;  // cK.sym.info: label → its orbit partner
  std::vector<std::pair<int, int>> bim_pairs() const;    // bim/Corr_SHREC.query, (source, target)
  // bim/results/BenchResult_BlendedMap_S_to_T.txt, section Stats: PerSampleErrors and Time (s).
  std::pair<std::vector<double>, double> bim_result(int source, int target) const;
  // The same file's StatsWithFlip section: Flipped (BIM's own verdict).
  bool bim_flipped(int source, int target) const;
  const std::string& root() const { return root_; }

 private:
  std::string root_;
};

}  // namespace srd::eval
