// Mesh files (core/mesh_io.hpp): the three readers, their messages, and the PLY writer.

#include "core/mesh_io.hpp"

#include <algorithm>
#include <array>
#include <bit>
#include <chrono>
#include <cstdint>
#include <cstdlib>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <functional>
#include <iostream>
#include <iterator>
#include <limits>
#include <random>
#include <string>
#include <vector>

#include <gtest/gtest.h>

#include "core/error.hpp"

namespace srd {
namespace {

namespace fs = std::filesystem;

// A fresh directory per test under the system temp dir, removed afterwards: the malformed
// files are written by the tests, never kept in the repository.
class TempDir {
 public:
  TempDir() {
    std::string pattern = (fs::temp_directory_path() / "srd_mesh_io_XXXXXX").string();
    if (mkdtemp(pattern.data()) == nullptr) throw std::runtime_error("mkdtemp failed");
    path_ = pattern;
  }
  ~TempDir() { fs::remove_all(path_); }
  TempDir(const TempDir&) = delete;
  TempDir& operator=(const TempDir&) = delete;

  std::string write(const std::string& name, const std::string& bytes) const {
    const std::string path = (path_ / name).string();
    std::ofstream(path, std::ios::binary) << bytes;
    return path;
  }
  std::string path(const std::string& name) const { return (path_ / name).string(); }

 private:
  fs::path path_;
};

// Bytes of a binary PLY body in either byte order.
class Bytes {
 public:
  explicit Bytes(bool big_endian) : big_endian_(big_endian) {}

  template <class T>
  Bytes& put(T value) {
    char buffer[sizeof(T)];
    std::memcpy(buffer, &value, sizeof(T));
    const bool native_big = std::endian::native == std::endian::big;
    if (big_endian_ != native_big) std::reverse(buffer, buffer + sizeof(T));
    bytes_.append(buffer, sizeof(T));
    return *this;
  }
  Bytes& raw(const std::string& text) {
    bytes_ += text;
    return *this;
  }
  const std::string& str() const { return bytes_; }

