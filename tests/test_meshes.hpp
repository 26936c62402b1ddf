#pragma once
// Shared fixtures of the test suites: generated meshes, prepared (normalised, outward) the way
// the pipeline sees them, and the SHREC'07 data when it is present.

#include <filesystem>
#include <string>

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

// Scaled to total area 1, the way the pipeline sees every mesh (DESIGN §1); for meshes centred
// already (the icosphere), a scale is all it needs.
inline Mesh unit_area(Mesh mesh) {
  mesh.vertices /= std::sqrt(total_area(mesh));
  return mesh;
}

struct Operators {
  SparseMatrix L, M;
  explicit Operators(const Mesh& mesh) : L(cotangent_laplacian(mesh)), M(mass_matrix(mesh)) {}
};

inline std::string shrec_mesh(int id) {
  return std::string(SRD_DATA_DIR) + "/shrec07/meshes/" + std::to_string(id) + ".off";
}

inline bool have_shrec() { return std::filesystem::exists(shrec_mesh(1)); }

#define SRD_REQUIRE_SHREC()                                                              \
  do {                                                                                   \
    if (!::srd::testing::have_shrec()) GTEST_SKIP() << "SHREC'07 data not found under " \
                                                    << SRD_DATA_DIR;                     \
  } while (0)

}  // namespace srd::testing
