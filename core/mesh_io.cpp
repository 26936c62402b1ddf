// Mesh files (core/mesh_io.hpp): the format by extension, the file read, the dispatch to the
// reader of each format (core/mesh_io_off.cpp, mesh_io_obj.cpp, mesh_io_ply.cpp), and the PLY
// writer.

#include "core/mesh_io.hpp"

#include <algorithm>
#include <bit>
#include <cctype>
#include <cerrno>
#include <cstdint>
#include <cstdio>
#include <cstring>
#include <filesystem>
#include <memory>
#include <system_error>

#include "core/error.hpp"
#include "core/mesh_io_parse.hpp"

namespace srd {
namespace {

using internal::is_space;
using internal::npos;
using internal::quote_token;
using internal::str;
using internal::Where;

std::string_view base_name(std::string_view path) {
  const size_t slash = path.find_last_of('/');
  return slash == npos ? path : path.substr(slash + 1);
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


std::string ply_header(Eigen::Index nv, Eigen::Index nf, const PlyProperties& properties) {
  constexpr const char* kColors = "property uchar red\nproperty uchar green\nproperty uchar blue\n";
  std::string out = "ply\nformat binary_little_endian 1.0\ncomment written by srd\n";
  out += "element vertex " + str(nv) + "\n";
  out += "property double x\nproperty double y\nproperty double z\n";
  if (properties.vertex_colors.rows() > 0) out += kColors;
  for (const auto& scalar : properties.vertex_scalars) out += "property float " + scalar.first + "\n";
  out += "element face " + str(nf) + "\n";
  out += "property list uchar int vertex_indices\n";
  if (properties.face_colors.rows() > 0) out += kColors;
  for (const auto& scalar : properties.face_scalars) out += "property float " + scalar.first + "\n";
  return out + "end_header\n";
}

// kInvalidArgument for what write_ply (core/mesh_io.hpp) cannot write.
void check_ply_output(const Mesh& mesh, const PlyProperties& properties) {
  const Eigen::Index nv = mesh.vertices.rows();
  const Eigen::Index nf = mesh.faces.rows();
  if (!mesh.vertices.allFinite())
    throw invalid_argument("PLY output: mesh has a non-finite vertex coordinate");
  for (Eigen::Index f = 0; f < nf; ++f)
    for (int k = 0; k < 3; ++k)
      if (mesh.faces(f, k) < 0 || mesh.faces(f, k) >= nv)
        throw invalid_argument("PLY output: face " + str(f) + " has vertex index " +
                               str(mesh.faces(f, k)) + ", mesh has " + str(nv) + " vertices");
  if (properties.vertex_colors.rows() > 0 && properties.vertex_colors.rows() != nv)
    throw invalid_argument("PLY output: " + str(properties.vertex_colors.rows()) +
                           " vertex colours for " + str(nv) + " vertices");
  if (properties.face_colors.rows() > 0 && properties.face_colors.rows() != nf)
    throw invalid_argument("PLY output: " + str(properties.face_colors.rows()) +
                           " face colours for " + str(nf) + " faces");
  check_scalar_names(properties.vertex_scalars, {"x", "y", "z", "red", "green", "blue"}, "vertex", nv);
  check_scalar_names(properties.face_scalars, {"vertex_indices", "red", "green", "blue"}, "face", nf);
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
    case MeshFormat::kOff: return internal::read_off(bytes, where);
    case MeshFormat::kObj: return internal::read_obj(bytes, where);
    case MeshFormat::kPly: return internal::read_ply(bytes, where);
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
  check_ply_output(mesh, properties);
  const Eigen::Index nv = mesh.vertices.rows();
  const Eigen::Index nf = mesh.faces.rows();
  const bool vertex_colors = properties.vertex_colors.rows() > 0;
  const bool face_colors = properties.face_colors.rows() > 0;
  std::string out = ply_header(nv, nf, properties);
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
