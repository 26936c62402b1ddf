#pragma once
// Shared fixtures of the test suites: generated meshes, prepared (normalised, outward) the way
// the pipeline sees them, and the SHREC'07 data when it is present.

#include <filesystem>
#include <fstream>
#include <sstream>
#include <string>
#include <vector>

#include <gtest/gtest.h>

#include <cmath>

#include "core/laplacian.hpp"
#include "core/mesh_check.hpp"
#include "core/shapes.hpp"

namespace srd::testing {

inline Mesh normalised(const Mesh& mesh) { return prepare_mesh(mesh).mesh; }

// A humanoid normalised to area 1, landmarks unchanged (prepare keeps ids of a clean mesh).
inline Humanoid normalised(Humanoid h) {
  h.mesh = normalised(h.mesh);
  return h;
}

// Scaled to total area 1, the way the pipeline sees every mesh (docs/design.md §1); for meshes centred
// already (the icosphere), a scale is all it needs.
inline Mesh unit_area(Mesh mesh) {
  mesh.vertices /= std::sqrt(total_area(mesh));
  return mesh;
}

// The humanoid pose most suites match the rest pose against: shoulders, elbows, hips and knees
// bent by 0.3-0.7 rad, unevenly left and right, and the neck by 0.2.
inline HumanoidPose bent_pose() {
  HumanoidPose p;
  p.left_shoulder = 0.5, p.right_shoulder = -0.3, p.left_elbow = 0.7, p.right_elbow = 0.4;
  p.left_hip = 0.4, p.right_hip = -0.3, p.left_knee = 0.6, p.right_knee = 0.3, p.neck = 0.2;
  return p;
}

struct Operators {
  SparseMatrix L, M;
  explicit Operators(const Mesh& mesh) : L(cotangent_laplacian(mesh)), M(mass_matrix(mesh)) {}
};

inline std::string shrec_mesh(int id) {
  return std::string(SRD_DATA_DIR) + "/shrec07/meshes/" + std::to_string(id) + ".off";
}

// The labelled vertices of SHREC'07 mesh `id` (corrs/N.vts): one file vertex id per label, in
// label order.
inline std::vector<int> shrec_labels(int id) {
  std::ifstream in(std::string(SRD_DATA_DIR) + "/shrec07/corrs/" + std::to_string(id) + ".vts");
  std::vector<int> out;
  for (std::string line; std::getline(in, line);) {
    std::istringstream fields(line);
    int v = 0;
    if (fields >> v) out.push_back(v);
  }
  return out;
}

inline bool have_shrec() { return std::filesystem::exists(shrec_mesh(1)); }

#define SRD_REQUIRE_SHREC()                                                              \
  do {                                                                                   \
    if (!::srd::testing::have_shrec()) GTEST_SKIP() << "SHREC'07 data not found under " \
                                                    << SRD_DATA_DIR;                     \
  } while (0)

}  // namespace srd::testing
