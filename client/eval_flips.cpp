// srd eval flips: left-right flips on shapes never used to choose a parameter (issue 22,
// docs/flips.md). Two sets, each matched pair by pair with the default options and the
// alternatives:
//   poses     — the generated humanoid (level 3, 14,466 vertices, bilaterally symmetric but for
//               the thumb) standing, bent, sitting, crouching and crossed (core/shapes.hpp
//               named_pose), each also open (hands and feet cut off: cut_landmarks), every
//               ordered pair of distinct shapes. The truth is the shared vertex ids; a pair is
//               flipped when the images lie closer, on average over every source vertex, to the
//               true vertices' mirror partners than to the true vertices (distances in the zero
//               pose, in units of the body's height).
//   remeshed  — the 18 BIM human pairs of SHREC'07 with both meshes remeshed to 0.5× and to 2×
//               the vertices (client/eval/remesh.hpp, the labelled vertices kept in place),
//               judged by the KLF11 protocol (client/eval/klf11.hpp) as srd eval correspondence.
// Per method: flipped pairs, the mean error, the pairs the detector flags, and for +repair what
// the repair fixed and broke.

#include <algorithm>
#include <atomic>
#include <cmath>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <functional>
#include <map>
#include <memory>
#include <mutex>
#include <string>
#include <utility>
#include <vector>

#include <nlohmann/json.hpp>
#include <tbb/parallel_for.h>
#include <tuple>

#include "client/commands.hpp"
#include "client/eval/exact_geodesic.hpp"
#include "client/eval/klf11.hpp"
#include "client/eval/remesh.hpp"
#include "client/eval/shrec.hpp"
#include "client/eval_commands.hpp"
#include "core/consensus.hpp"
#include "core/error.hpp"
#include "core/features.hpp"
#include "core/flip_repair.hpp"
#include "core/matcher.hpp"
#include "core/mesh_check.hpp"
#include "core/mesh_io.hpp"
#include "core/orientation_consistency.hpp"
#include "core/shapes.hpp"

