#pragma once
// Mesh files: read OFF, OBJ, PLY (ascii, binary little/big endian); write PLY (binary).
//
// Faces with more than 3 vertices are fan-triangulated (0,i,i+1). OBJ: only v and f records are
// read (v/vt/vn index forms accepted, negative indices resolved, vt/vn ignored).
// PLY: float/double (and other numeric) vertex x,y,z; face list "vertex_indices" or
// "vertex_index" with uchar/ushort/int/uint counts and int/uint (or any integer) indices;
// other elements and properties are skipped.
//
// Errors throw srd::Error: kNotFound when the file cannot be opened, kInvalidArgument for
// everything malformed, with a message naming the file and the line (text formats) or the
// element (binary PLY), e.g. "8.off:1205: face 1203 has vertex index 99123, mesh has 11015
// vertices", "a.ply: file truncated in vertex 17 of 120". Index range and NaN/Inf coordinates
// are checked here, since they are what a file can get wrong before it is a mesh.
// Element ids in messages are 0-based (as every id in srd); lines are 1-based; an OBJ index is
// quoted as written in the file.
//
// Format details (choices where the formats are loose):
//   OFF: header keyword [ST][C][N]OFF, counts "V F [E]" on the keyword line or the next; '#'
//        comments anywhere. A vertex line is x y z and whatever follows (colour, normal,
//        texture coordinates of the COFF/NOFF/STOFF variants) is ignored; likewise a face
//        colour after the indices. nOFF/4OFF (not 3D) and "OFF BINARY" are rejected by name.
//   OBJ: positive indices may refer to vertices defined later in the file; line continuation
//        ('\') is not supported.
//   PLY: the element order of the header is honoured; a missing face element gives a mesh
//        without faces (a point cloud; prepare_mesh rejects it), list counts must be integers.
//   A UTF-8 byte order mark before OFF/OBJ text is skipped.

#include <string>
#include <string_view>
#include <utility>
#include <vector>

#include "core/mesh.hpp"

namespace srd {

enum class MeshFormat { kOff, kObj, kPly };

// By file extension (.off, .obj, .ply; case-insensitive); throws kInvalidArgument otherwise.
MeshFormat mesh_format_from_path(const std::string& path);
const char* mesh_format_name(MeshFormat format);  // "off", "obj", "ply"

struct MeshFile {
  Mesh mesh;
  std::vector<int> input_face;  // for each triangle: the 0-based face element of the file
  MeshFormat format = MeshFormat::kOff;
};

MeshFile read_mesh_file(const std::string& path);
// The same from bytes in memory (the server receives files this way); `name` prefixes messages.
MeshFile read_mesh_bytes(std::string_view bytes, MeshFormat format, std::string_view name);
inline Mesh read_mesh(const std::string& path) { return read_mesh_file(path).mesh; }

// Extra per-element data for PLY output. Each member is empty or has one row per element.
struct PlyProperties {
  Eigen::Matrix<unsigned char, Eigen::Dynamic, 3> vertex_colors;  // red, green, blue
  std::vector<std::pair<std::string, Eigen::VectorXd>> vertex_scalars;  // written as float
  Eigen::Matrix<unsigned char, Eigen::Dynamic, 3> face_colors;
  std::vector<std::pair<std::string, Eigen::VectorXd>> face_scalars;
};

// Binary little-endian PLY: double x,y,z; int vertex_indices with uchar count; then, when
// present, uchar red/green/blue and one float property per scalar, in that order, for vertices
// and faces alike. kInvalidArgument for inconsistent input (row counts, scalar names that are
// empty, contain spaces or repeat a standard property, a face index out of range, a non-finite
// position); write_ply: kNotFound when the file cannot be created, kResourceExhausted when the
// write fails (full disk).
void write_ply(const std::string& path, const Mesh& mesh, const PlyProperties& properties = {});
std::string ply_bytes(const Mesh& mesh, const PlyProperties& properties = {});

}  // namespace srd
