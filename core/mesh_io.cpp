#include "core/mesh_io.hpp"

#include <algorithm>
#include <bit>
#include <cctype>
#include <cerrno>
#include <charconv>
#include <cmath>
#include <cstdint>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <filesystem>
#include <limits>
#include <memory>
#include <system_error>

#include "core/error.hpp"

namespace srd {
namespace {

constexpr size_t npos = std::string_view::npos;
constexpr long long kMaxCount = std::numeric_limits<int>::max();

// ---------------------------------------------------------------------------------------------
// Messages: "<file>: <what>" or "<file>:<line>: <what>", the compiler convention, so that
// editors and people can jump to the line. Element ids are 0-based, as every id in srd.

class Where {
 public:
  explicit Where(std::string_view name) : name_(name) {}

  [[noreturn]] void fail(const std::string& what) const {
    throw invalid_argument(std::string(name_) + ": " + what);
  }
  [[noreturn]] void fail(int line, const std::string& what) const {
    throw invalid_argument(std::string(name_) + ":" + std::to_string(line) + ": " + what);
  }

 private:
  std::string_view name_;
};

// A token quoted for a message; bounded and printable, since it may come from binary garbage.
std::string quote_token(std::string_view token) {
  constexpr size_t kMaxShown = 40;
  std::string out = "'";
  for (size_t i = 0; i < token.size() && i < kMaxShown; ++i) {
    const auto c = static_cast<unsigned char>(token[i]);
    out += (c >= 0x20 && c < 0x7f) ? static_cast<char>(c) : '?';
  }
  if (token.size() > kMaxShown) out += "...";
  return out + "'";
}

std::string str(long long value) { return std::to_string(value); }

std::string_view base_name(std::string_view path) {
  const size_t slash = path.find_last_of('/');
  return slash == npos ? path : path.substr(slash + 1);
}

// ---------------------------------------------------------------------------------------------
// Numbers. std::from_chars is locale-independent and allocation-free: the reason a 20k-vertex
// OFF file loads in milliseconds rather than the tens of milliseconds of iostream extraction.

bool parse_double(std::string_view token, double& value) {
  if (token.size() > 1 && token[0] == '+' && token[1] != '-') token.remove_prefix(1);
  if (token.empty()) return false;
  const char* end = token.data() + token.size();
  const auto [ptr, ec] = std::from_chars(token.data(), end, value);
  if (ptr != end) return false;
  if (ec == std::errc::result_out_of_range) {
    // from_chars leaves the value untouched on overflow and underflow; strtod gives ±inf
    // (then rejected as non-finite by the caller) or the denormal/zero the text means.
    value = std::strtod(std::string(token).c_str(), nullptr);
    return true;
  }
  return ec == std::errc();
}

bool parse_integer(std::string_view token, long long& value) {
  if (token.size() > 1 && token[0] == '+' && token[1] != '-') token.remove_prefix(1);
  if (token.empty()) return false;
  const char* end = token.data() + token.size();
  const auto [ptr, ec] = std::from_chars(token.data(), end, value);
  return ec == std::errc() && ptr == end;
}

constexpr bool is_space(char c) {
  return c == ' ' || c == '\t' || c == '\r' || c == '\f' || c == '\v';
}

// Whitespace-separated tokens of one line.
class Tokens {
 public:
  explicit Tokens(std::string_view text) : rest_(text) {}

  bool next(std::string_view& token) {
    size_t b = 0;
    while (b < rest_.size() && is_space(rest_[b])) ++b;
    if (b == rest_.size()) {
      rest_ = {};
      return false;
    }
    size_t e = b;
    while (e < rest_.size() && !is_space(rest_[e])) ++e;
    token = rest_.substr(b, e - b);
    rest_.remove_prefix(e);
    return true;
  }

  bool empty() const {
    return std::all_of(rest_.begin(), rest_.end(), [](char c) { return is_space(c); });
  }

 private:
  std::string_view rest_;
};

// Lines of OFF/OBJ text with '#' comments stripped and blank lines skipped; numbered from 1.
class TextLines {
 public:
  explicit TextLines(std::string_view text) : text_(text) {}

  bool next(std::string_view& line) {
    while (pos_ < text_.size()) {
      size_t end = text_.find('\n', pos_);
      if (end == npos) end = text_.size();
      std::string_view candidate = text_.substr(pos_, end - pos_);
      pos_ = end + 1;
      ++line_;
      if (const size_t hash = candidate.find('#'); hash != npos) candidate = candidate.substr(0, hash);
      if (Tokens(candidate).empty()) continue;
      line = candidate;
      return true;
    }
    return false;
  }

  int line_number() const { return line_; }
  size_t remaining_bytes() const { return pos_ < text_.size() ? text_.size() - pos_ : 0; }

