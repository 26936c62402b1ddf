// PLY reader (core/mesh_io.hpp): ascii and binary (both endiannesses), one body reader over two
// sources of values. The element order of the header is honoured; vertex x, y, z and the face
// list vertex_indices (or vertex_index) are read, every other element and property skipped.

#include <algorithm>
#include <bit>
#include <cstdint>
#include <cstring>
#include <string>
#include <string_view>
#include <vector>

#include "core/mesh_io_parse.hpp"

namespace srd::internal {
namespace {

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

PlyFormat parse_ply_format(Tokens& tokens, const Where& where, int line) {
  std::string_view name;
  tokens.next(name);
  if (name == "ascii") return PlyFormat::kAscii;
  if (name == "binary_little_endian") return PlyFormat::kBinaryLittleEndian;
  if (name == "binary_big_endian") return PlyFormat::kBinaryBigEndian;
  where.fail(line, "unknown format " + quote_token(name));
}

PlyElement parse_ply_element(Tokens& tokens, const Where& where, int line) {
  std::string_view name, count;
  if (!tokens.next(name) || !tokens.next(count)) where.fail(line, "element line needs a name and a count");
  PlyElement element;
  element.name = std::string(name);
  element.count = parse_count(count, "element count", where, line);
  return element;
}

// "property TYPE NAME" or "property list COUNT_TYPE ITEM_TYPE NAME".
PlyProperty parse_ply_property(Tokens& tokens, const Where& where, int line) {
  PlyProperty property;
  std::string_view a, b, c, d;
  if (!tokens.next(a)) where.fail(line, "property line needs a type and a name");
  if (a != "list") {
    if (!parse_ply_type(a, property.type)) where.fail(line, "unknown property type " + quote_token(a));
    if (!tokens.next(b)) where.fail(line, "property line needs a type and a name");
    property.name = std::string(b);
    return property;
  }
  if (!tokens.next(b) || !tokens.next(c) || !tokens.next(d))
    where.fail(line, "list property needs a count type, an item type and a name");
  property.is_list = true;
  if (!parse_ply_type(b, property.count_type)) where.fail(line, "unknown property type " + quote_token(b));
  if (!is_integer_type(property.count_type))
    where.fail(line, "list count type " + std::string(b) + " of " + quote_token(d) + " is not an integer type");
  if (!parse_ply_type(c, property.type)) where.fail(line, "unknown property type " + quote_token(c));
  property.name = std::string(d);
  return property;
}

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
      if (keyword != "ply" || !tokens.empty()) where.fail(1, "not a PLY file: the first line must be 'ply'");
    } else if (keyword == "format") {
      header.format = parse_ply_format(tokens, where, line_number);
      has_format = true;
    } else if (keyword == "comment" || keyword == "obj_info" || keyword.empty()) {
      continue;
    } else if (keyword == "element") {
      header.elements.push_back(parse_ply_element(tokens, where, line_number));
    } else if (keyword == "property") {
      if (header.elements.empty()) where.fail(line_number, "property line before any element");
      header.elements.back().properties.push_back(parse_ply_property(tokens, where, line_number));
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

// Reserves no more than the body can hold, so a lying header cannot make us allocate gigabytes
// before the truncation is found.
template <class Source>
void reserve_within(MeshBuilder& builder, const Source& source, const PlyHeader& header, const PlyLayout& layout) {
  const size_t room = source.remaining_bytes();
  const auto bound = [&](int e) -> size_t {
    if (e < 0) return 0;
    const PlyElement& element = header.elements[e];
    return std::min<size_t>(element.count, room / min_instance_bytes<Source>(element));
  };
  builder.reserve(bound(layout.vertex_element), bound(layout.face_element));
}

// The vertex_indices list of face i: at least 3, each in [0, nv).
template <class Source>
void read_face_indices(Source& source, const PlyProperty& property, long long i, long long nv,
                       std::vector<int>& polygon) {
  const long long n = source.integer(property.count_type);
  if (n < 3) source.fail("face " + str(i) + " has " + str(n) + " vertices, needs at least 3");
  for (long long k = 0; k < n; ++k) {
    const long long index = source.integer(property.type);
    if (index < 0 || index >= nv)
      source.fail("face " + str(i) + " has vertex index " + str(index) + ", mesh has " + str(nv) + " vertices");
    polygon.push_back(static_cast<int>(index));
  }
}

template <class Source>
MeshFile read_ply_body(std::string_view bytes, const PlyHeader& header, const PlyLayout& layout,
                       const Where& where) {
  PlyCursor cursor;
  Source source(bytes, header, where, cursor);
  MeshBuilder builder;
  reserve_within(builder, source, header, layout);
  const long long nv = header.elements[layout.vertex_element].count;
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
          read_face_indices(source, property, i, nv, polygon);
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

}  // namespace

MeshFile read_ply(std::string_view bytes, const Where& where) {
  const PlyHeader header = read_ply_header(bytes, where);
  const PlyLayout layout = ply_layout(header, where);
  if (header.format == PlyFormat::kAscii)
    return read_ply_body<PlyAsciiSource>(bytes, header, layout, where);
  return read_ply_body<PlyBinarySource>(bytes, header, layout, where);
}

}  // namespace srd::internal
