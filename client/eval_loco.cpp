// srd eval loco: the matcher's parameters tuned on SHREC'07 (docs/matcher.md, docs/results_notes.md
// changes 11-12), re-evaluated on every BIM pair of the chosen classes for a grid of values, so
// that docs/loco_report.py can choose each one on 10 classes and report the 11th (leave one class
// out, issue 22). Only parameters of the match are varied — the partial search's weights (w, λ,
// u: PartialAssignmentOptions) and the SRD distance (χ², L1, L2: MatchOptions::metric) — so the
// features are computed once per mesh (default FeatureOptions, as srd eval correspondence). The
// parameters inside the features (the gradient weight, the HKS time) need them recomputed per
// value and are not here. The grid is one value at a time around the defaults: each row changes
// one parameter; the first row of each method is the default (its numbers equal srd eval
// correspondence's for that method, no ZoomOut).
// Per row and pair: the KLF11 errors at the labels and the flipped verdict (client/eval/klf11.hpp).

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
#include "client/eval/exact_geodesic.hpp"
#include "client/eval/klf11.hpp"
#include "client/eval/shrec.hpp"
#include "client/eval_commands.hpp"
#include "core/error.hpp"
#include "core/features.hpp"
#include "core/matcher.hpp"
#include "core/mesh_check.hpp"
#include "core/mesh_io.hpp"