 private:
  std::string_view text_;
  size_t pos_ = 0;
  int line_ = 0;
};

// ---------------------------------------------------------------------------------------------
// Output shared by the readers: positions and fan-triangulated faces.

class MeshBuilder {
 public:
  void reserve(size_t vertices, size_t faces) {
    coordinates_.reserve(3 * vertices);
    triangles_.reserve(3 * faces);
    input_face_.reserve(faces);
  }

  void add_vertex(const double (&xyz)[3]) { coordinates_.insert(coordinates_.end(), xyz, xyz + 3); }
  long long num_vertices() const { return static_cast<long long>(coordinates_.size() / 3); }

  // DESIGN §1: polygons become the fan (0, i, i+1); every triangle remembers its file face.
  void add_polygon(const std::vector<int>& polygon, int input_face) {
    for (size_t i = 1; i + 1 < polygon.size(); ++i) {
      triangles_.insert(triangles_.end(), {polygon[0], polygon[i], polygon[i + 1]});
      input_face_.push_back(input_face);
    }
  }

  MeshFile finish(MeshFormat format) {
    MeshFile file;
    file.format = format;
    const auto nv = static_cast<Eigen::Index>(coordinates_.size() / 3);
    const auto nf = static_cast<Eigen::Index>(triangles_.size() / 3);
    using RowMajorVertices = Eigen::Matrix<double, Eigen::Dynamic, 3, Eigen::RowMajor>;
    using RowMajorFaces = Eigen::Matrix<int, Eigen::Dynamic, 3, Eigen::RowMajor>;
    file.mesh.vertices = Eigen::Map<const RowMajorVertices>(coordinates_.data(), nv, 3);
    file.mesh.faces = Eigen::Map<const RowMajorFaces>(triangles_.data(), nf, 3);
    file.input_face = std::move(input_face_);
    return file;
  }

