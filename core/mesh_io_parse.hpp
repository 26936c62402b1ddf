#pragma once
// Internal to the mesh readers (core/mesh_io_off.cpp, mesh_io_obj.cpp, mesh_io_ply.cpp): the
// messages, numbers, tokens and lines they parse with, and the MeshBuilder they fill. Callers
// use core/mesh_io.hpp.

#include <algorithm>
#include <cstddef>
#include <limits>
#include <string>
#include <string_view>
#include <utility>
#include <vector>

#include <Eigen/Core>

#include "core/error.hpp"
#include "core/mesh_io.hpp"

namespace srd::internal {

inline constexpr size_t npos = std::string_view::npos;
inline constexpr long long kMaxCount = std::numeric_limits<int>::max();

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
std::string quote_token(std::string_view token);

inline std::string str(long long value) { return std::to_string(value); }

// Numbers. std::from_chars is locale-independent and allocation-free: the reason a 20k-vertex
// OFF file loads in milliseconds rather than the tens of milliseconds of iostream extraction.
// A leading '+' is accepted; the whole token must be the number.
bool parse_double(std::string_view token, double& value);
bool parse_integer(std::string_view token, long long& value);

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

  // docs/design.md §1: polygons become the fan (0, i, i+1); every triangle remembers its file face.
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

bool all_finite(const double (&xyz)[3]);

// A count from a header: a non-negative integer that fits the int ids of Mesh.
long long parse_count(std::string_view token, const char* what, const Where& where, int line);

// The x y z of vertex `vertex` from the next three tokens of a text line (OFF, OBJ), finite.
void parse_xyz(Tokens& tokens, long long vertex, const Where& where, int line, double (&xyz)[3]);

// The readers, one per format (core/mesh_io_<format>.cpp); `where` names the file in messages.
MeshFile read_off(std::string_view text, const Where& where);
MeshFile read_obj(std::string_view text, const Where& where);
MeshFile read_ply(std::string_view bytes, const Where& where);

}  // namespace srd::internal
