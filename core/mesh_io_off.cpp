// OFF reader (core/mesh_io.hpp). Accepted header keywords: [ST][C][N]OFF (texture coordinates,
// colours and normals follow the coordinates on a vertex line and are ignored), with the counts
// on the keyword's line or the next one, the edge count optional. Rejected with a message:
// nOFF/4OFF (not 3D) and "OFF BINARY". A vertex line is read as x y z and the rest of the line
// ignored; a face line as n i0 … i(n−1) and the rest (a colour) ignored.

#include <algorithm>
#include <string>
#include <string_view>
#include <vector>

#include "core/mesh_io_parse.hpp"

namespace srd::internal {
namespace {

void check_off_keyword(std::string_view keyword, const Where& where, int line) {
  const bool ends_with_off = keyword.size() >= 3 && keyword.substr(keyword.size() - 3) == "OFF";
  if (!ends_with_off) where.fail(line, "expected 'OFF' header, found " + quote_token(keyword));
  std::string_view prefix = keyword.substr(0, keyword.size() - 3);
  if (prefix.find_first_of("4n") != npos)
    where.fail(line, quote_token(keyword) + " is not supported: only 3D OFF files are read");
  if (prefix.substr(0, 2) == "ST") prefix.remove_prefix(2);
  if (!prefix.empty() && prefix[0] == 'C') prefix.remove_prefix(1);
  if (!prefix.empty() && prefix[0] == 'N') prefix.remove_prefix(1);
  if (!prefix.empty()) where.fail(line, "expected 'OFF' header, found " + quote_token(keyword));
}

struct OffCounts {
  long long vertices = 0;
  long long faces = 0;
};

// The keyword line and the counts, on the keyword's line or the next.
OffCounts read_off_header(TextLines& lines, const Where& where) {
  std::string_view line;
  if (!lines.next(line)) where.fail("empty file, expected an 'OFF' header");
  Tokens header(line);
  std::string_view keyword;
  header.next(keyword);
  check_off_keyword(keyword, where, lines.line_number());

  std::string_view token;
  Tokens counts = header;
  if (counts.next(token) && token == "BINARY")
    where.fail(lines.line_number(), "binary OFF is not supported, only text OFF");
  counts = header;
  if (counts.empty()) {
    if (!lines.next(line)) where.fail("file ends before the vertex and face counts");
    counts = Tokens(line);
  }
  const int counts_line = lines.line_number();
  OffCounts out;
  if (!counts.next(token)) where.fail(counts_line, "missing vertex count");
  out.vertices = parse_count(token, "vertex count", where, counts_line);
  if (!counts.next(token)) where.fail(counts_line, "missing face count after the vertex count");
  out.faces = parse_count(token, "face count", where, counts_line);
  if (counts.next(token)) parse_count(token, "edge count", where, counts_line);
  return out;
}

void read_off_vertices(TextLines& lines, long long nv, const Where& where, MeshBuilder& builder) {
  std::string_view line;
  for (long long i = 0; i < nv; ++i) {
    if (!lines.next(line)) where.fail("file truncated in vertex " + str(i) + " of " + str(nv));
    Tokens values(line);
    double xyz[3];
    parse_xyz(values, i, where, lines.line_number(), xyz);
    builder.add_vertex(xyz);
  }
}

// Face j from its line: n, then n vertex indices in [0, nv).
void parse_off_face(std::string_view line, long long j, long long nv, const Where& where, int at,
                    std::vector<int>& polygon) {
  Tokens values(line);
  std::string_view token;
  values.next(token);  // a line from TextLines has a token
  long long n = 0;
  if (!parse_integer(token, n)) where.fail(at, "face " + str(j) + ": bad vertex count " + quote_token(token));
  if (n < 3) where.fail(at, "face " + str(j) + " has " + str(n) + " vertices, needs at least 3");
  polygon.clear();
  for (long long k = 0; k < n; ++k) {
    if (!values.next(token))
      where.fail(at, "face " + str(j) + " lists " + str(k) + " of its " + str(n) + " vertex indices");
    long long index = 0;
    if (!parse_integer(token, index))
      where.fail(at, "face " + str(j) + ": bad vertex index " + quote_token(token));
    if (index < 0 || index >= nv)
      where.fail(at, "face " + str(j) + " has vertex index " + str(index) + ", mesh has " + str(nv) +
                         " vertices");
    polygon.push_back(static_cast<int>(index));
  }
}

}  // namespace

MeshFile read_off(std::string_view text, const Where& where) {
  TextLines lines(text);
  const OffCounts counts = read_off_header(lines, where);
  MeshBuilder builder;
  // Reserve no more than the file can hold ("0 0 0\n" is 6 bytes, "3 0 0 0\n" 8), so a lying
  // header cannot make us allocate gigabytes before the truncation is found.
  const size_t bytes = lines.remaining_bytes();
  builder.reserve(std::min<size_t>(counts.vertices, bytes / 6), std::min<size_t>(counts.faces, bytes / 8));
  read_off_vertices(lines, counts.vertices, where, builder);
  std::string_view line;
  std::vector<int> polygon;
  for (long long j = 0; j < counts.faces; ++j) {
    if (!lines.next(line)) where.fail("file truncated in face " + str(j) + " of " + str(counts.faces));
    parse_off_face(line, j, counts.vertices, where, lines.line_number(), polygon);
    builder.add_polygon(polygon, static_cast<int>(j));
  }
  return builder.finish(MeshFormat::kOff);
}

}  // namespace srd::internal