 private:
  std::vector<double> coordinates_;
  std::vector<int> triangles_;
  std::vector<int> input_face_;
};

bool all_finite(const double (&xyz)[3]) {
  return std::isfinite(xyz[0]) && std::isfinite(xyz[1]) && std::isfinite(xyz[2]);
}

// A count from a header: a non-negative integer that fits the int ids of Mesh.
long long parse_count(std::string_view token, const char* what, const Where& where, int line) {
  long long count = 0;
  if (!parse_integer(token, count)) where.fail(line, std::string("bad ") + what + " " + quote_token(token));
  if (count < 0) where.fail(line, std::string("negative ") + what + " " + str(count));
  if (count > kMaxCount) where.fail(line, std::string(what) + " " + str(count) + " is too large");
  return count;
}

// ---------------------------------------------------------------------------------------------
// OFF. Accepted header keywords: [ST][C][N]OFF (texture coordinates, colours and normals follow
// the coordinates on a vertex line and are ignored), with the counts on the keyword's line or
// the next one, the edge count optional. Rejected with a message: nOFF/4OFF (not 3D) and
// "OFF BINARY". A vertex line is read as x y z and the rest of the line ignored; a face line as
// n i0 … i(n−1) and the rest (a colour) ignored.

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

MeshFile read_off(std::string_view text, const Where& where) {
  TextLines lines(text);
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
  if (!counts.next(token)) where.fail(counts_line, "missing vertex count");
  const long long nv = parse_count(token, "vertex count", where, counts_line);
  if (!counts.next(token)) where.fail(counts_line, "missing face count after the vertex count");
  const long long nf = parse_count(token, "face count", where, counts_line);
  if (counts.next(token)) parse_count(token, "edge count", where, counts_line);

  MeshBuilder builder;
  // Reserve no more than the file can hold ("0 0 0\n" is 6 bytes, "3 0 0 0\n" 8), so a lying
  // header cannot make us allocate gigabytes before the truncation is found.
  const size_t bytes = lines.remaining_bytes();
  builder.reserve(std::min<size_t>(nv, bytes / 6), std::min<size_t>(nf, bytes / 8));

  for (long long i = 0; i < nv; ++i) {
    if (!lines.next(line)) where.fail("file truncated in vertex " + str(i) + " of " + str(nv));
    Tokens values(line);
    double xyz[3];
    for (int k = 0; k < 3; ++k) {
      if (!values.next(token))
        where.fail(lines.line_number(),
                   "vertex " + str(i) + " has " + str(k) + " coordinates, needs 3");
      if (!parse_double(token, xyz[k]))
        where.fail(lines.line_number(), "vertex " + str(i) + ": bad coordinate " + quote_token(token));
    }
    if (!all_finite(xyz))
      where.fail(lines.line_number(), "vertex " + str(i) + " has a non-finite coordinate");
    builder.add_vertex(xyz);
  }

  std::vector<int> polygon;
  for (long long j = 0; j < nf; ++j) {
    if (!lines.next(line)) where.fail("file truncated in face " + str(j) + " of " + str(nf));
    const int at = lines.line_number();
    Tokens values(line);
    values.next(token);  // a line from TextLines has a token
    long long n = 0;
    if (!parse_integer(token, n))
      where.fail(at, "face " + str(j) + ": bad vertex count " + quote_token(token));
    if (n < 3) where.fail(at, "face " + str(j) + " has " + str(n) + " vertices, needs at least 3");
    polygon.clear();
    for (long long k = 0; k < n; ++k) {
      if (!values.next(token))
        where.fail(at, "face " + str(j) + " lists " + str(k) + " of its " + str(n) +
                           " vertex indices");
      long long index = 0;
      if (!parse_integer(token, index))
        where.fail(at, "face " + str(j) + ": bad vertex index " + quote_token(token));
      if (index < 0 || index >= nv)
        where.fail(at, "face " + str(j) + " has vertex index " + str(index) + ", mesh has " +
                           str(nv) + " vertices");
      polygon.push_back(static_cast<int>(index));
    }
    builder.add_polygon(polygon, static_cast<int>(j));
  }
  return builder.finish(MeshFormat::kOff);
}

// ---------------------------------------------------------------------------------------------
// OBJ: "v x y z [w | r g b]" and "f a b c …" with a, a/t, a//n, a/t/n; negative indices are
// relative to the vertices read so far. Every other statement (vt, vn, g, o, s, usemtl, l, …)
// carries nothing the surface needs and is skipped.

MeshFile read_obj(std::string_view text, const Where& where) {
  TextLines lines(text);
  std::vector<double> coordinates;
  std::vector<int> polygon_start{0};
  std::vector<long long> polygon_index;  // 0-based, resolved; range checked at the end
  std::vector<int> polygon_line;
  std::string_view line;
  std::string_view token;
  while (lines.next(line)) {
    Tokens tokens(line);
    std::string_view keyword;
    tokens.next(keyword);
    const int at = lines.line_number();
    if (keyword == "v") {
      const long long i = static_cast<long long>(coordinates.size() / 3);
      double xyz[3];
      for (int k = 0; k < 3; ++k) {
        if (!tokens.next(token))
          where.fail(at, "vertex " + str(i) + " has " + str(k) + " coordinates, needs 3");
        if (!parse_double(token, xyz[k]))
          where.fail(at, "vertex " + str(i) + ": bad coordinate " + quote_token(token));
      }
      if (!all_finite(xyz)) where.fail(at, "vertex " + str(i) + " has a non-finite coordinate");
      if (coordinates.size() / 3 >= static_cast<size_t>(kMaxCount))
        where.fail(at, "more than " + str(kMaxCount) + " vertices");
      coordinates.insert(coordinates.end(), xyz, xyz + 3);
    } else if (keyword == "f") {
      const long long j = static_cast<long long>(polygon_line.size());
      const long long nv = static_cast<long long>(coordinates.size() / 3);
      int n = 0;
      while (tokens.next(token)) {
        const std::string_view vertex = token.substr(0, token.find('/'));
        long long index = 0;
        if (!parse_integer(vertex, index))
          where.fail(at, "face " + str(j) + ": bad vertex index " + quote_token(token));
        if (index == 0)
          where.fail(at, "face " + str(j) + " has vertex index 0 (OBJ indices start at 1)");
        if (index < 0 && nv + index < 0)
          where.fail(at, "face " + str(j) + " has vertex index " + str(index) + ", only " +
                             str(nv) + " vertices precede it");
        polygon_index.push_back(index < 0 ? nv + index : index - 1);
        ++n;
      }
      if (n < 3) where.fail(at, "face " + str(j) + " has " + str(n) + " vertices, needs at least 3");
      if (j >= kMaxCount) where.fail(at, "more than " + str(kMaxCount) + " faces");
      polygon_start.push_back(static_cast<int>(polygon_index.size()));
      polygon_line.push_back(at);
    }
  }

  MeshBuilder builder;
  const long long nv = static_cast<long long>(coordinates.size() / 3);
  builder.reserve(nv, polygon_line.size());
  for (long long i = 0; i < nv; ++i) {
    const double xyz[3] = {coordinates[3 * i], coordinates[3 * i + 1], coordinates[3 * i + 2]};
    builder.add_vertex(xyz);
  }
  // Positive indices may refer to vertices defined later in the file, so they are checked
  // once all vertices are known.
  std::vector<int> polygon;
  for (size_t j = 0; j < polygon_line.size(); ++j) {
    polygon.clear();
    for (int k = polygon_start[j]; k < polygon_start[j + 1]; ++k) {
      const long long index = polygon_index[k];
      if (index >= nv)
        where.fail(polygon_line[j], "face " + str(j) + " has vertex index " + str(index + 1) +
                                        ", mesh has " + str(nv) + " vertices");
      polygon.push_back(static_cast<int>(index));
    }
    builder.add_polygon(polygon, static_cast<int>(j));
  }
  return builder.finish(MeshFormat::kObj);
}

// ---------------------------------------------------------------------------------------------
// PLY.

enum class PlyType { kInt8, kUint8, kInt16, kUint16, kInt32, kUint32, kFloat32, kFloat64 };

bool is_integer_type(PlyType type) { return type != PlyType::kFloat32 && type != PlyType::kFloat64; }

size_t type_size(PlyType type) {
  switch (type) {
    case PlyType::kInt8: case PlyType::kUint8: return 1;
    case PlyType::kInt16: case PlyType::kUint16: return 2;
    case PlyType::kInt32: case PlyType::kUint32: case PlyType::kFloat32: return 4;
    case PlyType::kFloat64: return 8;
  }
  return 0;
}

bool parse_ply_type(std::string_view name, PlyType& type) {
  struct Named { const char* name; PlyType type; };
  static constexpr Named kTypes[] = {
      {"char", PlyType::kInt8},     {"int8", PlyType::kInt8},      {"uchar", PlyType::kUint8},
      {"uint8", PlyType::kUint8},   {"short", PlyType::kInt16},    {"int16", PlyType::kInt16},
      {"ushort", PlyType::kUint16}, {"uint16", PlyType::kUint16},  {"int", PlyType::kInt32},
      {"int32", PlyType::kInt32},   {"uint", PlyType::kUint32},    {"uint32", PlyType::kUint32},
      {"float", PlyType::kFloat32}, {"float32", PlyType::kFloat32}, {"double", PlyType::kFloat64},
      {"float64", PlyType::kFloat64}};
  for (const Named& t : kTypes)
    if (name == t.name) {
      type = t.type;
      return true;
    }
  return false;
}

struct PlyProperty {
  std::string name;
  PlyType type = PlyType::kFloat32;  // the item type for a list
  bool is_list = false;
  PlyType count_type = PlyType::kUint8;
};

struct PlyElement {
  std::string name;
  long long count = 0;
  std::vector<PlyProperty> properties;
};

enum class PlyFormat { kAscii, kBinaryLittleEndian, kBinaryBigEndian };

struct PlyHeader {
  PlyFormat format = PlyFormat::kAscii;
  std::vector<PlyElement> elements;
  size_t body_offset = 0;  // first byte after "end_header\n"
  int body_line = 0;       // 1-based line of the first body byte (ascii)
};

PlyHeader read_ply_header(std::string_view bytes, const Where& where) {
  PlyHeader header;
  bool has_format = false;
  size_t pos = 0;
  int line_number = 0;
  while (true) {
    if (pos >= bytes.size()) {
      if (line_number == 0) where.fail("empty file, expected a 'ply' header");
      where.fail("header has no 'end_header' line");
    }
    size_t end = bytes.find('\n', pos);
    if (end == npos) end = bytes.size();
    const std::string_view line = bytes.substr(pos, end - pos);
    pos = end + 1;
    ++line_number;
    Tokens tokens(line);
    std::string_view keyword;
    tokens.next(keyword);
    if (line_number == 1) {
      if (keyword != "ply" || !tokens.empty())
        where.fail(1, "not a PLY file: the first line must be 'ply'");
      continue;
    }
    std::string_view a, b, c, d;
    if (keyword == "format") {
      tokens.next(a);
      if (a == "ascii") header.format = PlyFormat::kAscii;
      else if (a == "binary_little_endian") header.format = PlyFormat::kBinaryLittleEndian;
      else if (a == "binary_big_endian") header.format = PlyFormat::kBinaryBigEndian;
      else where.fail(line_number, "unknown format " + quote_token(a));
      has_format = true;
    } else if (keyword == "comment" || keyword == "obj_info" || keyword.empty()) {
      continue;
    } else if (keyword == "element") {
      if (!tokens.next(a) || !tokens.next(b))
        where.fail(line_number, "element line needs a name and a count");
      PlyElement element;
      element.name = std::string(a);
      element.count = parse_count(b, "element count", where, line_number);
      header.elements.push_back(std::move(element));
    } else if (keyword == "property") {
      if (header.elements.empty()) where.fail(line_number, "property line before any element");
      PlyProperty property;
      if (!tokens.next(a)) where.fail(line_number, "property line needs a type and a name");
      if (a == "list") {
        if (!tokens.next(b) || !tokens.next(c) || !tokens.next(d))
          where.fail(line_number, "list property needs a count type, an item type and a name");
        property.is_list = true;
        if (!parse_ply_type(b, property.count_type))
          where.fail(line_number, "unknown property type " + quote_token(b));
        if (!is_integer_type(property.count_type))
          where.fail(line_number, "list count type " + std::string(b) + " of " + quote_token(d) +
                                      " is not an integer type");
        if (!parse_ply_type(c, property.type))
          where.fail(line_number, "unknown property type " + quote_token(c));
        property.name = std::string(d);
      } else {
        if (!parse_ply_type(a, property.type))
          where.fail(line_number, "unknown property type " + quote_token(a));
        if (!tokens.next(b)) where.fail(line_number, "property line needs a type and a name");
        property.name = std::string(b);
      }
      header.elements.back().properties.push_back(std::move(property));
    } else if (keyword == "end_header") {
      if (!has_format) where.fail(line_number, "header has no 'format' line");
      header.body_offset = std::min(pos, bytes.size());
      header.body_line = line_number + 1;
      return header;
    } else {
      where.fail(line_number, "unknown header line starting with " + quote_token(keyword));
    }
  }
}

// Which element instance is being read, for messages.
struct PlyCursor {
  const std::string* element = nullptr;
  long long index = 0;
  long long count = 0;

