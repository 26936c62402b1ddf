// srd eval frames: the extreme assignments of the sign search on SHREC'07's BIM human pairs, each
// with its C(π), which limb goes where, and the extrinsic frames' verdict on it (issue 22, the
// half-turn flips of the sitting human; docs/flips.md "The limbs' frame"). A diagnostic: it
// chooses nothing. Per pair (chirality same, the default matcher otherwise) every distinct
// assignment the sign search's candidates give, lowest C(π) first, with
//   - its kind: each source extreme named by the nearest of the class's five tip labels (0 right
//     toe, 1 left toe, 11 right middle finger, 12 left middle finger, 33 head), "right" when every
//     assigned pair has the same name, "swapped" when every one has its left-right partner's,
//     else "other";
//   - protrusion_frame_agreement ρ (core/protrusion_frame.hpp, the curl side), and two frames
//     without an up direction: the agreement of the signed volumes det[b_i − c, b_j − c, b_k − c]
//     of every triple of the assigned extremes' roots b (ρ_root) and of their tips p (ρ_tip).
// "chosen" is the match's with MatchOptions::limb_frame_side = kLimbFrameSide; --classes compares it
// with the SRD alone (limb_frame_side 0, the default) on every BIM pair of those classes.
// With --remeshed DIR the pairs' remeshed meshes (srd eval flips --cache DIR, N_remeshed-0.5x.ply
// and .labels) are read too.

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <map>
#include <memory>
#include <string>
#include <utility>
#include <vector>

#include <Eigen/Eigenvalues>
#include <Eigen/Geometry>
#include <nlohmann/json.hpp>
#include <tbb/parallel_for.h>

#include "client/eval/shrec.hpp"
#include "client/eval_commands.hpp"
#include "core/error.hpp"
#include "core/features.hpp"
#include "core/matcher.hpp"
#include "core/mesh_check.hpp"
#include "core/mesh_io.hpp"
#include "core/protrusion_frame.hpp"