namespace srd::cli {
namespace {

using json = nlohmann::ordered_json;

struct FlipsArgs {
  std::string data = std::string(SRD_DATA_DIR) + "/shrec07";
  std::string out, table;
  std::vector<std::string> sets = {"poses", "remeshed"};
  std::vector<std::string> methods = {"paper", "partial", "paper+repair", "partial+repair", "partial+consensus"};
  std::string cache;  // remeshed meshes: read from / written to this folder when given
  int subdivisions = 3;
  double cut_radius = 0.12;
  int steiner_points = 1;  // the remeshed targets' evaluation geodesics (srd eval correspondence: 3)
  double limb_frame_side = MatchOptions{}.limb_frame_side;  // the matcher's limbs' frame (0: off)
  int limb_frame_extremes = MatchOptions{}.limb_frame_extremes;
};

struct Method {
  std::string name;
  MatchMethod method = MatchMethod::kPaper;
  bool repair = false, consensus = false;
};

Method parse_method(const std::string& name) {
  Method m{name};
  const auto plus = name.find('+');
  m.method = parse_match_method(name.substr(0, plus));
  if (plus != std::string::npos) {
    const std::string modifier = name.substr(plus + 1);
    if (modifier == "repair") m.repair = true;
    else if (modifier == "consensus") m.consensus = true;
    else throw invalid_argument("--methods: '" + name + "': '+" + modifier + "' is not +repair or +consensus");
  }
  return m;
}

// One shape of a set: its features and what the set's truth needs.
struct SetShape {
  std::string name;
  ShapeFeatures features;
  std::vector<int> original;       // poses: per input vertex its humanoid id
  std::vector<int> labels;         // remeshed: prepared vertex per label
  Eigen::MatrixXd label_distances;  // remeshed: V × labels (Steiner geodesics)
};

struct PairResult {
  int source = 0, target = 0;
  double consistency = 0;
  bool flipped = false;
  double mean_error = 0;
  // +repair
  bool flagged = false, direct_flipped = false;
  int kept = -1;
};

// Per set: its shapes, its pairs, and how one map is judged (flipped, mean error).
struct TestSet {
  std::string name;
  std::vector<SetShape> shapes;
  std::vector<std::pair<int, int>> pairs;
  std::function<std::pair<bool, double>(const std::vector<SetShape>&, int, int, const std::vector<int>&)> judge;  // shapes, s, t, dense (prepared)
};

// ---- poses

TestSet poses_set(const FlipsArgs& args) {
  TestSet set{"poses", {}, {}, {}};
  HumanoidPose bent;
  bent.left_shoulder = 0.5, bent.right_shoulder = -0.3, bent.left_elbow = 0.7, bent.right_elbow = 0.4;
  bent.left_hip = 0.4, bent.right_hip = -0.3, bent.left_knee = 0.6, bent.right_knee = 0.3, bent.neck = 0.2;
  const std::vector<std::pair<std::string, HumanoidPose>> poses = {
      {"standing", {}}, {"bent", bent}, {"sitting", named_pose("sitting")}, {"crouching", named_pose("crouching")},
      {"crossed", named_pose("crossed")}};
  const Humanoid rest = humanoid({.subdivisions = args.subdivisions, .pose = {}});
  auto reflection = std::make_shared<std::vector<int>>(rest.mesh.num_vertices());
  const Eigen::MatrixXd& x = rest.mesh.vertices;
  tbb::parallel_for(0, static_cast<int>(x.rows()), [&](int v) {
    const Eigen::RowVector3d r(-x(v, 0), x(v, 1), x(v, 2));
    Eigen::Index best = 0;
    (x.rowwise() - r).rowwise().squaredNorm().minCoeff(&best);
    (*reflection)[v] = static_cast<int>(best);
  });
  set.shapes.resize(2 * poses.size());
  tbb::parallel_for(0, static_cast<int>(set.shapes.size()), [&](int i) {
    const auto& [name, pose] = poses[i / 2];
    const Humanoid h = humanoid({.subdivisions = args.subdivisions, .pose = pose});
    SetShape& s = set.shapes[i];
    Mesh mesh = h.mesh;
    std::vector<int> original(mesh.num_vertices());
    for (int v = 0; v < mesh.num_vertices(); ++v) original[v] = v;
    s.name = name;
    if (i % 2 == 1) {
      CutHumanoid cut = cut_landmarks(h, {Landmark::kLeftHand, Landmark::kRightHand, Landmark::kLeftFoot,
                                          Landmark::kRightFoot}, args.cut_radius);
      mesh = std::move(cut.mesh);
      original = std::move(cut.kept_vertex);
      s.name += "-open";
    }
    s.features = compute_features(prepare_mesh(mesh));
    for (int v : s.features.input_vertex) s.original.push_back(original[v]);  // per prepared vertex
  });
  for (int a = 0; a < static_cast<int>(set.shapes.size()); ++a)
    for (int b = 0; b < static_cast<int>(set.shapes.size()); ++b)
      if (a != b) set.pairs.emplace_back(a, b);
  const double height = x.col(2).maxCoeff() - x.col(2).minCoeff();
  set.judge = [x, reflection, height](const std::vector<SetShape>& shapes, int s, int t, const std::vector<int>& dense) {
    double error = 0, symmetric = 0;
    for (size_t v = 0; v < dense.size(); ++v) {
      const int truth = shapes[s].original[v], image = shapes[t].original[dense[v]];
      error += (x.row(image) - x.row(truth)).norm();
      symmetric += (x.row(image) - x.row((*reflection)[truth])).norm();
    }
    return std::pair<bool, double>{symmetric < error, error / dense.size() / height};
  };
  return set;
}

// ---- remeshed

// The BIM human meshes remeshed to `resolution`, labels kept (cached as OFF + labels when asked).
TestSet remeshed_set(const FlipsArgs& args, const eval::ShrecData& data, double resolution) {
  char name[32];
  std::snprintf(name, sizeof name, "remeshed-%gx", resolution);
  TestSet set{name, {}, {}, {}};
  std::vector<std::pair<int, int>> bim;
  for (const auto& p : data.bim_pairs())
    if (eval::shrec_class_of_mesh(p.first) == 1) bim.push_back(p);
  std::map<int, int> index;
  std::vector<int> meshes;
  for (const auto& [s, t] : bim)
    for (int m : {s, t})
      if (!index.count(m)) index[m] = static_cast<int>(meshes.size()), meshes.push_back(m);
  set.shapes.resize(meshes.size());
  tbb::parallel_for(0, static_cast<int>(meshes.size()), [&](int i) {
    const int m = meshes[i];
    Mesh mesh;
    std::vector<int> labels;
    const std::string base = args.cache.empty() ? "" : args.cache + "/" + std::to_string(m) + "_" + name;
    if (!base.empty() && std::filesystem::exists(base + ".ply") && std::filesystem::exists(base + ".labels")) {
      mesh = read_mesh(base + ".ply");
      std::ifstream in(base + ".labels");
      for (int v; in >> v;) labels.push_back(v);
    } else {
      const Mesh input = read_mesh(data.mesh_path(m));
      const eval::Remeshed r = eval::remesh_keeping(input, data.labels(m), resolution);
      mesh = r.mesh;
      labels = r.kept;
      if (!base.empty()) {
        write_ply(base + ".ply", mesh);
        std::ofstream out(base + ".labels");
        for (int v : labels) out << v << "\n";
      }
    }
    const PreparedMesh prepared = prepare_mesh(mesh);
    SetShape& s = set.shapes[i];
    s.name = std::to_string(m);
    s.features = compute_features(prepared);
    for (int v : labels) s.labels.push_back(prepared.to_mesh_vertex(v));
    s.label_distances = eval::SteinerGeodesicDistance(prepared.mesh, args.steiner_points).distances(s.labels);
  });
  for (const auto& [s, t] : bim) set.pairs.emplace_back(index[s], index[t]);
  auto symmetric = std::make_shared<std::vector<int>>(data.symmetric_label(1));
  set.judge = [symmetric](const std::vector<SetShape>& shapes, int s, int t, const std::vector<int>& dense) {
    const eval::PairErrors e = eval::pair_errors(dense, shapes[s].labels, shapes[t].label_distances, *symmetric);
    return std::pair<bool, double>{e.flipped, e.mean_error};
  };
  return set;
}

// ---- matching

PairResult match_pair(const TestSet& set, int p, const Method& method, const FlipsArgs& args) {
  const auto [s, t] = set.pairs[p];
  const ShapeFeatures &fs = set.shapes[s].features, &ft = set.shapes[t].features;
  MatchOptions options;
  options.method = method.method;
  options.dense = true;
  options.limb_frame_side = args.limb_frame_side;
  options.limb_frame_extremes = args.limb_frame_extremes;
  PairResult out{s, t};
  MatchResult r;
  if (method.consensus) {
    std::vector<const ShapeFeatures*> through;
    for (int x = 0; x < static_cast<int>(set.shapes.size()); ++x)
      if (x != s && x != t) through.push_back(&set.shapes[x].features);
    r = consensus_match(fs, ft, through, options).match;
  } else {
    r = Matcher(options).match(fs, ft);
  }
  if (method.repair) {
    out.direct_flipped = set.judge(set.shapes, s, t, r.dense).first;
    FlipRepair repaired = repair_flips(fs, ft, options, std::move(r));
    out.flagged = repaired.flagged;
    out.kept = repaired.kept;
    r = std::move(repaired.match);
  }
  out.consistency = r.orientation_consistency;
  std::tie(out.flipped, out.mean_error) = set.judge(set.shapes, s, t, r.dense);
  if (!method.repair) out.direct_flipped = out.flipped;
  return out;
}

json set_json(const TestSet& set, const std::vector<Method>& methods, const FlipsArgs& args, std::string& table) {
  std::vector<std::vector<PairResult>> results(methods.size(), std::vector<PairResult>(set.pairs.size()));
  tbb::parallel_for(0, static_cast<int>(methods.size() * set.pairs.size()), [&](int i) {
    const int m = i / static_cast<int>(set.pairs.size()), p = i % static_cast<int>(set.pairs.size());
    results[m][p] = match_pair(set, p, methods[m], args);
  });
  json out = json::object();
  for (size_t m = 0; m < methods.size(); ++m) {
    int flipped = 0, flagged = 0, flagged_flipped = 0, fixed = 0, broke = 0;
    double error = 0;
    json pairs = json::array();
    for (const PairResult& r : results[m]) {
      flipped += r.flipped;
      const bool flag = r.consistency < 0.5;
      flagged += flag;
      flagged_flipped += flag && r.flipped;
      fixed += r.direct_flipped && !r.flipped;
      broke += !r.direct_flipped && r.flipped;
      error += r.mean_error;
      pairs.push_back({{"source", set.shapes[r.source].name}, {"target", set.shapes[r.target].name},
                       {"flipped", r.flipped}, {"mean_error", r.mean_error},
                       {"orientation_consistency", std::isfinite(r.consistency) ? json(r.consistency) : json()},
                       {"repair_flagged", r.flagged}, {"repair_kept", r.kept}, {"direct_flipped", r.direct_flipped}});
    }
    const int n = static_cast<int>(results[m].size());
    out[methods[m].name] = {{"pairs", n}, {"flipped_pairs", flipped}, {"mean_error", error / std::max(1, n)},
                            {"flagged", flagged}, {"flagged_and_flipped", flagged_flipped},
                            {"repair_fixed", fixed}, {"repair_broke", broke}, {"pairs_detail", pairs}};
    char line[256];
    std::snprintf(line, sizeof line, "| %s | %s | %d | %d | %.4f | %d | %d | %s |\n", set.name.c_str(),
                  methods[m].name.c_str(), n, flipped, error / std::max(1, n), flagged, flagged_flipped,
                  methods[m].repair ? (std::to_string(fixed) + " / " + std::to_string(broke)).c_str() : "");
    table += line;
  }
  return out;
}

EvalOutput run_flips(const FlipsArgs& args) {
  const auto start = Clock::now();
  std::vector<Method> methods;
  for (const auto& name : args.methods) methods.push_back(parse_method(name));
  if (!args.cache.empty()) std::filesystem::create_directories(args.cache);
  std::string table =
      "| set | method | pairs | flipped | mean error | flagged (< 0.5) | flagged and flipped | repair fixed / broke |\n"
      "| --- | --- | --- | --- | --- | --- | --- | --- |\n";
  json sets = json::object();
  for (const std::string& name : args.sets) {
    std::vector<TestSet> built;
    const auto t0 = Clock::now();
    if (name == "poses") {
      built.push_back(poses_set(args));
    } else if (name == "remeshed") {
      const eval::ShrecData data(args.data);
      for (double resolution : {0.5, 2.0}) built.push_back(remeshed_set(args, data, resolution));
    } else {
      throw invalid_argument("--sets: '" + name + "' is not poses or remeshed");
    }
    std::fprintf(stderr, "%s: shapes in %.1f s\n", name.c_str(), seconds_since(t0));
    for (const TestSet& set : built) {
      json j = set_json(set, methods, args, table);
      json shapes = json::array();
      for (const auto& s : set.shapes)
        shapes.push_back({{"name", s.name}, {"vertices", s.features.num_vertices}, {"extreme", s.features.num_extreme()}});
      sets[set.name] = {{"shapes", shapes}, {"methods", j}};
    }
  }
  json out = {{"sets", sets}, {"cut_radius", args.cut_radius}, {"subdivisions", args.subdivisions}};
  if (args.limb_frame_side > 0) {
    out["limb_frame_side"] = args.limb_frame_side;
    out["limb_frame_extremes"] = args.limb_frame_extremes;
  }
  out["seconds"] = seconds_since(start);
  return {out, table};
}

}  // namespace

void add_eval_flips_command(CLI::App* eval) {
  auto args = std::make_shared<FlipsArgs>();
  auto* cmd = add_eval_subcommand(eval, "flips",
                                  "left-right flips on unseen shapes: new humanoid poses, open boundaries, "
                                  "remeshed SHREC'07 humans (docs/flips.md)",
                                  args, run_flips, "flips", 1);
  cmd->add_option("--sets", args->sets, "poses, remeshed")->delimiter(',')->capture_default_str();
  cmd->add_option("--methods", args->methods, "paper, exhaustive, partial, each optionally +repair or +consensus")
      ->delimiter(',')->capture_default_str();
  cmd->add_option("--cache", args->cache, "keep the remeshed meshes in this folder and reuse them");
  cmd->add_option("--subdivisions", args->subdivisions, "the humanoids' subdivision level")
      ->check(CLI::Range(1, 4))->capture_default_str();
  cmd->add_option("--steiner-points", args->steiner_points, "remeshed: Steiner points per edge of the evaluation geodesics")
      ->check(CLI::Range(0, 5))->capture_default_str();
  cmd->add_option("--limb-frame-side", args->limb_frame_side, kLimbFrameSideHelp)->capture_default_str();
  cmd->add_option("--limb-frame-extremes", args->limb_frame_extremes, kLimbFrameExtremesHelp)->capture_default_str();
  cmd->add_option("--cut-radius", args->cut_radius, "open variants: hands and feet cut this far (along edges) from their tips")
      ->capture_default_str();
}

}  // namespace srd::cli