  std::string instance() const { return *element + " " + str(index); }
  std::string truncated() const {
    return "file truncated in " + *element + " " + str(index) + " of " + str(count);
  }
};

class PlyAsciiSource {
 public:
  PlyAsciiSource(std::string_view bytes, const PlyHeader& header, const Where& where,
                 const PlyCursor& cursor)
      : text_(bytes), pos_(header.body_offset), line_(header.body_line), where_(where),
        cursor_(cursor) {}

  double number(PlyType /*type*/) {
    const std::string_view token = next();
    double value = 0;
    if (!parse_double(token, value))
      fail(cursor_.instance() + ": bad value " + quote_token(token));
    return value;
  }

  long long integer(PlyType /*type*/) {
    const std::string_view token = next();
    long long value = 0;
    if (!parse_integer(token, value))
      fail(cursor_.instance() + ": bad integer " + quote_token(token));
    return value;
  }

  void skip(PlyType /*type*/) { next(); }

  [[noreturn]] void fail(const std::string& what) const { where_.fail(token_line_, what); }

  size_t remaining_bytes() const { return text_.size() - std::min(pos_, text_.size()); }
  static constexpr size_t min_bytes(PlyType) { return 2; }  // a digit and a separator

 private:
  std::string_view next() {
    while (pos_ < text_.size() && (is_space(text_[pos_]) || text_[pos_] == '\n')) {
      if (text_[pos_] == '\n') ++line_;
      ++pos_;
    }
    if (pos_ >= text_.size()) where_.fail(cursor_.truncated());
    const size_t begin = pos_;
    while (pos_ < text_.size() && !is_space(text_[pos_]) && text_[pos_] != '\n') ++pos_;
    token_line_ = line_;
    return text_.substr(begin, pos_ - begin);
  }