namespace srd::cli {
namespace {

using json = nlohmann::ordered_json;

struct FramesArgs {
  std::string data = std::string(SRD_DATA_DIR) + "/shrec07";
  std::string out, table;
  std::string remeshed;  // srd eval flips --cache folder
  int top = 6;           // assignments listed per pair
  // Every BIM pair of these classes: whether the limbs' frame replaced the lowest-C(π) assignment.
  std::vector<std::string> classes;
};

constexpr int kTipLabels[5] = {0, 1, 11, 12, 33};   // right toe, left toe, right finger, left finger, head
constexpr const char* kTipNames[5] = {"RF", "LF", "RH", "LH", "H"};
constexpr int kPartner[5] = {1, 0, 3, 2, 4};

struct Shape {
  std::string name;
  ShapeFeatures features;
  std::vector<int> tip;  // per extreme: index into kTipLabels of the nearest tip label
  Eigen::Vector3d front = Eigen::Vector3d::Zero();  // chest (labels 21, 22) minus back (24), prepared
};

Shape load_shape(const std::string& name, const Mesh& mesh, const std::vector<int>& input_labels) {
  const PreparedMesh prepared = prepare_mesh(mesh);
  Shape s{name, compute_features(prepared), {}};
  const Eigen::MatrixXd& x = prepared.mesh.vertices;
  for (int e = 0; e < s.features.num_extreme(); ++e) {
    const Eigen::RowVector3d p = x.row(s.features.extreme_vertex(e));
    int best = 0;
    double nearest = 1e300;
    for (int k = 0; k < 5; ++k) {
      const double d = (x.row(prepared.to_mesh_vertex(input_labels[kTipLabels[k]])) - p).norm();
      if (d < nearest) nearest = d, best = k;
    }
    s.tip.push_back(best);
  }
  auto at = [&](int label) -> Eigen::Vector3d { return x.row(prepared.to_mesh_vertex(input_labels[label])).transpose(); };
  s.front = 0.5 * (at(21) + at(22)) - at(24);
  return s;
}

// The root b_e − c of each listed extreme (core protrusion_frame's), or with `tips` the tip p_e − c.
std::vector<Eigen::Vector3d> roots(const ShapeFeatures& f, const std::vector<int>& listed, double alpha, bool tips) {
  const ProtrusionFrame frame = protrusion_frame(f, listed, alpha, 0.0);
  if (!tips) return frame.roots;
  const Eigen::Vector3d c = f.sparse_positions.row(frame.centre).transpose();
  std::vector<Eigen::Vector3d> out;
  for (int e : listed) out.push_back(f.sparse_positions.row(f.extreme[e]).transpose() - c);
  return out;
}

double volume_agreement(const ShapeFeatures& s, const ShapeFeatures& t, const std::vector<int>& a, bool tips) {
  std::vector<int> from, to;
  for (size_t i = 0; i < a.size(); ++i)
    if (a[i] >= 0) from.push_back(static_cast<int>(i)), to.push_back(a[i]);
  const auto rs = roots(s, from, 0.375, tips), rt = roots(t, to, 0.375, tips);
  double agree = 0, total = 0;
  for (size_t i = 0; i < rs.size(); ++i)
    for (size_t j = i + 1; j < rs.size(); ++j)
      for (size_t k = j + 1; k < rs.size(); ++k) {
        const double vs = rs[i].dot(rs[j].cross(rs[k])), vt = rt[i].dot(rt[j].cross(rt[k]));
        agree += vs * vt, total += std::abs(vs * vt);
      }
  return total > 0 ? agree / total : 0.0;
}

// The frame's up direction over every extreme, its sign by the side rule: beta 0, the tips' side
// (Σ (p_e − c)·u > 0, protrusion_frame.cpp); beta > 0, the protrusions' last segments'
// (Σ (p_e − q_e)·u > 0, q_e the sparse point nearest the geodesic c → e at beta of its length).
double up_front(const Shape& s, double beta) {
  std::vector<int> all(s.features.num_extreme());
  for (int e = 0; e < s.features.num_extreme(); ++e) all[e] = e;
  return protrusion_frame(s.features, all, 0.375, beta).up.dot(s.front.normalized());
}

std::string kind_of(const Shape& s, const Shape& t, const std::vector<int>& a) {
  bool right = true, swapped = true;
  for (size_t i = 0; i < a.size(); ++i) {
    if (a[i] < 0) continue;
    right = right && s.tip[i] == t.tip[a[i]];
    swapped = swapped && kPartner[s.tip[i]] == t.tip[a[i]];
  }
  return right ? "right" : swapped ? "swapped" : "other";
}

std::string named(const Shape& s, const Shape& t, const std::vector<int>& a) {
  std::string out;
  for (size_t i = 0; i < a.size(); ++i) {
    if (a[i] < 0) continue;
    if (!out.empty()) out += " ";
    out += std::string(kTipNames[s.tip[i]]) + ">" + kTipNames[t.tip[a[i]]];
  }
  return out;
}

json pair_json(const Shape& s, const Shape& t, int top, std::string& table, const std::string& set) {
  MatchOptions options;  // paper, chirality same, with the limbs' frame
  options.jain_zhang = false;
  options.limb_frame_side = kLimbFrameSide;
  const MatchResult r = Matcher(options).match(s.features, t.features);
  std::map<std::vector<int>, double> distinct;
  for (const MatchCandidate& c : r.candidates) distinct.emplace(c.extreme_target, c.srd_cost);
  std::vector<std::pair<double, std::vector<int>>> sorted;
  for (const auto& [a, cost] : distinct) sorted.emplace_back(cost, a);
  std::sort(sorted.begin(), sorted.end());
  json rows = json::array();
  for (int k = 0; k < std::min<int>(top, static_cast<int>(sorted.size())); ++k) {
    std::vector<int> a = sorted[k].second;
    a.resize(s.features.num_extreme(), -1);
    const double rho = protrusion_frame_agreement(s.features, t.features, a, options.chirality_frame_base);
    const double rho_root = volume_agreement(s.features, t.features, a, false);
    const double rho_tip = volume_agreement(s.features, t.features, a, true);
    const double rho_limbs = protrusion_frame_agreement(s.features, t.features, a, options.chirality_frame_base, kLimbFrameSide);
    const std::string kind = kind_of(s, t, a);
    rows.push_back({{"rank", k}, {"cost", sorted[k].first}, {"kind", kind}, {"assignment", a},
                    {"names", named(s, t, a)}, {"rho", rho}, {"rho_root", rho_root}, {"rho_tip", rho_tip}, {"rho_limbs", rho_limbs},
                    {"chosen", a == r.extreme_assignment}});
    char line[512];
    std::snprintf(line, sizeof line, "| %s | %s → %s | %d%s | %.4f | %s | %s | %+.2f | %+.2f | %+.2f | %+.2f |\n", set.c_str(),
                  s.name.c_str(), t.name.c_str(), k, a == r.extreme_assignment ? " (chosen)" : "", sorted[k].first,
                  kind.c_str(), named(s, t, a).c_str(), rho, rho_root, rho_tip, rho_limbs);
    table += line;
  }
  return {{"set", set}, {"source", s.name}, {"target", t.name}, {"extreme", {s.features.num_extreme(), t.features.num_extreme()}},
          {"distinct_assignments", sorted.size()}, {"rows", rows}};
}

EvalOutput run_frames(const FramesArgs& args) {
  const auto start = Clock::now();
  const eval::ShrecData data(args.data);
  std::vector<std::pair<int, int>> bim;
  std::vector<int> meshes;
  for (const auto& p : data.bim_pairs())
    if (eval::shrec_class_of_mesh(p.first) == 1) {
      bim.push_back(p);
      for (int m : {p.first, p.second})
        if (std::find(meshes.begin(), meshes.end(), m) == meshes.end()) meshes.push_back(m);
    }
  std::vector<std::string> sets = {"original"};
  if (!args.remeshed.empty()) sets.insert(sets.end(), {"remeshed-0.5x", "remeshed-2x"});
  std::vector<std::map<int, Shape>> shapes(sets.size());
  std::vector<std::pair<int, int>> jobs;
  for (size_t k = 0; k < sets.size(); ++k)
    for (int m : meshes) jobs.emplace_back(static_cast<int>(k), m), shapes[k][m] = {};
  tbb::parallel_for(0, static_cast<int>(jobs.size()), [&](int j) {
    const auto [k, m] = jobs[j];
    if (k == 0) {
      shapes[k][m] = load_shape(std::to_string(m), read_mesh(data.mesh_path(m)), data.labels(m));
    } else {
      const std::string base = args.remeshed + "/" + std::to_string(m) + "_" + sets[k];
      std::vector<int> labels;
      std::ifstream in(base + ".labels");
      for (int v; in >> v;) labels.push_back(v);
      if (labels.empty()) throw Error(ErrorKind::kNotFound, base + ".labels: missing or empty");
      shapes[k][m] = load_shape(std::to_string(m), read_mesh(base + ".ply"), labels);
    }
  });
  std::string table =
      "| set | pair | rank | C(π) | kind | assignment | ρ (curl) | ρ_root | ρ_tip | ρ (last segment 0.7) |\n"
      "| --- | --- | --- | --- | --- | --- | --- | --- | --- | --- |\n";
  json pairs = json::array();
  for (size_t k = 0; k < sets.size(); ++k)
    for (const auto& [s, t] : bim) pairs.push_back(pair_json(shapes[k].at(s), shapes[k].at(t), args.top, table, sets[k]));
  table += "\n| set | mesh | extremes | u·front: tips' side | last segment 0.5 | 0.6 | 0.7 | 0.8 | 0.9 |\n| --- | --- | --- | --- | --- | --- | --- | --- | --- |\n";
  json up = json::array();
  for (size_t k = 0; k < sets.size(); ++k)
    for (const auto& [m, shape] : shapes[k]) {
      char line[256];
      const double a = up_front(shape, 0), b = up_front(shape, 0.7), c = up_front(shape, 0.8), d = up_front(shape, 0.9);
      const double b5 = up_front(shape, 0.5), b6 = up_front(shape, 0.6);
      std::snprintf(line, sizeof line, "| %s | %d | %d | %+.2f | %+.2f | %+.2f | %+.2f | %+.2f | %+.2f |\n", sets[k].c_str(), m,
                    shape.features.num_extreme(), a, b5, b6, b, c, d);
      table += line;
      up.push_back({{"set", sets[k]}, {"mesh", m}, {"tips", a}, {"last_0.5", b5}, {"last_0.6", b6}, {"last_0.7", b}, {"last_0.8", c}, {"last_0.9", d}});
    }
  json out = {{"pairs", pairs}, {"up_front", up}};
  if (!args.classes.empty()) {
    std::vector<std::pair<int, int>> all;
    std::map<int, ShapeFeatures> features;
    for (const auto& p : data.bim_pairs())
      for (const std::string& name : args.classes)
        if (eval::shrec_class_of_mesh(p.first) == eval::shrec_class(name).id) {
          all.push_back(p);
          features[p.first], features[p.second];
        }
    std::vector<int> ids;
    for (const auto& [m, f] : features) ids.push_back(m);
    tbb::parallel_for(0, static_cast<int>(ids.size()), [&](int i) {
      features[ids[i]] = compute_features(prepare_mesh(read_mesh(data.mesh_path(ids[i]))));
    });
    std::vector<MatchResult> results(all.size()), lowest(all.size());
    tbb::parallel_for(0, static_cast<int>(all.size()), [&](int i) {
      MatchOptions options;
      options.jain_zhang = false;
      options.limb_frame_side = kLimbFrameSide;
      results[i] = Matcher(options).match(features.at(all[i].first), features.at(all[i].second));
      options.limb_frame_side = 0;
      lowest[i] = Matcher(options).match(features.at(all[i].first), features.at(all[i].second));
    });
    table += "\n| class | pairs | replaced by the limbs' frame | which |\n| --- | --- | --- | --- |\n";
    json fires = json::array();
    for (const std::string& name : args.classes) {
      int n = 0;
      std::string which;
      for (size_t i = 0; i < all.size(); ++i) {
        if (eval::shrec_class_of_mesh(all[i].first) != eval::shrec_class(name).id) continue;
        ++n;
        const MatchResult& r = results[i];
        fires.push_back({{"class", name}, {"source", all[i].first}, {"target", all[i].second},
                         {"limb_frame", std::isfinite(r.limb_frame) ? json(r.limb_frame) : json()},
                         {"replaced", r.limb_frame_replaced}, {"cost", r.cost}, {"lowest_cost", lowest[i].cost},
                         {"lowest_limb_frame",
                          protrusion_frame_agreement(features.at(all[i].first), features.at(all[i].second),
                                                     lowest[i].extreme_assignment, MatchOptions{}.chirality_frame_base,
                                                     kLimbFrameSide)}});
        if (r.limb_frame_replaced)
          which += (which.empty() ? "" : ", ") + std::to_string(all[i].first) + " → " + std::to_string(all[i].second);
      }
      const int replaced = static_cast<int>(std::count(which.begin(), which.end(), ',')) + !which.empty();
      table += "| " + name + " | " + std::to_string(n) + " | " + std::to_string(replaced) + " | " + which + " |\n";
    }
    out["replaced"] = fires;
  }
  out["seconds"] = seconds_since(start);
  return {out, table};
}

}  // namespace

void add_eval_frames_command(CLI::App* eval) {
  auto args = std::make_shared<FramesArgs>();
  auto* cmd = add_eval_subcommand(eval, "frames",
                                  "the sign search's extreme assignments on the BIM human pairs with the limbs' "
                                  "frames (a diagnostic, docs/flips.md)",
                                  args, run_frames, "frames", 1);
  cmd->add_option("--remeshed", args->remeshed, "also the remeshed humans in this folder (srd eval flips --cache)");
  cmd->add_option("--classes", args->classes, "also every BIM pair of these classes: where the limbs' frame replaced the assignment")
      ->delimiter(',');
  cmd->add_option("--top", args->top, "assignments listed per pair")->capture_default_str();
}

}  // namespace srd::cli
