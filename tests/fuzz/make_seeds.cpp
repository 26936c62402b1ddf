// fuzz_seeds OUT_DIR [SHREC07_MESH_DIR]: writes the seed corpora of the fuzz targets, made at
// run time and never committed (.ci/fuzz calls it):
//   OUT_DIR/mesh_off, mesh_obj, mesh_ply   generated shapes (small levels) and, when the SHREC'07
//                                          folder is given and exists, connected pieces of a few
//                                          hundred faces cut from three of its meshes; PLY as
//                                          ascii, binary little- and big-endian
//   OUT_DIR/features                       ShapeRecords of generated shapes (fuzz_features)
//   OUT_DIR/requests                       Ingest / Match / Retrieve requests (fuzz_requests)
// Each seed of features/ and requests/ starts with the byte the target reads first.

#include <array>
#include <bit>
#include <cstdint>
#include <cstdio>
#include <deque>
#include <filesystem>
#include <fstream>
#include <sstream>
#include <string>
#include <vector>

#include "core/error.hpp"
#include "core/features.hpp"
#include "core/mesh_check.hpp"
#include "core/mesh_io.hpp"
#include "core/shapes.hpp"
#include "server/convert.hpp"
#include "srd/v1/srd.pb.h"
#include "tests/fuzz/fuzz_options.hpp"

namespace fs = std::filesystem;
using srd::Mesh;

namespace {

void write(const fs::path& path, const std::string& bytes) {
  std::ofstream out(path, std::ios::binary);
  out.write(bytes.data(), static_cast<std::streamsize>(bytes.size()));
  if (!out) throw std::runtime_error("cannot write " + path.string());
}

std::string off_text(const Mesh& m) {
  std::ostringstream s;
  s.precision(9);
  s << "OFF\n" << m.num_vertices() << ' ' << m.num_faces() << " 0\n";
  for (int i = 0; i < m.num_vertices(); ++i)
    s << m.vertices(i, 0) << ' ' << m.vertices(i, 1) << ' ' << m.vertices(i, 2) << '\n';
  for (int i = 0; i < m.num_faces(); ++i) s << "3 " << m.faces(i, 0) << ' ' << m.faces(i, 1) << ' ' << m.faces(i, 2) << '\n';
  return s.str();
}

std::string obj_text(const Mesh& m) {
  std::ostringstream s;
  s.precision(9);
  s << "# fuzz seed\n";
  for (int i = 0; i < m.num_vertices(); ++i)
    s << "v " << m.vertices(i, 0) << ' ' << m.vertices(i, 1) << ' ' << m.vertices(i, 2) << '\n';
  for (int i = 0; i < m.num_faces(); ++i)  // 1-based, every other face with the v/vt/vn form
    if (i % 2) s << "f " << m.faces(i, 0) + 1 << ' ' << m.faces(i, 1) + 1 << ' ' << m.faces(i, 2) + 1 << '\n';
    else s << "f " << m.faces(i, 0) + 1 << "//1 " << m.faces(i, 1) + 1 << "//1 " << m.faces(i, 2) + 1 << "//1\n";
  return s.str();
}

std::string ply_ascii(const Mesh& m) {
  std::ostringstream s;
  s.precision(9);
  s << "ply\nformat ascii 1.0\nelement vertex " << m.num_vertices()
    << "\nproperty float x\nproperty float y\nproperty float z\nelement face " << m.num_faces()
    << "\nproperty list uchar int vertex_indices\nend_header\n";
  for (int i = 0; i < m.num_vertices(); ++i)
    s << m.vertices(i, 0) << ' ' << m.vertices(i, 1) << ' ' << m.vertices(i, 2) << '\n';
  for (int i = 0; i < m.num_faces(); ++i) s << "3 " << m.faces(i, 0) << ' ' << m.faces(i, 1) << ' ' << m.faces(i, 2) << '\n';
  return s.str();
}

template <class T>
void put_big_endian(std::string& out, T value) {
  auto bits = std::bit_cast<std::array<char, sizeof(T)>>(value);
  for (int i = static_cast<int>(sizeof(T)) - 1; i >= 0; --i) out.push_back(bits[i]);
}

std::string ply_big_endian(const Mesh& m) {
  std::string s = "ply\nformat binary_big_endian 1.0\nelement vertex " + std::to_string(m.num_vertices()) +
                  "\nproperty float x\nproperty float y\nproperty float z\nelement face " +
                  std::to_string(m.num_faces()) + "\nproperty list uchar int vertex_indices\nend_header\n";
  for (int i = 0; i < m.num_vertices(); ++i)
    for (int j = 0; j < 3; ++j) put_big_endian(s, static_cast<float>(m.vertices(i, j)));
  for (int i = 0; i < m.num_faces(); ++i) {
    s.push_back(3);
    for (int j = 0; j < 3; ++j) put_big_endian(s, static_cast<int32_t>(m.faces(i, j)));
  }
  return s;
}

// The edge-connected piece of about `faces` faces grown from face 0 (breadth first over shared
// vertices), its vertices renumbered.
Mesh piece(const Mesh& m, int faces) {
  std::vector<std::vector<int>> faces_of(m.num_vertices());
  for (int f = 0; f < m.num_faces(); ++f)
    for (int j = 0; j < 3; ++j) faces_of[m.faces(f, j)].push_back(f);
  std::vector<char> taken(m.num_faces(), 0);
  std::vector<int> kept;
  std::deque<int> queue{0};
  taken[0] = 1;
  while (!queue.empty() && static_cast<int>(kept.size()) < faces) {
    const int f = queue.front();
    queue.pop_front();
    kept.push_back(f);
    for (int j = 0; j < 3; ++j)
      for (int g : faces_of[m.faces(f, j)])
        if (!taken[g]) taken[g] = 1, queue.push_back(g);
  }
  std::vector<int> id(m.num_vertices(), -1);
  Mesh out;
  out.faces.resize(static_cast<Eigen::Index>(kept.size()), 3);
  std::vector<int> order;
  for (size_t i = 0; i < kept.size(); ++i)
    for (int j = 0; j < 3; ++j) {
      int& v = id[m.faces(kept[i], j)];
      if (v < 0) v = static_cast<int>(order.size()), order.push_back(m.faces(kept[i], j));
      out.faces(static_cast<Eigen::Index>(i), j) = v;
    }
  out.vertices.resize(static_cast<Eigen::Index>(order.size()), 3);
  for (size_t i = 0; i < order.size(); ++i) out.vertices.row(static_cast<Eigen::Index>(i)) = m.vertices.row(order[i]);
  return out;
}

std::string with_selector(uint8_t selector, const google::protobuf::Message& message) {
  return std::string(1, static_cast<char>(selector)) + message.SerializeAsString();
}

}  // namespace

