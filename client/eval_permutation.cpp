// srd eval permutation: the paper's §6 permutation test (its Figure 5) on SHREC'07 (docs/design.md §5),
// in stages: the point sets of every mesh → the ranking methods → the identity's rank for every
// pair of a class → per-class JSON → the markdown tables.

#include <algorithm>
#include <atomic>
#include <cstdio>
#include <map>
#include <memory>
#include <mutex>
#include <string>
#include <utility>
#include <vector>

#include <nlohmann/json.hpp>
#include <tbb/parallel_for.h>

#include "client/commands.hpp"
#include "client/eval/evaluation.hpp"
#include "client/eval/shrec.hpp"
#include "client/eval_commands.hpp"
#include "core/error.hpp"
#include "core/mesh_check.hpp"
#include "core/mesh_io.hpp"

namespace srd::cli {
namespace {

using json = nlohmann::ordered_json;
using eval::PermutationClass;
using eval::PermutationMethod;
using eval::PointSetData;
using eval::RankOptions;

struct PermutationArgs {
  std::string data = std::string(SRD_DATA_DIR) + "/shrec07";
  std::string out, table;
  std::vector<int> bins = {4, 6, 8, 10};
  std::vector<std::string> metrics = {"l1", "l2", "chi2"};
  int primary_bins = 6;
  std::string primary_metric = srd_metric_name(RankOptions{}.metric);
  std::string binning = SrdOptions{}.soft_bins ? "soft" : "hard";
  double gradient_weight = SrdOptions{}.gradient_weight;
  std::string tuples = tuple_set_name(RankOptions{}.tuples);
  std::vector<std::string> classes = {"human", "hand", "armadillo"};
};

std::string method_key(int bins, const std::string& metric) {
  return "srd_k" + std::to_string(bins) + "_" + metric;
}

// One mesh of the test: its labelled point set and, for a hand, its handedness.
struct MeshPointSet {
  int mesh = 0, cls = 0;  // cls: position in the selected classes
  PointSetData points;
  double handedness = 0;
};

std::vector<PermutationClass> selected_classes(const std::vector<std::string>& names) {
  std::vector<PermutationClass> classes;
  for (const auto& c : eval::permutation_classes())
    if (std::find(names.begin(), names.end(), c.name) != names.end()) classes.push_back(c);
  return classes;
}

// Per-mesh work once, in parallel (docs/design.md §6): one task per mesh.
std::vector<MeshPointSet> load_point_sets(const eval::ShrecData& data, const std::vector<PermutationClass>& classes,
                                          const eval::PointSetOptions& options) {
  std::vector<MeshPointSet> sets;
  for (int c = 0; c < static_cast<int>(classes.size()); ++c)
    for (int m : classes[c].meshes) sets.push_back({m, c, {}, 0});
  std::mutex progress;
  std::atomic<int> done{0};
  tbb::parallel_for(0, static_cast<int>(sets.size()), [&](int j) {
    const auto t0 = Clock::now();
    MeshPointSet& set = sets[j];
    const PreparedMesh prepared = prepare_mesh(read_mesh(data.mesh_path(set.mesh)));
    set.points = eval::point_set_data(prepared.mesh, data.label_vertices(set.mesh, prepared, classes[set.cls].labels),
                                      options);
    if (classes[set.cls].name == "hand") {
      using L = eval::HandLabels;
      const std::vector<int> hand = data.label_vertices(
          set.mesh, prepared, {L::kPalm, L::kLittleJunction, L::kForeJunction, L::kMiddleJunction});
      set.handedness = eval::hand_handedness(prepared.mesh, hand[0], hand[1], hand[2], hand[3]);
    }
    const double seconds = seconds_since(t0);
    std::lock_guard lock(progress);
    std::fprintf(stderr, "[%3d/%zu] mesh %d: %d vertices, %.2f s\n", ++done, sets.size(), set.mesh,
                 prepared.mesh.num_vertices(), seconds);
  });
  return sets;
}

struct RankMethod {
  std::string key;
  RankOptions options;
};

// SRD for every (k, metric) of the study, ICD, GDD; for hands also SRD against the mirrored
// descriptor (chirality mirror).
std::vector<RankMethod> rank_methods(const PermutationArgs& args) {
  std::vector<RankMethod> methods;
  for (int k : args.bins)
    for (const auto& m : args.metrics)
      methods.push_back({method_key(k, m), {PermutationMethod::kSrd, k, parse_srd_metric(m), Chirality::kSame}});
  methods.push_back({"icd", {PermutationMethod::kIcd, args.primary_bins, SrdMetric::kL1, Chirality::kSame}});
  methods.push_back({"gdd", {PermutationMethod::kGdd, args.primary_bins, SrdMetric::kL1, Chirality::kSame}});
  methods.push_back({"srd_mirror", {PermutationMethod::kSrd, args.primary_bins,
                                    parse_srd_metric(args.primary_metric), Chirality::kMirror}});
  for (RankMethod& m : methods) m.options.tuples = parse_tuple_set(args.tuples);
  return methods;
}

// The identity's rank of every method on one pair of a class; hands are grouped by whether the
// two have the same handedness.
struct PairRanks {
  const MeshPointSet* a;
  const MeshPointSet* b;
  std::string group;
  std::map<std::string, int> ranks;  // method key → identity rank
};

std::vector<PairRanks> rank_class_pairs(const PermutationClass& cls, const std::vector<const MeshPointSet*>& members,
                                        const std::vector<RankMethod>& methods) {
  const bool hand = cls.name == "hand";
  std::vector<PairRanks> pairs;
  for (size_t i = 0; i < members.size(); ++i)
    for (size_t j = i + 1; j < members.size(); ++j) {
      std::string group = "all";
      if (hand) group = (members[i]->handedness > 0) == (members[j]->handedness > 0) ? "same_chirality" : "mixed_chirality";
      pairs.push_back({members[i], members[j], group, {}});
    }
  tbb::parallel_for(0, static_cast<int>(pairs.size()), [&](int p) {
    for (const auto& method : methods) {
      if (method.key == "srd_mirror" && !hand) continue;
      pairs[p].ranks[method.key] = rank_permutations(pairs[p].a->points, pairs[p].b->points, method.options).identity_rank;
    }
  });
  return pairs;
}

json histogram_json(const eval::RankHistogram& h) {
  return {{"pairs", h.pairs}, {"rank1", h.fraction(h.first)}, {"rank_le2", h.fraction(h.le2)},
          {"rank_le5", h.fraction(h.le5)}, {"rank_le10", h.fraction(h.le10)}};
}

// A class's JSON: labels, meshes, the rank histograms per group and method, every pair, and for
// hands each mesh's handedness.
json class_json(const PermutationClass& cls, const std::vector<const MeshPointSet*>& members,
                const std::vector<PairRanks>& pairs) {
  std::map<std::string, std::map<std::string, eval::RankHistogram>> histograms;  // group → method
  json pair_json = json::array();
  for (const auto& p : pairs) {
    json ranks = json::object();
    for (const auto& [key, rank] : p.ranks) {
      histograms[p.group][key].add(rank);
      if (p.group != "all") histograms["all"][key].add(rank);
      ranks[key] = rank;
    }
    pair_json.push_back({{"a", p.a->mesh}, {"b", p.b->mesh}, {"group", p.group}, {"identity_rank", ranks}});
  }
  json groups = json::object();
  for (const auto& [group, by_method] : histograms) {
    json g = json::object();
    for (const auto& [key, h] : by_method) g[key] = histogram_json(h);
    groups[group] = g;
  }
  json out = {{"labels", cls.labels}, {"meshes", cls.meshes}, {"groups", groups}, {"pairs", pair_json}};
  if (cls.name == "hand") {
    json hand = json::object();
    for (const auto* m : members) hand[std::to_string(m->mesh)] = m->handedness;
    out["handedness"] = hand;
  }
  return out;
}

// The primary SRD, ICD and GDD per class and group.
std::string method_table(const json& classes, const std::string& primary) {
  std::string table = "| class | group | pairs | method | rank 1 | ≤ 2 | ≤ 5 | ≤ 10 |\n| --- | --- | --- | --- | --- | --- | --- | --- |\n";
  char line[256];
  for (const auto& [name, cls] : classes.items())
    for (const auto& [group, g] : cls["groups"].items())
      for (const std::string& key : {primary, std::string("icd"), std::string("gdd"), std::string("srd_mirror")}) {
        if (!g.contains(key)) continue;
        const auto& h = g[key];
        std::snprintf(line, sizeof line, "| %s | %s | %d | %s | %.3f | %.3f | %.3f | %.3f |\n", name.c_str(),
                      group.c_str(), h["pairs"].get<int>(), key.c_str(), h["rank1"].get<double>(),
                      h["rank_le2"].get<double>(), h["rank_le5"].get<double>(), h["rank_le10"].get<double>());
        table += line;
      }
  return table;
}

// The parameter study: the SRD identity ranked first, per k × metric and class (hands by group).
std::string study_table(const json& classes, const PermutationArgs& args) {
  std::string table = "\nParameter study, SRD identity ranked first (fraction of pairs):\n\n| k | metric |";
  std::vector<std::pair<std::string, std::string>> columns;
  for (const auto& [name, cls] : classes.items())
    for (const auto& [group, g] : cls["groups"].items())
      if (!(name == "hand" && group == "all")) columns.emplace_back(name, group);
  for (const auto& [name, group] : columns) table += " " + name + (group == "all" ? "" : " " + group) + " |";
  table += "\n| --- | --- |";
  for (size_t i = 0; i < columns.size(); ++i) table += " --- |";
  table += "\n";
  char cell[64];
  for (int k : args.bins)
    for (const auto& m : args.metrics) {
      table += "| " + std::to_string(k) + " | " + m + " |";
      for (const auto& [name, group] : columns) {
        std::snprintf(cell, sizeof cell, " %.3f |", classes[name]["groups"][group][method_key(k, m)]["rank1"].get<double>());
        table += cell;
      }
      table += "\n";
    }
  return table;
}

EvalOutput run_permutation(const PermutationArgs& args) {
  const auto start = Clock::now();
  const eval::ShrecData data(args.data);
  if (std::find(args.bins.begin(), args.bins.end(), args.primary_bins) == args.bins.end())
    throw invalid_argument("--primary-bins must be one of --bins");
  const std::vector<PermutationClass> classes = selected_classes(args.classes);
  eval::PointSetOptions options;
  options.bins = args.bins;
  options.soft_bins = args.binning == "soft";
  options.gradient_weight = args.gradient_weight;
  const std::vector<MeshPointSet> sets = load_point_sets(data, classes, options);
  const std::vector<RankMethod> methods = rank_methods(args);
  const std::string primary = method_key(args.primary_bins, args.primary_metric);

  json out = {{"data", args.data},       {"primary_srd", primary}, {"binning", args.binning},
              {"gradient_weight", args.gradient_weight}, {"tuples", args.tuples}, {"classes", json::object()}};
  for (int c = 0; c < static_cast<int>(classes.size()); ++c) {
    std::vector<const MeshPointSet*> members;
    for (const auto& set : sets)
      if (set.cls == c) members.push_back(&set);
    out["classes"][classes[c].name] = class_json(classes[c], members, rank_class_pairs(classes[c], members, methods));
  }
  out["seconds"] = seconds_since(start);
  return {out, method_table(out["classes"], primary) + study_table(out["classes"], args)};
}

}  // namespace

void add_eval_permutation_command(CLI::App* eval) {
  auto args = std::make_shared<PermutationArgs>();
  auto* perm = add_eval_subcommand(eval, "permutation", "permutation test: rank of the label-preserving permutation",
                                   args, run_permutation, "permutation test", 2);
  perm->add_option("--bins", args->bins, "SRD bins of the parameter study")->delimiter(',')->capture_default_str();
  perm->add_option("--metrics", args->metrics, "SRD metrics of the parameter study")->delimiter(',')
      ->check(CLI::IsMember({"l1", "l2", "chi2"}))->capture_default_str();
  perm->add_option("--primary-bins", args->primary_bins, "the SRD k reported beside ICD and GDD")->capture_default_str();
  perm->add_option("--primary-metric", args->primary_metric, "the SRD metric reported beside ICD and GDD")
      ->check(CLI::IsMember({"l1", "l2", "chi2"}))->capture_default_str();
  perm->add_option("--tuples", args->tuples, "tuples of the SRD cost: cyclic (the paper's) or all")
      ->check(CLI::IsMember({"cyclic", "all"}))->capture_default_str();
  perm->add_option("--binning", args->binning, "SRD histogram binning: soft (bilinear, circular) or hard")
      ->check(CLI::IsMember({"soft", "hard"}))->capture_default_str();
  perm->add_option("--gradient-weight", args->gradient_weight, kGradientWeightHelp)
      ->check(CLI::Range(0.0, 4.0))->capture_default_str();
  perm->add_option("--classes", args->classes, "human, hand, armadillo")->delimiter(',')
      ->check(CLI::IsMember({"human", "hand", "armadillo"}))->capture_default_str();
}

}  // namespace srd::cli
