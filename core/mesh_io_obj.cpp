// OBJ reader (core/mesh_io.hpp): "v x y z [w | r g b]" and "f a b c …" with a, a/t, a//n, a/t/n;
// negative indices are relative to the vertices read so far. Every other statement (vt, vn, g,
// o, s, usemtl, l, …) carries nothing the surface needs and is skipped.

#include <string>
#include <string_view>
#include <vector>

#include "core/mesh_io_parse.hpp"

namespace srd::internal {
namespace {

// The v and f records of a file, faces as runs of 0-based vertex ids.
struct ObjRecords {
  std::vector<double> coordinates;
  std::vector<int> polygon_start{0};
  std::vector<long long> polygon_index;  // 0-based, resolved; range checked once all are read
  std::vector<int> polygon_line;

  long long num_vertices() const { return static_cast<long long>(coordinates.size() / 3); }
  long long num_polygons() const { return static_cast<long long>(polygon_line.size()); }
};

void parse_obj_vertex(Tokens& tokens, const Where& where, int at, ObjRecords& records) {
  const long long i = records.num_vertices();
  double xyz[3];
  parse_xyz(tokens, i, where, at, xyz);
  if (i >= kMaxCount) where.fail(at, "more than " + str(kMaxCount) + " vertices");
  records.coordinates.insert(records.coordinates.end(), xyz, xyz + 3);
}

void parse_obj_face(Tokens& tokens, const Where& where, int at, ObjRecords& records) {
  const long long j = records.num_polygons();
  const long long nv = records.num_vertices();
  int n = 0;
  std::string_view token;
  while (tokens.next(token)) {
    const std::string_view vertex = token.substr(0, token.find('/'));
    long long index = 0;
    if (!parse_integer(vertex, index)) where.fail(at, "face " + str(j) + ": bad vertex index " + quote_token(token));
    if (index == 0) where.fail(at, "face " + str(j) + " has vertex index 0 (OBJ indices start at 1)");
    if (index < 0 && nv + index < 0)
      where.fail(at, "face " + str(j) + " has vertex index " + str(index) + ", only " + str(nv) +
                         " vertices precede it");
    records.polygon_index.push_back(index < 0 ? nv + index : index - 1);
    ++n;
  }
  if (n < 3) where.fail(at, "face " + str(j) + " has " + str(n) + " vertices, needs at least 3");
  if (j >= kMaxCount) where.fail(at, "more than " + str(kMaxCount) + " faces");
  records.polygon_start.push_back(static_cast<int>(records.polygon_index.size()));
  records.polygon_line.push_back(at);
}

ObjRecords read_obj_records(std::string_view text, const Where& where) {
  TextLines lines(text);
  ObjRecords records;
  std::string_view line;
  while (lines.next(line)) {
    Tokens tokens(line);
    std::string_view keyword;
    tokens.next(keyword);
    if (keyword == "v") parse_obj_vertex(tokens, where, lines.line_number(), records);
    else if (keyword == "f") parse_obj_face(tokens, where, lines.line_number(), records);
  }
  return records;
}

}  // namespace

MeshFile read_obj(std::string_view text, const Where& where) {
  const ObjRecords records = read_obj_records(text, where);
  MeshBuilder builder;
  const long long nv = records.num_vertices();
  builder.reserve(nv, records.polygon_line.size());
  for (long long i = 0; i < nv; ++i) {
    const double* c = &records.coordinates[3 * i];
    const double xyz[3] = {c[0], c[1], c[2]};
    builder.add_vertex(xyz);
  }
  // Positive indices may refer to vertices defined later in the file, so they are checked
  // once all vertices are known.
  std::vector<int> polygon;
  for (long long j = 0; j < records.num_polygons(); ++j) {
    polygon.clear();
    for (int k = records.polygon_start[j]; k < records.polygon_start[j + 1]; ++k) {
      const long long index = records.polygon_index[k];
      if (index >= nv)
        where.fail(records.polygon_line[j], "face " + str(j) + " has vertex index " + str(index + 1) +
                                                ", mesh has " + str(nv) + " vertices");
      polygon.push_back(static_cast<int>(index));
    }
    builder.add_polygon(polygon, static_cast<int>(j));
  }
  return builder.finish(MeshFormat::kObj);
}

}  // namespace srd::internal