 private:
  bool big_endian_;
  std::string bytes_;
};

// Expects `call` to throw srd::Error of `kind` whose message contains `substring`.
void expect_error(const std::function<void()>& call, ErrorKind kind, const std::string& substring) {
  try {
    call();
    ADD_FAILURE() << "no error thrown, expected one containing \"" << substring << "\"";
  } catch (const Error& e) {
    EXPECT_EQ(e.kind(), kind) << e.what();
    EXPECT_NE(std::string(e.what()).find(substring), std::string::npos)
        << "message \"" << e.what() << "\" lacks \"" << substring << "\"";
  }
}

// The unit square as two triangles: lines 1 OFF, 2 counts, 3–6 vertices, 7–8 faces.
const std::string kSquareVertices = "OFF\n4 2 0\n0 0 0\n1 0 0\n1 1 0\n0 1 0\n";

const std::string kPlyVertexHeader =
    "element vertex 4\nproperty float x\nproperty float y\nproperty float z\n";
const std::string kPlyFaceHeader = "element face 2\nproperty list uchar int vertex_indices\n";

// Binary little-endian PLY of the unit square with `face1` as the second face's indices and
// `y1` as vertex 1's y; `cut` bytes removed from the end.
// The format, the vertex count and the last vertex's position, every triangle and its file face.
void expect_mesh_file(const MeshFile& file, MeshFormat format, int num_vertices, const Eigen::RowVector3d& last_vertex,
                      const std::vector<std::array<int, 3>>& faces, const std::vector<int>& input_face) {
  EXPECT_EQ(file.format, format);
  ASSERT_EQ(file.mesh.num_vertices(), num_vertices);
  EXPECT_EQ(file.mesh.vertices.row(num_vertices - 1), last_vertex);
  ASSERT_EQ(file.mesh.num_faces(), static_cast<int>(faces.size()));
  for (int f = 0; f < file.mesh.num_faces(); ++f)
    EXPECT_EQ(file.mesh.faces.row(f), Eigen::RowVector3i(faces[f][0], faces[f][1], faces[f][2])) << "face " << f;
  EXPECT_EQ(file.input_face, input_face);
}

std::string binary_square(int face1_last, float y1, size_t cut) {
  Bytes body(false);
  body.raw("ply\nformat binary_little_endian 1.0\n" + kPlyVertexHeader + kPlyFaceHeader +
           "end_header\n");
  const float xyz[4][3] = {{0, 0, 0}, {1, y1, 0}, {1, 1, 0}, {0, 1, 0}};
  for (const auto& v : xyz) body.put(v[0]).put(v[1]).put(v[2]);
  body.put<std::uint8_t>(3).put<std::int32_t>(0).put<std::int32_t>(1).put<std::int32_t>(2);
  body.put<std::uint8_t>(3).put<std::int32_t>(0).put<std::int32_t>(2).put<std::int32_t>(face1_last);
  std::string bytes = body.str();
  bytes.resize(bytes.size() - cut);
  return bytes;
}

struct MalformedCase {
  std::string file;
  std::string bytes;
  std::string message;  // expected substring, starting with the file name and location
};

std::vector<MalformedCase> malformed_cases() {
  const std::string ply_ascii = "ply\nformat ascii 1.0\n";
  const std::string triangle_obj = "v 0 0 0\nv 1 0 0\nv 0 1 0\n";
  return {
      // OFF
      {"truncated_vertices.off", "OFF\n4 2 0\n0 0 0\n1 0 0\n",
       "truncated_vertices.off: file truncated in vertex 2 of 4"},
      {"truncated_faces.off", kSquareVertices + "3 0 1 2\n",
       "truncated_faces.off: file truncated in face 1 of 2"},
      {"bad_header.off", "OFX\n4 2 0\n", "bad_header.off:1: expected 'OFF' header, found 'OFX'"},
      {"no_header.off", "4 2 0\n0 0 0\n", "no_header.off:1: expected 'OFF' header, found '4'"},
      {"index_range.off", kSquareVertices + "3 0 1 9\n3 0 2 3\n",
       "index_range.off:7: face 0 has vertex index 9, mesh has 4 vertices"},
      {"negative_index.off", kSquareVertices + "3 0 1 2\n3 0 -1 3\n",
       "negative_index.off:8: face 1 has vertex index -1, mesh has 4 vertices"},
      {"nan.off", "OFF\n4 2 0\n0 0 0\nnan 0 0\n1 1 0\n0 1 0\n3 0 1 2\n3 0 2 3\n",
       "nan.off:4: vertex 1 has a non-finite coordinate"},
      {"inf.off", "OFF\n4 2 0\n0 0 0\n1 0 0\n1 -inf 0\n0 1 0\n3 0 1 2\n3 0 2 3\n",
       "inf.off:5: vertex 2 has a non-finite coordinate"},
      {"overflow.off", "OFF\n4 2 0\n0 0 0\n1 0 0\n1 1 0\n0 1e400 0\n3 0 1 2\n3 0 2 3\n",
       "overflow.off:6: vertex 3 has a non-finite coordinate"},
      {"few_indices.off", kSquareVertices + "3 0 1\n3 0 2 3\n",
       "few_indices.off:7: face 0 lists 2 of its 3 vertex indices"},
      {"two_vertex_face.off", kSquareVertices + "2 0 1\n3 0 2 3\n",
       "two_vertex_face.off:7: face 0 has 2 vertices, needs at least 3"},
      {"non_numeric.off", "OFF\n4 2 0\n0 abc 0\n", "non_numeric.off:3: vertex 0: bad coordinate 'abc'"},
      {"float_index.off", kSquareVertices + "3 0 1 2.0\n", "float_index.off:7: face 0: bad vertex index '2.0'"},
      {"few_coordinates.off", "OFF\n4 2 0\n0 0\n", "few_coordinates.off:3: vertex 0 has 2 coordinates, needs 3"},
      {"missing_counts.off", "OFF\n# nothing follows\n\n",
       "missing_counts.off: file ends before the vertex and face counts"},
      {"missing_face_count.off", "OFF\n4\n", "missing_face_count.off:2: missing face count"},
      {"bad_count.off", "OFF\nfour 2 0\n", "bad_count.off:2: bad vertex count 'four'"},
      {"negative_count.off", "OFF -4 2 0\n", "negative_count.off:1: negative vertex count -4"},
      {"four_d.off", "4OFF\n4 2 0\n", "four_d.off:1: '4OFF' is not supported: only 3D OFF files are read"},
      {"binary.off", "OFF BINARY\n", "binary.off:1: binary OFF is not supported"},
      {"empty.off", "", "empty.off: empty file, expected an 'OFF' header"},
      // PLY
      {"not_ply.ply", "plx\nformat ascii 1.0\n", "not_ply.ply:1: not a PLY file: the first line must be 'ply'"},
      {"unknown_format.ply", "ply\nformat binary_middle_endian 1.0\nend_header\n",
       "unknown_format.ply:2: unknown format 'binary_middle_endian'"},
      {"no_format.ply", "ply\n" + kPlyVertexHeader + "end_header\n", "no_format.ply:6: header has no 'format' line"},
      {"no_end_header.ply", ply_ascii + kPlyVertexHeader, "no_end_header.ply: header has no 'end_header' line"},
      {"no_vertex.ply", ply_ascii + kPlyFaceHeader + "end_header\n3 0 1 2\n", "no_vertex.ply: no 'vertex' element"},
      {"no_z.ply", ply_ascii + "element vertex 1\nproperty float x\nproperty float y\nend_header\n0 0\n",
       "no_z.ply: vertex element has no 'z' property"},
      {"unknown_type.ply", ply_ascii + "element vertex 1\nproperty real x\n",
       "unknown_type.ply:4: unknown property type 'real'"},
      {"float_count.ply",
       ply_ascii + kPlyVertexHeader + "element face 2\nproperty list float int vertex_indices\n",
       "float_count.ply:8: list count type float of 'vertex_indices' is not an integer type"},
      {"float_indices.ply",
       ply_ascii + kPlyVertexHeader + "element face 2\nproperty list uchar float vertex_indices\nend_header\n",
       "float_indices.ply: face property 'vertex_indices' has a non-integer item type"},
      {"no_indices.ply", ply_ascii + kPlyVertexHeader + "element face 2\nproperty list uchar int verts\nend_header\n",
       "no_indices.ply: face element has no 'vertex_indices' list"},
      {"property_first.ply", ply_ascii + "property float x\n", "property_first.ply:3: property line before any element"},
      {"bad_element_count.ply", ply_ascii + "element vertex many\n",
       "bad_element_count.ply:3: bad element count 'many'"},
      {"ascii_bad_token.ply",
       ply_ascii + kPlyVertexHeader + kPlyFaceHeader + "end_header\n0 0 0\n1 zero 0\n",
       "ascii_bad_token.ply:11: vertex 1: bad value 'zero'"},
      {"ascii_truncated.ply", ply_ascii + kPlyVertexHeader + kPlyFaceHeader +
                                  "end_header\n0 0 0\n1 0 0\n1 1 0\n0 1 0\n3 0 1 2\n3 0 2\n",
       "ascii_truncated.ply: file truncated in face 1 of 2"},
      {"ascii_index_range.ply", ply_ascii + kPlyVertexHeader + kPlyFaceHeader +
                                    "end_header\n0 0 0\n1 0 0\n1 1 0\n0 1 0\n3 0 1 2\n3 0 2 4\n",
       "ascii_index_range.ply:15: face 1 has vertex index 4, mesh has 4 vertices"},
      {"truncated.ply", binary_square(3, 0, 2), "truncated.ply: file truncated in face 1 of 2"},
      {"truncated_vertex.ply", binary_square(3, 0, 26 + 6),
       "truncated_vertex.ply: file truncated in vertex 3 of 4"},
      {"binary_index_range.ply", binary_square(7, 0, 0),
       "binary_index_range.ply: face 1 has vertex index 7, mesh has 4 vertices"},
      {"binary_negative_index.ply", binary_square(-2, 0, 0),
       "binary_negative_index.ply: face 1 has vertex index -2, mesh has 4 vertices"},
      {"binary_nan.ply", binary_square(3, std::numeric_limits<float>::quiet_NaN(), 0),
       "binary_nan.ply: vertex 1 has a non-finite coordinate"},
      // OBJ
      {"zero_index.obj", triangle_obj + "f 0 1 2\n",
       "zero_index.obj:4: face 0 has vertex index 0 (OBJ indices start at 1)"},
      {"bad_token.obj", triangle_obj + "f 1 2 x\n", "bad_token.obj:4: face 0: bad vertex index 'x'"},
      {"obj_range.obj", triangle_obj + "f 1 2 3\nf 1 2 7\n",
       "obj_range.obj:5: face 1 has vertex index 7, mesh has 3 vertices"},
      {"obj_relative.obj", triangle_obj + "f -1 -2 -5\n",
       "obj_relative.obj:4: face 0 has vertex index -5, only 3 vertices precede it"},
      {"obj_bad_coordinate.obj", "v 0 0 0\nv 1 2 zz\n", "obj_bad_coordinate.obj:2: vertex 1: bad coordinate 'zz'"},
      {"obj_nan.obj", "v 0 0 0\n# comment\nv NaN 2 3\n", "obj_nan.obj:3: vertex 1 has a non-finite coordinate"},
      {"obj_short_face.obj", triangle_obj + "f 1 2\n", "obj_short_face.obj:4: face 0 has 2 vertices, needs at least 3"},
  };
}

TEST(MeshIo, MalformedFilesAreRejectedWithFileAndLocation) {
  const TempDir dir;
  const std::vector<MalformedCase> cases = malformed_cases();
  ASSERT_GE(cases.size(), 15u);
  for (const MalformedCase& c : cases) {
    SCOPED_TRACE(c.file);
    const std::string path = dir.write(c.file, c.bytes);
    expect_error([&] { read_mesh_file(path); }, ErrorKind::kInvalidArgument, c.message);
  }
}

TEST(MeshIo, MissingFileIsNotFound) {
  const TempDir dir;
  expect_error([&] { read_mesh_file(dir.path("absent.off")); }, ErrorKind::kNotFound, "absent.off: cannot open");
  fs::create_directory(dir.path("folder.ply"));
  expect_error([&] { read_mesh_file(dir.path("folder.ply")); }, ErrorKind::kNotFound,
               "folder.ply: is a directory, not a mesh file");
}

TEST(MeshIo, ByteOrderMarkAndPointCloudsAreAccepted) {
  const MeshFile off = read_mesh_bytes("\xEF\xBB\xBFOFF\n3 1 0\n0 0 0\n1 0 0\n0 1 0\n3 0 1 2\n",
                                       MeshFormat::kOff, "bom.off");
  EXPECT_EQ(off.mesh.num_faces(), 1);
  // A PLY without a face element is a valid file (a point cloud); prepare_mesh rejects it.
  const MeshFile cloud = read_mesh_bytes(
      "ply\nformat ascii 1.0\nelement vertex 2\nproperty float x\nproperty float y\n"
      "property float z\nend_header\n1 2 3\n4 5 6\n",
      MeshFormat::kPly, "cloud.ply");
  EXPECT_EQ(cloud.mesh.num_vertices(), 2);
  EXPECT_EQ(cloud.mesh.num_faces(), 0);
  EXPECT_EQ(cloud.mesh.vertices.row(1), Eigen::RowVector3d(4, 5, 6));
}

TEST(MeshIo, FormatComesFromTheExtensionCaseInsensitively) {
  EXPECT_EQ(mesh_format_from_path("a/B.OFF"), MeshFormat::kOff);
  EXPECT_EQ(mesh_format_from_path("c.Obj"), MeshFormat::kObj);
  EXPECT_EQ(mesh_format_from_path("x.y/d.ply"), MeshFormat::kPly);
  EXPECT_STREQ(mesh_format_name(MeshFormat::kPly), "ply");
  expect_error([] { mesh_format_from_path("dir/e.stl"); }, ErrorKind::kInvalidArgument,
               "e.stl: unknown mesh format '.stl', expected .off, .obj or .ply");
  expect_error([] { mesh_format_from_path("dir.off/noext"); }, ErrorKind::kInvalidArgument,
               "noext: unknown mesh format (no extension)");
}

TEST(MeshIo, BytesReaderPrefixesMessagesWithTheGivenName) {
  expect_error([] { read_mesh_bytes("OFF\n1 0 0\n0 0 nan\n", MeshFormat::kOff, "upload"); },
               ErrorKind::kInvalidArgument, "upload:3: vertex 0 has a non-finite coordinate");
}

TEST(MeshIo, OffWithCommentsCountsOnTheKeywordLineAndPolygons) {
  const std::string text =
      "# leading comment\n"
      "OFF 5 2 0   # counts on the keyword line\n"
      "# the vertices\n"
      "0 0 0\n"
      "1 0 0   # trailing comment\r\n"
      "\n"
      "1 1 0\n"
      "0 1 0\n"
      "0.5 +0.5 1e0\n"
      "4 0 1 2 3\n"
      "3 0 1 4 255 0 0   # a face colour, ignored\n";
  const MeshFile file = read_mesh_bytes(text, MeshFormat::kOff, "comments.off");
  // Faces 0 and 1 are the quad's fan.
  expect_mesh_file(file, MeshFormat::kOff, 5, Eigen::RowVector3d(0.5, 0.5, 1.0), {{0, 1, 2}, {0, 2, 3}, {0, 1, 4}},
                   {0, 0, 1});
}

TEST(MeshIo, OffVariantsWithPerVertexExtrasAreRead) {
  // COFF: an RGBA colour after each position; NOFF: a normal. Both are ignored.
  const MeshFile coff = read_mesh_bytes("COFF\n3 1 0\n0 0 0 255 0 0 255\n1 0 0 0 255 0 255\n"
                                        "0 1 0 0 0 255 255\n3 0 1 2\n",
                                        MeshFormat::kOff, "c.off");
  EXPECT_EQ(coff.mesh.vertices.row(1), Eigen::RowVector3d(1, 0, 0));
  const MeshFile noff = read_mesh_bytes("NOFF\n3 1\n0 0 0 0 0 1\n1 0 0 0 0 1\n0 1 0 0 0 1\n3 2 1 0\n",
                                        MeshFormat::kOff, "n.off");
  EXPECT_EQ(noff.mesh.faces.row(0), Eigen::RowVector3i(2, 1, 0));
}

TEST(MeshIo, ObjQuadsIndexFormsAndNegativeIndices) {
  const std::string text =
      "# a square\n"
      "mtllib square.mtl\n"
      "o square\n"
      "v 0 0 0\n"
      "v 1 0 0\n"
      "v 1 1 0\n"
      "v 0 1 0 1.0\n"
      "vt 0 0\n"
      "vn 0 0 1\n"
      "g group\n"
      "usemtl paint\n"
      "s off\n"
      "f 1/1/1 2/1/1 3/1/1 4/1/1\n"
      "f 1//1 3//1 4//1\n"
      "f 1/1 2/1 3/1\n"
      "f -4 -3 -2\n"
      "f 1 2 5\n"  // forward reference: vertex 5 comes below
      "v 2 0 0\n"
      "l 1 2\n";
  const MeshFile file = read_mesh_bytes(text, MeshFormat::kObj, "square.obj");
  expect_mesh_file(file, MeshFormat::kObj, 5, Eigen::RowVector3d(2, 0, 0),
                   {{0, 1, 2}, {0, 2, 3}, {0, 2, 3}, {0, 1, 2}, {0, 1, 2}, {0, 1, 4}}, {0, 0, 1, 2, 3, 4});
}

TEST(MeshIo, AsciiPlySkipsOtherPropertiesAndElements) {
  const std::string text =
      "ply\r\n"
      "format ascii 1.0\r\n"
      "comment made by hand\r\n"
      "obj_info nothing\r\n"
      "element vertex 4\r\n"
      "property double x\r\n"
      "property double y\r\n"
      "property list uchar float extra\r\n"
      "property double z\r\n"
      "property uchar quality\r\n"
      "element edge 1\r\n"
      "property int vertex1\r\n"
      "property int vertex2\r\n"
      "element face 1\r\n"
      "property uchar flags\r\n"
      "property list uchar int vertex_index\r\n"
      "property list int uint extra_list\r\n"
      "end_header\r\n"
      "0 0 2 0.5 0.25 0 7\r\n"
      "1 0 0 0 9\r\n"
      "1 1 1 -1 0.5 1\r\n"
      "0 1 0 0 1\r\n"
      "0 1\r\n"
      "5 4 0 1 2 3 2 10 11\r\n";
  const MeshFile file = read_mesh_bytes(text, MeshFormat::kPly, "a.ply");
  ASSERT_EQ(file.mesh.num_vertices(), 4);
  EXPECT_EQ(file.mesh.vertices.row(0), Eigen::RowVector3d(0, 0, 0));
  EXPECT_EQ(file.mesh.vertices.row(2), Eigen::RowVector3d(1, 1, 0.5));
  ASSERT_EQ(file.mesh.num_faces(), 2);
  EXPECT_EQ(file.mesh.faces.row(1), Eigen::RowVector3i(0, 2, 3));
  EXPECT_EQ(file.input_face, (std::vector<int>{0, 0}));
}

TEST(MeshIo, BigEndianBinaryPly) {
  Bytes bytes(true);
  bytes.raw(
      "ply\nformat binary_big_endian 1.0\n"
      "element material 1\nproperty list uchar uchar name\nproperty float shine\n"
      "element vertex 4\nproperty float x\nproperty float y\nproperty float z\nproperty uchar intensity\n"
      "element face 2\nproperty short tag\nproperty list ushort uint vertex_indices\n"
      "end_header\n");
  bytes.put<std::uint8_t>(2).put<std::uint8_t>('h').put<std::uint8_t>('i').put(0.5f);
  const float xyz[4][3] = {{0.5f, -1.25f, 3.0f}, {1, 0, 0}, {1, 1, 1e-30f}, {0, 1, -7.75f}};
  for (const auto& v : xyz) bytes.put(v[0]).put(v[1]).put(v[2]).put<std::uint8_t>(200);
  bytes.put<std::int16_t>(-3).put<std::uint16_t>(4);
  for (std::uint32_t i : {0u, 1u, 2u, 3u}) bytes.put(i);
  bytes.put<std::int16_t>(9).put<std::uint16_t>(3);
  for (std::uint32_t i : {3u, 2u, 1u}) bytes.put(i);
  const MeshFile file = read_mesh_bytes(bytes.str(), MeshFormat::kPly, "big.ply");
  ASSERT_EQ(file.mesh.num_vertices(), 4);
  for (int v = 0; v < 4; ++v)
    for (int k = 0; k < 3; ++k) EXPECT_EQ(file.mesh.vertices(v, k), static_cast<double>(xyz[v][k]));
  ASSERT_EQ(file.mesh.num_faces(), 3);
  EXPECT_EQ(file.mesh.faces.row(0), Eigen::RowVector3i(0, 1, 2));
  EXPECT_EQ(file.mesh.faces.row(1), Eigen::RowVector3i(0, 2, 3));
  EXPECT_EQ(file.mesh.faces.row(2), Eigen::RowVector3i(3, 2, 1));
  EXPECT_EQ(file.input_face, (std::vector<int>{0, 0, 1}));
}

// Every integer list count type with every integer index type, and integer coordinates.
TEST(MeshIo, BinaryPlyAcceptsAllIntegerCountAndIndexTypes) {
  struct Type {
    const char* name;
    std::function<void(Bytes&, int)> put;
  };
  const std::vector<Type> types = {
      {"char", [](Bytes& b, int v) { b.put(static_cast<std::int8_t>(v)); }},
      {"uchar", [](Bytes& b, int v) { b.put(static_cast<std::uint8_t>(v)); }},
      {"short", [](Bytes& b, int v) { b.put(static_cast<std::int16_t>(v)); }},
      {"ushort", [](Bytes& b, int v) { b.put(static_cast<std::uint16_t>(v)); }},
      {"int", [](Bytes& b, int v) { b.put(static_cast<std::int32_t>(v)); }},
      {"uint", [](Bytes& b, int v) { b.put(static_cast<std::uint32_t>(v)); }},
      {"int32", [](Bytes& b, int v) { b.put(static_cast<std::int32_t>(v)); }},
  };
  for (const Type& count : types)
    for (const Type& index : types) {
      SCOPED_TRACE(std::string(count.name) + " count, " + index.name + " indices");
      Bytes bytes(false);
      bytes.raw(std::string("ply\nformat binary_little_endian 1.0\n") +
                "element vertex 4\nproperty short x\nproperty int y\nproperty double z\n"
                "element face 1\nproperty list " + count.name + " " + index.name +
                " vertex_indices\nend_header\n");
      for (int v = 0; v < 4; ++v) bytes.put<std::int16_t>(-v).put<std::int32_t>(10 * v).put(0.25 * v);
      count.put(bytes, 4);
      for (int i : {3, 2, 1, 0}) index.put(bytes, i);
      const MeshFile file = read_mesh_bytes(bytes.str(), MeshFormat::kPly, "types.ply");
      ASSERT_EQ(file.mesh.num_vertices(), 4);
      EXPECT_EQ(file.mesh.vertices.row(3), Eigen::RowVector3d(-3, 30, 0.75));
      ASSERT_EQ(file.mesh.num_faces(), 2);
      EXPECT_EQ(file.mesh.faces.row(0), Eigen::RowVector3i(3, 2, 1));
      EXPECT_EQ(file.mesh.faces.row(1), Eigen::RowVector3i(3, 1, 0));
    }
}

Mesh random_mesh(int num_vertices, int num_faces) {
  std::mt19937 rng(7);
  std::uniform_real_distribution<double> coordinate(-1e3, 1e3);
  std::uniform_int_distribution<int> vertex(0, num_vertices - 1);
  Mesh mesh;
  mesh.vertices.resize(num_vertices, 3);
  for (int v = 0; v < num_vertices; ++v)
    for (int k = 0; k < 3; ++k) mesh.vertices(v, k) = coordinate(rng);
  mesh.faces.resize(num_faces, 3);
  for (int f = 0; f < num_faces; ++f)
    for (int k = 0; k < 3; ++k) mesh.faces(f, k) = vertex(rng);
  return mesh;
}

// Decodes the body of a PLY written by ply_bytes with the given properties; returns the offset
// of the first body byte.
size_t body_offset(const std::string& bytes) {
  const size_t end = bytes.find("end_header\n");
  return end == std::string::npos ? std::string::npos : end + 11;
}

template <class T>
T load_le(const std::string& bytes, size_t& offset) {
  T value;
  std::memcpy(&value, bytes.data() + offset, sizeof(T));
  offset += sizeof(T);
  return value;  // the tests run on little-endian hosts (x86-64, arm64)
}

TEST(MeshIo, BinaryPlyRoundTripIsBitExactWithColoursAndScalars) {
  static_assert(std::endian::native == std::endian::little);
  const Mesh mesh = random_mesh(50, 80);
  PlyProperties properties;
  properties.vertex_colors.resize(50, 3);
  for (int v = 0; v < 50; ++v) properties.vertex_colors.row(v) << v, 255 - v, (7 * v) % 256;
  properties.vertex_scalars.push_back({"curvature", Eigen::VectorXd::LinSpaced(50, -1, 1)});
  properties.vertex_scalars.push_back({"geodesic", Eigen::VectorXd::Constant(50, 0.125)});
  properties.face_colors.resize(80, 3);
  for (int f = 0; f < 80; ++f) properties.face_colors.row(f) << 1, 2, f;
  properties.face_scalars.push_back({"error", Eigen::VectorXd::LinSpaced(80, 0, 79)});

  const TempDir dir;
  const std::string path = dir.path("round.ply");
  write_ply(path, mesh, properties);
  const std::string bytes = ply_bytes(mesh, properties);
  {
    std::ifstream in(path, std::ios::binary);
    const std::string on_disk((std::istreambuf_iterator<char>(in)), std::istreambuf_iterator<char>());
    EXPECT_EQ(on_disk, bytes);
  }
  const MeshFile file = read_mesh_file(path);
  EXPECT_EQ(file.format, MeshFormat::kPly);
  ASSERT_EQ(file.mesh.num_vertices(), 50);
  ASSERT_EQ(file.mesh.num_faces(), 80);
  EXPECT_EQ(std::memcmp(file.mesh.vertices.data(), mesh.vertices.data(), sizeof(double) * 150), 0);
  EXPECT_EQ(file.mesh.faces, mesh.faces);

  // The body follows the header's declaration order.
  EXPECT_NE(bytes.find("property uchar red\nproperty uchar green\nproperty uchar blue\n"
                       "property float curvature\nproperty float geodesic\nelement face 80\n"),
            std::string::npos);
  EXPECT_NE(bytes.find("property list uchar int vertex_indices\nproperty uchar red\n"
                       "property uchar green\nproperty uchar blue\nproperty float error\nend_header\n"),
            std::string::npos);
  size_t offset = body_offset(bytes);
  ASSERT_NE(offset, std::string::npos);
  ASSERT_EQ(bytes.size(), offset + 50 * (24 + 3 + 8) + 80 * (13 + 3 + 4));
  for (int v = 0; v < 50; ++v) {
    for (int k = 0; k < 3; ++k) EXPECT_EQ(load_le<double>(bytes, offset), mesh.vertices(v, k));
    for (int k = 0; k < 3; ++k) EXPECT_EQ(load_le<std::uint8_t>(bytes, offset), properties.vertex_colors(v, k));
    EXPECT_EQ(load_le<float>(bytes, offset), static_cast<float>(properties.vertex_scalars[0].second[v]));
    EXPECT_EQ(load_le<float>(bytes, offset), 0.125f);
  }
  for (int f = 0; f < 80; ++f) {
    EXPECT_EQ(load_le<std::uint8_t>(bytes, offset), 3);
    for (int k = 0; k < 3; ++k) EXPECT_EQ(load_le<std::int32_t>(bytes, offset), mesh.faces(f, k));
    for (int k = 0; k < 3; ++k) EXPECT_EQ(load_le<std::uint8_t>(bytes, offset), properties.face_colors(f, k));
    EXPECT_EQ(load_le<float>(bytes, offset), static_cast<float>(f));
  }
}

TEST(MeshIo, PlainRoundTripWithoutProperties) {
  const Mesh mesh = random_mesh(10, 12);
  const MeshFile file = read_mesh_bytes(ply_bytes(mesh), MeshFormat::kPly, "plain.ply");
  EXPECT_EQ(file.mesh.vertices, mesh.vertices);
  EXPECT_EQ(file.mesh.faces, mesh.faces);
  EXPECT_EQ(ply_bytes(mesh).find("red"), std::string::npos);
}

TEST(MeshIo, WriterRejectsInconsistentInput) {
  const Mesh mesh = random_mesh(5, 4);
  PlyProperties colours;
  colours.vertex_colors.resize(4, 3);
  expect_error([&] { ply_bytes(mesh, colours); }, ErrorKind::kInvalidArgument, "4 vertex colours for 5 vertices");
  PlyProperties spaced;
  spaced.face_scalars.push_back({"two words", Eigen::VectorXd::Zero(4)});
  expect_error([&] { ply_bytes(mesh, spaced); }, ErrorKind::kInvalidArgument, "'two words' must be");
  PlyProperties clash;
  clash.vertex_scalars.push_back({"x", Eigen::VectorXd::Zero(5)});
  expect_error([&] { ply_bytes(mesh, clash); }, ErrorKind::kInvalidArgument, "vertex property 'x' is written twice");
  PlyProperties short_scalar;
  short_scalar.vertex_scalars.push_back({"u", Eigen::VectorXd::Zero(3)});
  expect_error([&] { ply_bytes(mesh, short_scalar); }, ErrorKind::kInvalidArgument, "'u' has 3 values, expected 5");
  Mesh broken = mesh;
  broken.faces(2, 1) = 5;
  expect_error([&] { ply_bytes(broken); }, ErrorKind::kInvalidArgument, "face 2 has vertex index 5, mesh has 5 vertices");
  const TempDir dir;
  expect_error([&] { write_ply(dir.path("no/such/dir.ply"), mesh); }, ErrorKind::kNotFound, "cannot open for writing");
}

TEST(MeshIo, Shrec07Mesh8LoadsInMilliseconds) {
  const std::string path = std::string(SRD_DATA_DIR) + "/shrec07/meshes/8.off";
  if (!fs::exists(path)) GTEST_SKIP() << path << " not found";
  read_mesh_file(path);  // warm the page cache, so the timing measures parsing
  const auto start = std::chrono::steady_clock::now();
  const MeshFile file = read_mesh_file(path);
  const double ms = std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - start).count();
  std::cout << "8.off: " << file.mesh.num_vertices() << " vertices, " << file.mesh.num_faces()
            << " faces, read in " << ms << " ms\n";
  RecordProperty("load_ms", std::to_string(ms));
  EXPECT_EQ(file.mesh.num_vertices(), 11015);
  EXPECT_EQ(file.mesh.num_faces(), 22026);
  EXPECT_EQ(file.mesh.vertices.row(0), Eigen::RowVector3d(0.032291, -0.099977, 0.631267));
}

}  // namespace
}  // namespace srd