  std::string_view text_;
  size_t pos_;
  int line_;
  int token_line_ = 0;
  const Where& where_;
  const PlyCursor& cursor_;
};

class PlyBinarySource {
 public:
  PlyBinarySource(std::string_view bytes, const PlyHeader& header, const Where& where,
                  const PlyCursor& cursor)
      : p_(bytes.data() + header.body_offset), end_(bytes.data() + bytes.size()),
        swap_((header.format == PlyFormat::kBinaryBigEndian) !=
              (std::endian::native == std::endian::big)),
        where_(where), cursor_(cursor) {}

  double number(PlyType type) {
    switch (type) {
      case PlyType::kFloat32: return load<float>();
      case PlyType::kFloat64: return load<double>();
      default: return static_cast<double>(integer(type));
    }
  }

  long long integer(PlyType type) {
    switch (type) {
      case PlyType::kInt8: return load<std::int8_t>();
      case PlyType::kUint8: return load<std::uint8_t>();
      case PlyType::kInt16: return load<std::int16_t>();
      case PlyType::kUint16: return load<std::uint16_t>();
      case PlyType::kInt32: return load<std::int32_t>();
      case PlyType::kUint32: return load<std::uint32_t>();
      // Header validation allows only integer count and index types here.
      case PlyType::kFloat32: case PlyType::kFloat64: break;
    }
    throw Error(ErrorKind::kInternal, "PLY integer read with a floating-point type");
  }

  void skip(PlyType type) {
    const size_t size = type_size(type);
    if (static_cast<size_t>(end_ - p_) < size) where_.fail(cursor_.truncated());
    p_ += size;
  }

  [[noreturn]] void fail(const std::string& what) const { where_.fail(what); }

  size_t remaining_bytes() const { return static_cast<size_t>(end_ - p_); }
  static size_t min_bytes(PlyType type) { return type_size(type); }

 private:
  template <class T>
  T load() {
    if (static_cast<size_t>(end_ - p_) < sizeof(T)) where_.fail(cursor_.truncated());
    char buffer[sizeof(T)];
    if (swap_) std::reverse_copy(p_, p_ + sizeof(T), buffer);
    else std::memcpy(buffer, p_, sizeof(T));
    p_ += sizeof(T);
    T value;
    std::memcpy(&value, buffer, sizeof(T));
    return value;
  }

