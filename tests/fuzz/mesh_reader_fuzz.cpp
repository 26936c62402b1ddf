// libFuzzer target: a mesh file's bytes through the reader the server uses (read_mesh_bytes),
// then the mesh checks (prepare_mesh). srd::Error is the expected answer to bad bytes; anything
// else — another exception, a sanitizer report, a broken promise of the reader — is a bug.
// Built three times (fuzz_mesh_off, _obj, _ply), the format fixed by SRD_FUZZ_FORMAT.

#include <cmath>
#include <cstddef>
#include <cstdint>
#include <cstdio>
#include <cstdlib>
#include <string_view>

#include "core/error.hpp"
#include "core/mesh_check.hpp"
#include "core/mesh_io.hpp"

namespace {

// SRD_FUZZ_FORMAT is the target's format as a bare word: off, obj or ply.
#define SRD_FUZZ_STRING2(x) #x
#define SRD_FUZZ_STRING(x) SRD_FUZZ_STRING2(x)
constexpr srd::MeshFormat format_named(std::string_view name) {
  return name.ends_with("obj") ? srd::MeshFormat::kObj
         : name.ends_with("ply") ? srd::MeshFormat::kPly
                                 : srd::MeshFormat::kOff;
}
constexpr srd::MeshFormat kFormat = format_named(SRD_FUZZ_STRING(SRD_FUZZ_FORMAT));

void require(bool condition, const char* what) {
  if (condition) return;
  std::fprintf(stderr, "fuzz_mesh: broken invariant: %s\n", what);
  std::abort();
}

// What the readers promise (core/mesh_io.hpp): ids in range, finite coordinates, one input face
// per triangle; and prepare_mesh its maps (core/mesh_check.hpp).
void check(const srd::MeshFile& file) {
  const srd::Mesh& m = file.mesh;
  require(static_cast<int>(file.input_face.size()) == m.num_faces(), "input_face has one entry per triangle");
  require(m.faces.size() == 0 || (m.faces.minCoeff() >= 0 && m.faces.maxCoeff() < m.num_vertices()),
          "face indices in range");
  require(m.vertices.allFinite(), "finite coordinates");
}

void check(const srd::PreparedMesh& p) {
  require(p.mesh.num_faces() > 0, "a prepared mesh has faces");
  require(static_cast<int>(p.input_vertex.size()) == p.mesh.num_vertices(), "input_vertex size");
  require(static_cast<int>(p.input_face.size()) == p.mesh.num_faces(), "input_face size");
  require(p.mesh.faces.minCoeff() >= 0 && p.mesh.faces.maxCoeff() < p.mesh.num_vertices(),
          "prepared face indices in range");
  require(p.mesh.vertices.allFinite(), "prepared coordinates finite");
}

}  // namespace

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  const std::string_view bytes(reinterpret_cast<const char*>(data), size);
  srd::MeshFile file;
  try {
    file = srd::read_mesh_bytes(bytes, kFormat, "fuzz");
  } catch (const srd::Error&) {
    return 0;
  }
  check(file);
  try {
    check(srd::prepare_mesh(file.mesh));
  } catch (const srd::Error&) {
  }
  return 0;
}