int main(int argc, char** argv) {
  if (argc < 2) {
    std::fprintf(stderr, "usage: fuzz_seeds OUT_DIR [SHREC07_MESH_DIR]\n");
    return 2;
  }
  const fs::path out = argv[1];
  for (const char* d : {"mesh_off", "mesh_obj", "mesh_ply", "features", "requests"}) fs::create_directories(out / d);

  std::vector<std::pair<std::string, Mesh>> meshes = {
      {"icosphere1", srd::icosphere(1)},
      {"torus", srd::torus(12, 6)},
      {"patch", srd::plane_patch(4)},
      {"humanoid1", srd::humanoid({.subdivisions = 1, .pose = {}, .left_arm_scale = 1.3}).mesh}};
  int shrec = 0;
  if (argc > 2 && fs::is_directory(argv[2])) {
    for (const char* model : {"1", "181", "281"}) {
      const fs::path file = fs::path(argv[2]) / (std::string(model) + ".off");
      if (!fs::exists(file)) continue;
      meshes.push_back({std::string("shrec") + model, piece(srd::read_mesh(file.string()), 300)});
      ++shrec;
    }
  }
  for (const auto& [name, m] : meshes) {
    write(out / "mesh_off" / (name + ".off"), off_text(m));
    write(out / "mesh_obj" / (name + ".obj"), obj_text(m));
    write(out / "mesh_ply" / (name + "-ascii.ply"), ply_ascii(m));
    write(out / "mesh_ply" / (name + "-le.ply"), srd::ply_bytes(m));
    write(out / "mesh_ply" / (name + "-be.ply"), ply_big_endian(m));
  }

  // Features of generated shapes with the options of fuzz_features' valid shape.
  const srd::FeatureOptions options = srd::fuzz::feature_options();
  const srd::Humanoid rest = srd::humanoid({.subdivisions = 1, .pose = {}, .left_arm_scale = 1.3});
  const srd::Humanoid posed = srd::humanoid(
      {.subdivisions = 1, .pose = {0.6, -0.4, 0.8, 0.5, 0.5, -0.3, 0.7, 0.2, 0.2}, .left_arm_scale = 1.3});
  const std::pair<std::string, Mesh> feature_shapes[] = {
      {"posed", posed.mesh}, {"mirror", srd::mirrored(rest).mesh}, {"sphere", srd::icosphere(2)}};
  int selector = 0;
  for (const auto& [name, m] : feature_shapes) {
    srd::v1::ShapeRecord record;
    record.mutable_summary()->set_id(name);
    *record.mutable_features() = srd::server::to_proto(srd::compute_features(srd::prepare_mesh(m), options));
    for (int s = 0; s < 3; ++s, ++selector)  // paper, exhaustive, partial (fuzz_features' byte % 3)
      write(out / "features" / (name + "-" + std::to_string(s)), with_selector(static_cast<uint8_t>(selector), record));
  }

  // Requests: 0 Ingest, 1 Match, 2 Retrieve (fuzz_requests' first byte % 3).
  const Mesh small = meshes.back().second;  // a SHREC'07 piece when there is one
  {
    srd::v1::IngestRequest r;
    r.set_id("ingest-arrays");
    *r.mutable_mesh()->mutable_triangles() = srd::server::to_proto(srd::icosphere(2));
    write(out / "requests" / "ingest-arrays", with_selector(0, r));
    r.set_id("ingest-off");
    r.mutable_mesh()->mutable_file()->set_data(off_text(small));
    r.mutable_mesh()->mutable_file()->set_format(srd::v1::MESH_FORMAT_OFF);
    write(out / "requests" / "ingest-off", with_selector(0, r));
    r.set_id("ingest-ply");
    r.mutable_mesh()->mutable_file()->set_data(srd::ply_bytes(srd::torus(12, 6)));
    r.mutable_mesh()->mutable_file()->set_format(srd::v1::MESH_FORMAT_PLY);
    write(out / "requests" / "ingest-ply", with_selector(0, r));
    r.set_id("a");
    r.set_skip_existing(true);
    write(out / "requests" / "ingest-existing", with_selector(0, r));
  }
  {
    srd::v1::MatchRequest r;
    r.mutable_source()->set_id("a");
    r.mutable_target()->set_id("b");
    write(out / "requests" / "match-ids", with_selector(1, r));
    r.set_method(srd::v1::MATCH_METHOD_PARTIAL);
    r.set_chirality(srd::v1::CHIRALITY_ANY);
    write(out / "requests" / "match-partial", with_selector(1, r));
    r.set_method(srd::v1::MATCH_METHOD_EXHAUSTIVE);
    r.set_dense(true);
    r.add_consensus_ids("c");
    write(out / "requests" / "match-dense-consensus", with_selector(1, r));
    srd::v1::MatchRequest inline_mesh;
    *inline_mesh.mutable_source()->mutable_mesh()->mutable_triangles() = srd::server::to_proto(rest.mesh);
    inline_mesh.mutable_target()->set_id("c");
    inline_mesh.set_chirality(srd::v1::CHIRALITY_MIRROR);
    write(out / "requests" / "match-inline", with_selector(1, inline_mesh));
  }
  {
    srd::v1::RetrieveRequest r;
    r.mutable_query()->set_id("a");
    r.set_k(2);
    write(out / "requests" / "retrieve-id", with_selector(2, r));
    r.set_chirality(srd::v1::CHIRALITY_ANY);
    r.set_rerank(3);
    r.set_rerank_distortion_weight(1.0);
    write(out / "requests" / "retrieve-any", with_selector(2, r));
    r.mutable_query()->mutable_mesh()->mutable_file()->set_data(off_text(small));
    r.mutable_query()->mutable_mesh()->mutable_file()->set_format(srd::v1::MESH_FORMAT_OFF);
    write(out / "requests" / "retrieve-inline", with_selector(2, r));
  }
  std::printf("fuzz_seeds: %zu meshes (%d SHREC'07 pieces), features and request seeds in %s\n",
              meshes.size(), shrec, out.string().c_str());
  return 0;
}