  const char* p_;
  const char* end_;
  bool swap_;
  const Where& where_;
  const PlyCursor& cursor_;
};

// The bytes one instance of `element` takes at least, to bound reservations by the file size.
template <class Source>
size_t min_instance_bytes(const PlyElement& element) {
  size_t bytes = 0;
  for (const PlyProperty& p : element.properties)
    bytes += Source::min_bytes(p.is_list ? p.count_type : p.type);
  return std::max<size_t>(bytes, 1);
}

struct PlyLayout {
  int vertex_element = -1;
  int coordinate[3] = {-1, -1, -1};  // property ids of x, y, z
  int face_element = -1;
  int indices = -1;  // property id of vertex_indices / vertex_index
};

PlyLayout ply_layout(const PlyHeader& header, const Where& where) {
  PlyLayout layout;
  for (int e = 0; e < static_cast<int>(header.elements.size()); ++e) {
    const std::string& name = header.elements[e].name;
    if (name != "vertex" && name != "face") continue;  // other elements are skipped
    int& slot = name == "vertex" ? layout.vertex_element : layout.face_element;
    if (slot >= 0) where.fail("two '" + name + "' elements");
    slot = e;
  }
  if (layout.vertex_element < 0) where.fail("no 'vertex' element");
  const PlyElement& vertex = header.elements[layout.vertex_element];
  static constexpr const char* kAxes[3] = {"x", "y", "z"};
  for (int k = 0; k < 3; ++k) {
    for (int p = 0; p < static_cast<int>(vertex.properties.size()); ++p)
      if (vertex.properties[p].name == kAxes[k] && layout.coordinate[k] < 0) layout.coordinate[k] = p;
    if (layout.coordinate[k] < 0) where.fail(std::string("vertex element has no '") + kAxes[k] + "' property");
    if (vertex.properties[layout.coordinate[k]].is_list)
      where.fail(std::string("vertex property '") + kAxes[k] + "' is a list");
  }
  if (vertex.count > kMaxCount) where.fail("vertex count " + str(vertex.count) + " is too large");
  if (layout.face_element >= 0) {
    const PlyElement& face = header.elements[layout.face_element];
    for (int p = 0; p < static_cast<int>(face.properties.size()); ++p) {
      const std::string& name = face.properties[p].name;
      if ((name == "vertex_indices" || name == "vertex_index") && layout.indices < 0) layout.indices = p;
    }
    if (layout.indices < 0) where.fail("face element has no 'vertex_indices' list");
    const PlyProperty& indices = face.properties[layout.indices];
    if (!indices.is_list) where.fail("face property '" + indices.name + "' is not a list");
    if (!is_integer_type(indices.type))
      where.fail("face property '" + indices.name + "' has a non-integer item type");
  }
  return layout;
}

template <class Source>
MeshFile read_ply_body(std::string_view bytes, const PlyHeader& header, const PlyLayout& layout,
                       const Where& where) {
  PlyCursor cursor;
  Source source(bytes, header, where, cursor);
  MeshBuilder builder;
  const long long nv = header.elements[layout.vertex_element].count;
  {
    const size_t room = source.remaining_bytes();
    const auto bound = [&](int e) -> size_t {
      if (e < 0) return 0;
      const PlyElement& element = header.elements[e];
      return std::min<size_t>(element.count, room / min_instance_bytes<Source>(element));
    };
    builder.reserve(bound(layout.vertex_element), bound(layout.face_element));
  }

  std::vector<int> polygon;
  for (int e = 0; e < static_cast<int>(header.elements.size()); ++e) {
    const PlyElement& element = header.elements[e];
    cursor.element = &element.name;
    cursor.count = element.count;
    const int num_properties = static_cast<int>(element.properties.size());
    for (long long i = 0; i < element.count; ++i) {
      cursor.index = i;
      double xyz[3] = {0, 0, 0};
      polygon.clear();
      for (int p = 0; p < num_properties; ++p) {
        const PlyProperty& property = element.properties[p];
        if (e == layout.face_element && p == layout.indices) {
          const long long n = source.integer(property.count_type);
          if (n < 3) source.fail("face " + str(i) + " has " + str(n) + " vertices, needs at least 3");
          for (long long k = 0; k < n; ++k) {
            const long long index = source.integer(property.type);
            if (index < 0 || index >= nv)
              source.fail("face " + str(i) + " has vertex index " + str(index) + ", mesh has " +
                          str(nv) + " vertices");
            polygon.push_back(static_cast<int>(index));
          }
        } else if (property.is_list) {
          const long long n = source.integer(property.count_type);
          if (n < 0) source.fail(cursor.instance() + ": negative list length " + str(n));
          for (long long k = 0; k < n; ++k) source.skip(property.type);
        } else if (e == layout.vertex_element &&
                   (p == layout.coordinate[0] || p == layout.coordinate[1] || p == layout.coordinate[2])) {
          const int axis = p == layout.coordinate[0] ? 0 : p == layout.coordinate[1] ? 1 : 2;
          xyz[axis] = source.number(property.type);
        } else {
          source.skip(property.type);
        }
      }
      if (e == layout.vertex_element) {
        if (!all_finite(xyz)) source.fail("vertex " + str(i) + " has a non-finite coordinate");
        builder.add_vertex(xyz);
      } else if (e == layout.face_element) {
        builder.add_polygon(polygon, static_cast<int>(i));
      }
    }
  }
  return builder.finish(MeshFormat::kPly);
}

MeshFile read_ply(std::string_view bytes, const Where& where) {
  const PlyHeader header = read_ply_header(bytes, where);
  const PlyLayout layout = ply_layout(header, where);
  if (header.format == PlyFormat::kAscii)
    return read_ply_body<PlyAsciiSource>(bytes, header, layout, where);
  return read_ply_body<PlyBinarySource>(bytes, header, layout, where);
}

// ---------------------------------------------------------------------------------------------
// PLY output.

template <class T>
void put(std::string& out, T value) {
  char buffer[sizeof(T)];
  std::memcpy(buffer, &value, sizeof(T));
  if constexpr (std::endian::native == std::endian::big) std::reverse(buffer, buffer + sizeof(T));
  out.append(buffer, sizeof(T));
}

void check_scalar_names(const std::vector<std::pair<std::string, Eigen::VectorXd>>& scalars,
                        std::vector<std::string> taken, const char* element, Eigen::Index rows) {
  for (const auto& [name, values] : scalars) {
    const bool plain = !name.empty() && std::none_of(name.begin(), name.end(), [](char c) {
      return is_space(c) || c == '\n' || c < 0x21 || c > 0x7e;
    });
    if (!plain)
      throw invalid_argument(std::string("PLY ") + element + " scalar name " + quote_token(name) +
                             " must be non-empty printable text without spaces");
    if (std::find(taken.begin(), taken.end(), name) != taken.end())
      throw invalid_argument(std::string("PLY ") + element + " property '" + name +
                             "' is written twice");
    taken.push_back(name);
    if (values.size() != rows)
      throw invalid_argument(std::string("PLY ") + element + " scalar '" + name + "' has " +
                             str(values.size()) + " values, expected " + str(rows));
  }
}

}  // namespace

MeshFormat mesh_format_from_path(const std::string& path) {
  const std::string_view name = base_name(path);
  const size_t dot = name.find_last_of('.');
  std::string extension = dot == npos ? std::string() : std::string(name.substr(dot + 1));
  std::transform(extension.begin(), extension.end(), extension.begin(),
                 [](unsigned char c) { return static_cast<char>(std::tolower(c)); });
  if (extension == "off") return MeshFormat::kOff;
  if (extension == "obj") return MeshFormat::kObj;
  if (extension == "ply") return MeshFormat::kPly;
  throw invalid_argument(std::string(name) + ": unknown mesh format " +
                         (dot == npos ? std::string("(no extension)") : quote_token(name.substr(dot))) +
                         ", expected .off, .obj or .ply");
}

const char* mesh_format_name(MeshFormat format) {
  switch (format) {
    case MeshFormat::kOff: return "off";
    case MeshFormat::kObj: return "obj";
    case MeshFormat::kPly: return "ply";
  }
  return "unknown";
}

MeshFile read_mesh_bytes(std::string_view bytes, MeshFormat format, std::string_view name) {
  const Where where(name);
  // Editors on Windows may start text files with a UTF-8 byte order mark.
  constexpr std::string_view kByteOrderMark = "\xEF\xBB\xBF";
  if (format != MeshFormat::kPly && bytes.substr(0, 3) == kByteOrderMark) bytes.remove_prefix(3);
  switch (format) {
    case MeshFormat::kOff: return read_off(bytes, where);
    case MeshFormat::kObj: return read_obj(bytes, where);
    case MeshFormat::kPly: return read_ply(bytes, where);
  }
  throw invalid_argument(std::string(name) + ": unknown mesh format");
}

MeshFile read_mesh_file(const std::string& path) {
  const MeshFormat format = mesh_format_from_path(path);
  std::error_code status_error;
  const auto status = std::filesystem::status(path, status_error);
  // fopen succeeds on a directory and its "size" can be anything: refuse it by name.
  if (std::filesystem::is_directory(status))
    throw Error(ErrorKind::kNotFound, path + ": is a directory, not a mesh file");
  const std::unique_ptr<std::FILE, int (*)(std::FILE*)> file(std::fopen(path.c_str(), "rb"),
                                                             &std::fclose);
  if (!file) throw Error(ErrorKind::kNotFound, path + ": cannot open: " + std::strerror(errno));
  // One read of the whole file; the parsers then work on a string_view without copies. The
  // size is a hint only (the file may grow, or be a pipe): the loop reads to EOF.
  size_t capacity = 1 << 16;
  if (std::filesystem::is_regular_file(status)) {
    const auto size = std::filesystem::file_size(path, status_error);
    if (!status_error) capacity = static_cast<size_t>(size) + 1;  // +1 to see EOF in one read
  }
  // make_unique_for_overwrite: no zero-filling of a buffer that fread overwrites anyway.
  auto buffer = std::make_unique_for_overwrite<char[]>(capacity);
  size_t size = 0;
  while (true) {
    size += std::fread(buffer.get() + size, 1, capacity - size, file.get());
    if (size < capacity || std::ferror(file.get())) break;
    auto larger = std::make_unique_for_overwrite<char[]>(2 * capacity);
    std::memcpy(larger.get(), buffer.get(), size);
    buffer = std::move(larger);
    capacity *= 2;
  }
  if (std::ferror(file.get()))
    throw Error(ErrorKind::kNotFound, path + ": cannot read: " + std::strerror(errno));
  const std::string_view bytes(buffer.get(), size);
  return read_mesh_bytes(bytes, format, base_name(path));
}

std::string ply_bytes(const Mesh& mesh, const PlyProperties& properties) {
  const Eigen::Index nv = mesh.vertices.rows();
  const Eigen::Index nf = mesh.faces.rows();
  if (!mesh.vertices.allFinite())
    throw invalid_argument("PLY output: mesh has a non-finite vertex coordinate");
  for (Eigen::Index f = 0; f < nf; ++f)
    for (int k = 0; k < 3; ++k)
      if (mesh.faces(f, k) < 0 || mesh.faces(f, k) >= nv)
        throw invalid_argument("PLY output: face " + str(f) + " has vertex index " +
                               str(mesh.faces(f, k)) + ", mesh has " + str(nv) + " vertices");
  const bool vertex_colors = properties.vertex_colors.rows() > 0;
  const bool face_colors = properties.face_colors.rows() > 0;
  if (vertex_colors && properties.vertex_colors.rows() != nv)
    throw invalid_argument("PLY output: " + str(properties.vertex_colors.rows()) +
                           " vertex colours for " + str(nv) + " vertices");
  if (face_colors && properties.face_colors.rows() != nf)
    throw invalid_argument("PLY output: " + str(properties.face_colors.rows()) +
                           " face colours for " + str(nf) + " faces");
  check_scalar_names(properties.vertex_scalars, {"x", "y", "z", "red", "green", "blue"}, "vertex", nv);
  check_scalar_names(properties.face_scalars, {"vertex_indices", "red", "green", "blue"}, "face", nf);

  std::string out = "ply\nformat binary_little_endian 1.0\ncomment written by srd\n";
  out += "element vertex " + str(nv) + "\n";
  out += "property double x\nproperty double y\nproperty double z\n";
  if (vertex_colors) out += "property uchar red\nproperty uchar green\nproperty uchar blue\n";
  for (const auto& scalar : properties.vertex_scalars) out += "property float " + scalar.first + "\n";
  out += "element face " + str(nf) + "\n";
  out += "property list uchar int vertex_indices\n";
  if (face_colors) out += "property uchar red\nproperty uchar green\nproperty uchar blue\n";
  for (const auto& scalar : properties.face_scalars) out += "property float " + scalar.first + "\n";
  out += "end_header\n";

  const size_t vertex_bytes = 24 + (vertex_colors ? 3 : 0) + 4 * properties.vertex_scalars.size();
  const size_t face_bytes = 13 + (face_colors ? 3 : 0) + 4 * properties.face_scalars.size();
  out.reserve(out.size() + nv * vertex_bytes + nf * face_bytes);
  for (Eigen::Index v = 0; v < nv; ++v) {
    for (int k = 0; k < 3; ++k) put<double>(out, mesh.vertices(v, k));
    if (vertex_colors)
      for (int k = 0; k < 3; ++k) put<std::uint8_t>(out, properties.vertex_colors(v, k));
    for (const auto& scalar : properties.vertex_scalars) put<float>(out, static_cast<float>(scalar.second[v]));
  }
  for (Eigen::Index f = 0; f < nf; ++f) {
    put<std::uint8_t>(out, 3);
    for (int k = 0; k < 3; ++k) put<std::int32_t>(out, mesh.faces(f, k));
    if (face_colors)
      for (int k = 0; k < 3; ++k) put<std::uint8_t>(out, properties.face_colors(f, k));
    for (const auto& scalar : properties.face_scalars) put<float>(out, static_cast<float>(scalar.second[f]));
  }
  return out;
}

void write_ply(const std::string& path, const Mesh& mesh, const PlyProperties& properties) {
  const std::string bytes = ply_bytes(mesh, properties);
  const std::unique_ptr<std::FILE, int (*)(std::FILE*)> file(std::fopen(path.c_str(), "wb"),
                                                             &std::fclose);
  if (!file)
    throw Error(ErrorKind::kNotFound, path + ": cannot open for writing: " + std::strerror(errno));
  // A short write or a failing close (full disk, quota) leaves a broken file: report it.
  if (std::fwrite(bytes.data(), 1, bytes.size(), file.get()) != bytes.size() ||
      std::fflush(file.get()) != 0)
    throw Error(ErrorKind::kResourceExhausted, path + ": write failed: " + std::strerror(errno));
}

}  // namespace srd
