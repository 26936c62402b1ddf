#include "client/eval/shrec.hpp"

#include <filesystem>
#include <fstream>
#include <sstream>

#include "core/error.hpp"

namespace srd::eval {
namespace {

std::ifstream open_or_throw(const std::string& path) {
  std::ifstream in(path);
  if (!in) throw Error(ErrorKind::kNotFound, "cannot read " + path);
  return in;
}

std::vector<double> bracket_numbers(const std::string& line) {
  const auto open = line.find('['), close = line.rfind(']');
  std::vector<double> out;
  if (open == std::string::npos || close == std::string::npos || close < open) return out;
  std::string inner = line.substr(open + 1, close - open - 1);
  for (char& c : inner)
    if (c == ',') c = ' ';
  std::istringstream s(inner);
  double x;
  while (s >> x) out.push_back(x);
  return out;
}

}  // namespace

const std::vector<ShrecClass>& shrec_classes() {
  static const std::vector<ShrecClass> classes = [] {
    std::vector<ShrecClass> c = {{1, "human", 0},  {10, "hand", 0},    {15, "armadillo", 0}, {3, "glasses", 0},
                                 {4, "airplane", 0}, {5, "ant", 0},    {9, "teddy", 0},      {11, "plier", 0},
                                 {12, "fish", 0},  {13, "bird", 0},    {20, "fourleg", 0}};
    for (auto& k : c) k.first_mesh = (k.id - 1) * 20 + 1;
    return c;
  }();
  return classes;
}

const ShrecClass& shrec_class(const std::string& name) {
  for (const auto& c : shrec_classes())
    if (c.name == name) return c;
  throw invalid_argument("unknown SHREC'07 class '" + name + "'");
}

int shrec_class_of_mesh(int mesh) { return (mesh - 1) / 20 + 1; }

ShrecData::ShrecData(std::string root) : root_(std::move(root)) {
  if (!std::filesystem::exists(root_ + "/meshes/1.off"))
    throw Error(ErrorKind::kNotFound, "SHREC'07 data not found: " + root_ + "/meshes/1.off (pass --data)");
}

std::string ShrecData::mesh_path(int mesh) const { return root_ + "/meshes/" + std::to_string(mesh) + ".off"; }

std::vector<int> ShrecData::labels(int mesh) const {
  auto in = open_or_throw(root_ + "/corrs/" + std::to_string(mesh) + ".vts");
  std::vector<int> out;
  std::string line;
  while (std::getline(in, line)) {
    std::istringstream s(line);
    int id;
    if (s >> id) out.push_back(id);
  }
  return out;
}

std::vector<int> ShrecData::label_vertices(int mesh, const PreparedMesh& prepared,
                                           const std::vector<int>& which) const {
  const std::vector<int> input = labels(mesh);
  std::vector<int> out;
  if (which.empty()) {
    for (int id : input) out.push_back(prepared.to_mesh_vertex(id));
    return out;
  }
  for (int label : which) {
    if (label < 0 || label >= static_cast<int>(input.size()))
      throw invalid_argument("mesh " + std::to_string(mesh) + " has no label " + std::to_string(label));
    out.push_back(prepared.to_mesh_vertex(input[label]));
  }
  return out;
}

std::vector<int> ShrecData::symmetric_label(int class_id) const {
  const std::string base = root_ + "/corrs/c" + std::to_string(class_id);
  int count = 0;
  {
    auto info = open_or_throw(base + ".info");
    std::string line;
    while (std::getline(info, line))
      if (line.find(':') != std::string::npos) ++count;
  }
  std::vector<int> partner(count);
  for (int i = 0; i < count; ++i) partner[i] = i;
  auto sym = open_or_throw(base + ".sym.info");
  std::string line;
  while (std::getline(sym, line)) {
    std::istringstream s(line);
    std::vector<int> orbit;
    int x;
    while (s >> x) orbit.push_back(x);
    if (orbit.size() == 2 && orbit[0] < count && orbit[1] < count) {
      partner[orbit[0]] = orbit[1];
      partner[orbit[1]] = orbit[0];
    } else if (orbit.size() > 2) {
      throw invalid_argument(base + ".sym.info: orbit of " + std::to_string(orbit.size()) + " labels");
    }
  }
  return partner;
}

std::vector<std::pair<int, int>> ShrecData::bim_pairs() const {
  auto in = open_or_throw(root_ + "/bim/Corr_SHREC.query");
  std::vector<int> meshes;
  std::string tag;
  int k, i;
  while (in >> tag >> k >> i) {
    if (tag != "SHREC") throw invalid_argument("Corr_SHREC.query: unexpected '" + tag + "'");
    meshes.push_back((k - 1) * 20 + i);
  }
  std::vector<std::pair<int, int>> out;
  for (size_t j = 0; j + 1 < meshes.size(); j += 2) out.emplace_back(meshes[j], meshes[j + 1]);
  return out;
}

std::pair<std::vector<double>, double> ShrecData::bim_result(int source, int target) const {
  const std::string path = root_ + "/bim/results/BenchResult_BlendedMap_" + std::to_string(source) + "_to_" +
                           std::to_string(target) + ".txt";
  auto in = open_or_throw(path);
  std::string line;
  bool in_stats = false;
  std::vector<double> errors;
  double time = -1;
  while (std::getline(in, line)) {
    if (!line.empty() && line[0] != '\t' && line[0] != ' ') {
      in_stats = line.rfind("Stats:", 0) == 0;
      continue;
    }
    if (!in_stats) continue;
    if (line.find("PerSampleErrors") != std::string::npos) errors = bracket_numbers(line);
    else if (line.find("\tTime\t") != std::string::npos || line.find("\tTime[") != std::string::npos) {
      const auto t = bracket_numbers(line);
      if (!t.empty()) time = t[0];
    }
  }
  if (errors.empty()) throw invalid_argument(path + ": no Stats PerSampleErrors");
  return {errors, time};
}

bool ShrecData::bim_flipped(int source, int target) const {
  const std::string path = root_ + "/bim/results/BenchResult_BlendedMap_" + std::to_string(source) + "_to_" +
                           std::to_string(target) + ".txt";
  auto in = open_or_throw(path);
  std::string line;
  bool in_section = false;
  while (std::getline(in, line)) {
    if (!line.empty() && line[0] != '\t' && line[0] != ' ') {
      in_section = line.rfind("StatsWithFlip:", 0) == 0;
      continue;
    }
    if (in_section && line.find("Flipped") != std::string::npos) return line.find("true") != std::string::npos;
  }
  throw invalid_argument(path + ": no StatsWithFlip Flipped");
}

}  // namespace srd::eval