namespace srd::cli {
namespace {

using json = nlohmann::ordered_json;
using eval::shrec_class_of_mesh;

struct LocoArgs {
  std::string data = std::string(SRD_DATA_DIR) + "/shrec07";
  std::string out, table;
  std::vector<std::string> classes = {"human", "hand",  "armadillo", "glasses", "airplane", "ant",
                                      "teddy", "plier", "fish",      "bird",    "fourleg"};
  // One value at a time around the defaults (PartialAssignmentOptions: w 0.2, λ 0.14, u 0.5; χ²).
  std::vector<double> distortion_weights = {0.0, 0.1, 0.4};
  std::vector<double> unmatched_costs = {0.07, 0.28};
  std::vector<double> hks_weights = {0.0, 0.25, 1.0};
  std::vector<std::string> metrics = {"l1", "l2"};
  std::vector<std::string> metric_methods = {"partial", "paper"};
  int steiner_points = 3;
};

// One row of the grid: a method and its options, with the parameter it varies.
struct Row {
  std::string name, parameter;  // parameter: "default", "distortion_weight", ...
  double value = 0;             // the varied parameter's value (metrics: 0)
  MatchOptions options;
};

std::vector<Row> grid(const LocoArgs& args) {
  std::vector<Row> rows;
  auto add = [&](const std::string& method, const std::string& parameter, double value, const std::string& label,
                 auto&& change) {
    Row row{method + " " + label, parameter, value, {}};
    row.options.method = parse_match_method(method);
    row.options.dense = true;
    row.options.zoomout = false;
    change(row.options);
    row.options.validate();
    rows.push_back(row);
  };
  auto fmt = [](double x) {
    char s[32];
    std::snprintf(s, sizeof s, "%g", x);
    return std::string(s);
  };
  for (const std::string& method : args.metric_methods)
    add(method, "default", 0, "default", [](MatchOptions&) {});
  if (std::find(args.metric_methods.begin(), args.metric_methods.end(), "partial") == args.metric_methods.end())
    add("partial", "default", 0, "default", [](MatchOptions&) {});
  for (double w : args.distortion_weights)
    add("partial", "distortion_weight", w, "w=" + fmt(w), [w](MatchOptions& o) { o.partial.distortion_weight = w; });
  for (double l : args.unmatched_costs)
    add("partial", "unmatched_cost", l, "lambda=" + fmt(l), [l](MatchOptions& o) { o.partial.unmatched_cost = l; });
  for (double u : args.hks_weights)
    add("partial", "hks_weight", u, "u=" + fmt(u), [u](MatchOptions& o) { o.partial.hks_weight = u; });
  for (const std::string& method : args.metric_methods)
    for (const std::string& metric : args.metrics)
      add(method, "metric", 0, "metric=" + metric,
          [&metric](MatchOptions& o) { o.metric = parse_srd_metric(metric); });
  return rows;
}

struct Mesh {
  ShapeFeatures features;
  std::vector<int> labels;          // prepared vertex per label
  Eigen::MatrixXd label_distances;  // targets: V × labels, Steiner-graph geodesics (area 1)
};

EvalOutput run_loco(const LocoArgs& args) {
  const auto start = Clock::now();
  const eval::ShrecData data(args.data);
  std::vector<int> class_ids;
  for (const auto& name : args.classes) class_ids.push_back(eval::shrec_class(name).id);
  std::vector<std::pair<int, int>> pairs;
  for (const auto& p : data.bim_pairs())
    if (std::find(class_ids.begin(), class_ids.end(), shrec_class_of_mesh(p.first)) != class_ids.end())
      pairs.push_back(p);
  if (pairs.empty()) throw invalid_argument("srd eval loco: no BIM pair in the classes given");
  const std::vector<Row> rows = grid(args);

  // Every mesh once: features (default options), labels, and for targets the evaluation geodesics.
  std::map<int, Mesh> meshes;
  std::map<int, bool> is_target;
  for (const auto& [s, t] : pairs) meshes[s], meshes[t], is_target[t] = true;
  std::vector<int> ids;
  for (const auto& [m, _] : meshes) ids.push_back(m);
  std::atomic<int> done{0};
  std::mutex progress;
  tbb::parallel_for(0, static_cast<int>(ids.size()), [&](int i) {
    Mesh& mesh = meshes.at(ids[i]);
    const PreparedMesh prepared = prepare_mesh(read_mesh(data.mesh_path(ids[i])));
    mesh.labels = data.label_vertices(ids[i], prepared);
    mesh.features = compute_features(prepared, FeatureOptions{});
    if (is_target.count(ids[i]))
      mesh.label_distances = eval::SteinerGeodesicDistance(prepared.mesh, args.steiner_points).distances(mesh.labels);
    std::lock_guard lock(progress);
    std::fprintf(stderr, "[%3d/%zu] mesh %d\n", ++done, ids.size(), ids[i]);
  });
  std::map<int, std::vector<int>> symmetric;
  for (int k : class_ids) symmetric[k] = data.symmetric_label(k);

  // Every row × pair, in parallel (read-only features).
  std::vector<eval::PairErrors> results(rows.size() * pairs.size());
  std::vector<double> seconds(results.size());
  tbb::parallel_for(0, static_cast<int>(results.size()), [&](int i) {
    const Row& row = rows[i / pairs.size()];
    const auto [s, t] = pairs[i % pairs.size()];
    const auto t0 = Clock::now();
    const MatchResult r = Matcher(row.options).match(meshes.at(s).features, meshes.at(t).features);
    seconds[i] = seconds_since(t0);
    results[i] = eval::pair_errors(r.dense, meshes.at(s).labels, meshes.at(t).label_distances,
                                   symmetric.at(shrec_class_of_mesh(s)));
  });

  json jpairs = json::array();
  for (const auto& [s, t] : pairs) {
    const int k = shrec_class_of_mesh(s);
    const auto c = std::find(class_ids.begin(), class_ids.end(), k) - class_ids.begin();
    jpairs.push_back({{"source", s}, {"target", t}, {"class", args.classes[c]}});
  }
  json jrows = json::array();
  std::string table = "| row | class | pairs | ≤ 0.25 | mean error | flipped pairs | median match s |\n"
                      "| --- | --- | --- | --- | --- | --- | --- |\n";
  for (size_t r = 0; r < rows.size(); ++r) {
    json per_pair = json::array();
    for (size_t p = 0; p < pairs.size(); ++p) {
      const eval::PairErrors& e = results[r * pairs.size() + p];
      per_pair.push_back({{"mean_error", e.mean_error}, {"flipped", e.flipped}, {"errors", e.errors},
                          {"match_seconds", seconds[r * pairs.size() + p]}});
    }
    const MatchOptions& o = rows[r].options;
    jrows.push_back({{"name", rows[r].name}, {"method", match_method_name(o.method)}, {"parameter", rows[r].parameter},
                     {"value", rows[r].value}, {"metric", srd_metric_name(o.metric)},
                     {"distortion_weight", o.partial.distortion_weight}, {"unmatched_cost", o.partial.unmatched_cost},
                     {"hks_weight", o.partial.hks_weight}, {"pairs", per_pair}});
    for (size_t c = 0; c < class_ids.size(); ++c) {
      std::vector<double> errors, secs;
      int n = 0, flipped = 0;
      for (size_t p = 0; p < pairs.size(); ++p) {
        if (shrec_class_of_mesh(pairs[p].first) != class_ids[c]) continue;
        const eval::PairErrors& e = results[r * pairs.size() + p];
        errors.insert(errors.end(), e.errors.begin(), e.errors.end());
        secs.push_back(seconds[r * pairs.size() + p]);
        flipped += e.flipped, ++n;
      }
      const eval::Klf11Summary k = eval::klf11_summary(errors, n, flipped, secs);
      char line[320];
      std::snprintf(line, sizeof line, "| %s | %s | %d | %.3f | %.4f | %d | %.3f |\n", rows[r].name.c_str(),
                    args.classes[c].c_str(), n, k.within_025, k.mean_error, flipped, k.median_seconds_per_pair);
      table += line;
    }
  }
  json out = {{"data", args.data}, {"steiner_points_per_edge", args.steiner_points}, {"pairs", jpairs}, {"rows", jrows}};
  out["seconds"] = seconds_since(start);
  return {out, table};
}

}  // namespace

void add_eval_loco_command(CLI::App* eval) {
  auto args = std::make_shared<LocoArgs>();
  auto* cmd = add_eval_subcommand(eval, "loco",
                                  "the partial search's weights and the SRD metric on a grid, every BIM pair (for "
                                  "leave-one-class-out, docs/loco_report.py)",
                                  args, run_loco, "loco", 1);
  std::vector<std::string> names;
  for (const auto& c : eval::shrec_classes()) names.push_back(c.name);
  cmd->add_option("--classes", args->classes, "BIM classes")->delimiter(',')->check(CLI::IsMember(names))
      ->capture_default_str();
  cmd->add_option("--distortion-weights", args->distortion_weights, "the partial search's w values besides 0.2")
      ->delimiter(',')->capture_default_str();
  cmd->add_option("--unmatched-costs", args->unmatched_costs, "the partial search's λ values besides 0.14")
      ->delimiter(',')->capture_default_str();
  cmd->add_option("--hks-weights", args->hks_weights, "the partial search's u values besides 0.5")
      ->delimiter(',')->capture_default_str();
  cmd->add_option("--metrics", args->metrics, "SRD distances besides χ² (l1, l2)")->delimiter(',')
      ->check(CLI::IsMember({"l1", "l2", "chi2"}))->capture_default_str();
  cmd->add_option("--metric-methods", args->metric_methods, "the methods whose metric is varied (paper, partial)")
      ->delimiter(',')->check(CLI::IsMember({"paper", "partial", "exhaustive"}))->capture_default_str();
  cmd->add_option("--steiner-points", args->steiner_points, "evaluation geodesics: Steiner points per edge")
      ->check(CLI::Range(0, 8))->capture_default_str();
}

}  // namespace srd::cli
