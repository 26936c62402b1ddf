// srd eval chirality: issue 15's protocol (client/eval/chirality.hpp, docs/chirality.md) — handedness
// decisions and chirality-same retrieval on the SHREC'07 hands and their mirrors and on the chiral
// humanoid, with the labelled tips' SRD and the mapped palm frame beside the matcher's decision.

#include <cmath>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <functional>
#include <memory>
#include <string>
#include <vector>

#include <nlohmann/json.hpp>

#include "client/commands.hpp"
#include "client/eval/chirality.hpp"
#include "client/eval_commands.hpp"
#include "core/error.hpp"
#include "server/convert.hpp"
#include "srd/v1/srd.pb.h"

namespace srd::cli {
namespace {

using json = nlohmann::ordered_json;
using eval::ChiralityShape;

struct ChiralityArgs {
  std::string data = std::string(SRD_DATA_DIR) + "/shrec07";
  std::string out, table;
  std::string features_cache;
  std::string method = match_method_name(MatchOptions{}.method);
  std::string tuples = tuple_set_name(MatchOptions{}.tuples);
  std::vector<int> hands;
  int poses = 10;
  double tip_radius = eval::ChiralityOptions{}.tip_radius;
  double distortion_weight = MatchOptions{}.chirality_distortion_weight;
  double hks_weight = MatchOptions{}.chirality_hks_weight;
  double frame_margin = MatchOptions{}.chirality_frame_margin;
  double frame_base = MatchOptions{}.chirality_frame_base;
  std::string frame_assignment = MatchOptions{}.chirality_frame_cyclic ? "cyclic" : "match";
};

// --features-cache: a shape's features (DIR/NAME.pb) and dense data (DIR/NAME.dense.pb), reused when
// their parameters are `options`', else computed and written.
std::function<ShapeFeatures(const std::string&, const PreparedMesh&)> feature_cache(const std::string& dir,
                                                                                   const FeatureOptions& options) {
  std::filesystem::create_directories(dir);
  return [dir, options](const std::string& name, const PreparedMesh& prepared) {
    const std::string path = dir + "/" + name + ".pb", dense_path = dir + "/" + name + ".dense.pb";
    {
      std::ifstream in(path, std::ios::binary), dense_in(dense_path, std::ios::binary);
      v1::ShapeFeatures proto;
      v1::DenseData dense;
      if (in && dense_in && proto.ParseFromIstream(&in) && dense.ParseFromIstream(&dense_in)) {
        ShapeFeatures f = server::from_proto(proto);
        server::attach_dense(dense, f);
        if (f.parameters == feature_parameters(options) && f.num_vertices == prepared.mesh.num_vertices() &&
            f.sparse_positions.rows() == static_cast<Eigen::Index>(f.sparse.size()))
          return f;
      }
    }
    ShapeFeatures f = compute_features(prepared, options);
    auto write = [](const google::protobuf::Message& message, const std::string& file) {
      std::ofstream out(file + ".tmp", std::ios::binary);
      if (!message.SerializeToOstream(&out)) throw Error(ErrorKind::kInternal, "cannot write " + file);
      out.close();
      std::filesystem::rename(file + ".tmp", file);
    };
    write(server::to_proto(f), path);
    v1::DenseData dense = server::dense_to_proto(f, prepared.mesh);
    server::put_dense_distances(f, dense);  // the cache keeps them: reading must not recompute
    write(dense, dense_path);
    return f;
  };
}

struct Column {
  std::string name;
  std::function<bool(const ChiralityShape&)> query, target;
};

std::vector<Column> columns(int last_in_sample) {
  auto hand = [](const ChiralityShape& s) { return s.group == "hand"; };
  auto in = [=](const ChiralityShape& s) { return s.group == "hand" && s.base <= last_in_sample; };
  auto out = [=](const ChiralityShape& s) { return s.group == "hand" && s.base > last_in_sample; };
  auto humanoid = [](const ChiralityShape& s) { return s.group == "humanoid"; };
  return {{"hands_in_sample", in, in},
          {"hands_out_of_sample", out, hand},
          {"hands_all", hand, hand},
          {"humanoids", humanoid, humanoid}};
}

json summary_json(const eval::ChiralitySummary& s) {
  return {{"pairs", s.pairs},       {"queries", s.queries},       {"accuracy", s.accuracy},
          {"auc_same", s.auc},      {"own_mirror_below", s.own_mirror_below},
          {"tips_accuracy", s.tips_accuracy}, {"palm_accuracy", s.palm_accuracy}, {"frame_decided", s.frame_decided},
          {"rerank_accuracy", s.rerank_accuracy},
          {"assignment_true", s.assignment_true}, {"assignment_exchanged", s.assignment_exchanged},
          {"assignment_other", s.assignment_other}, {"right_given_true_assignment", s.right_given_true}};
}

// Where the decisions come from, per column: the protrusion frame (below chirality_frame_margin)
// or the SRD score, and how the chosen assignment carries the labelled tips.
std::string decision_sources_table(const eval::ChiralityRun& run, int last_in_sample_hand) {
  std::string table =
      "\n| column | decided by the frame | tips assigned truly | exchanged | other | right given the true assignment | Retrieve's rerank decision |\n"
      "| --- | --- | --- | --- | --- | --- | --- |\n";
  char line[512];
  for (const Column& c : columns(last_in_sample_hand)) {
    const eval::ChiralitySummary s = eval::summarise(run, c.query, c.target);
    if (c.name == "humanoids")  // no labelled tips
      std::snprintf(line, sizeof line, "| %s | %d / %d | — | — | — | — | %.3f |\n", c.name.c_str(), s.frame_decided,
                    s.pairs, s.rerank_accuracy);
    else
      std::snprintf(line, sizeof line, "| %s | %d / %d | %d | %d | %d | %.3f | %.3f |\n", c.name.c_str(), s.frame_decided,
                    s.pairs, s.assignment_true, s.assignment_exchanged, s.assignment_other,
                    s.assignment_true ? 1.0 * s.right_given_true / s.assignment_true : 0.0, s.rerank_accuracy);
    table += line;
  }
  return table;
}

EvalOutput run_chirality_eval(const ChiralityArgs& args) {
  const auto start = Clock::now();
  const eval::ShrecData data(args.data);
  eval::ChiralityOptions options;
  options.match.method = parse_match_method(args.method);
  options.match.tuples = parse_tuple_set(args.tuples);
  options.match.chirality_distortion_weight = args.distortion_weight;
  options.match.chirality_hks_weight = args.hks_weight;
  options.match.chirality_frame_margin = args.frame_margin;
  options.match.chirality_frame_base = args.frame_base;
  options.match.chirality_frame_cyclic = args.frame_assignment == "cyclic";
  options.hands = args.hands;
  options.humanoid_poses = args.poses;
  options.tip_radius = args.tip_radius;
  if (!args.features_cache.empty()) options.features_of = feature_cache(args.features_cache, options.features);
  const eval::ChiralityRun run =
      eval::run_chirality(data, options, [](const std::string& line) { std::fprintf(stderr, "%s\n", line.c_str()); });

  json out = {{"data", args.data}, {"method", args.method}, {"tuples", args.tuples},
              {"tip_radius", args.tip_radius}, {"chirality_distortion_weight", args.distortion_weight},
              {"chirality_hks_weight", args.hks_weight},
              {"chirality_frame_margin", args.frame_margin}, {"chirality_frame_base", args.frame_base},
              {"chirality_frame_assignment", args.frame_assignment}, {"last_in_sample_hand", options.last_in_sample_hand},
              {"feature_seconds", run.feature_seconds}, {"match_seconds", run.match_seconds}};
  std::string table =
      "| column | pairs | queries | accuracy | AUC same | own mirror below | tips accuracy | palm accuracy |\n"
      "| --- | --- | --- | --- | --- | --- | --- | --- |\n";
  char line[512];
  json summaries = json::object();
  for (const Column& c : columns(options.last_in_sample_hand)) {
    const eval::ChiralitySummary s = eval::summarise(run, c.query, c.target);
    json js = summary_json(s);
    const bool hands = c.name != "humanoids";  // the tips and the palm frame are the hands' labels
    if (!hands) js.erase("tips_accuracy"), js.erase("palm_accuracy");
    summaries[c.name] = js;
    std::snprintf(line, sizeof line, "| %s | %d | %d | %.3f | %.3f | %d / %d |", c.name.c_str(), s.pairs, s.queries,
                  s.accuracy, s.auc, s.own_mirror_below, s.queries);
    table += line;
    if (hands) std::snprintf(line, sizeof line, " %.3f | %.3f |\n", s.tips_accuracy, s.palm_accuracy);
    else std::snprintf(line, sizeof line, " — | — |\n");
    table += line;
  }
  out["summary"] = summaries;
  table += decision_sources_table(run, options.last_in_sample_hand);

  // Per shape: extreme points, tips, the frames, and its decisions as a query.
  table += "\n| shape | sample | handedness | palm frame | junction frame | extreme | on tips | tips found | accuracy as query |"
           " min margin right | max margin wrong |\n| --- | --- | --- | --- | --- | --- | --- | --- | --- | --- | --- |\n";
  json shapes = json::array();
  std::vector<int> right(run.shapes.size(), 0), total(run.shapes.size(), 0);
  std::vector<double> min_right(run.shapes.size(), 1e300), max_wrong(run.shapes.size(), -1e300);
  json pairs = json::array();
  for (const auto& p : run.pairs) {
    ++total[p.a];
    const double margin = std::abs(p.margin);
    if (p.mirrored == p.truth) ++right[p.a], min_right[p.a] = std::min(min_right[p.a], margin);
    else max_wrong[p.a] = std::max(max_wrong[p.a], margin);
    pairs.push_back({{"a", run.shapes[p.a].name}, {"b", run.shapes[p.b].name}, {"truth_mirrored", p.truth},
                     {"mirrored", p.mirrored}, {"margin", std::isnan(p.margin) ? json() : json(p.margin)},
                     {"similarity", p.similarity}, {"tips_mirrored", p.tips_mirrored}, {"tips_margin", p.tips_margin},
                     {"palm_mirrored", p.palm_mirrored}, {"assignment", p.assignment},
                     {"same_assignment", p.same_assignment}, {"mirror_assignment", p.mirror_assignment},
                     {"frame", std::isnan(p.frame) ? json() : json(p.frame)}, {"frame_assignment", p.frame_assignment},
                     {"rerank_mirrored", p.rerank_mirrored}, {"match_ms", p.match_ms}});
  }
  for (size_t i = 0; i < run.shapes.size(); ++i) {
    const ChiralityShape& s = run.shapes[i];
    int on_tips = 0;
    for (int t : s.extreme_tip) on_tips += t >= 0;
    json js = {{"name", s.name}, {"group", s.group}, {"in_sample", s.in_sample}, {"handedness", s.handedness},
               {"extreme_points", s.features.num_extreme()}, {"accuracy_as_query", total[i] ? 1.0 * right[i] / total[i] : 0.0}};
    if (s.group == "hand") {
      js["palm_frame"] = s.palm_frame;
      js["junction_frame"] = s.junction_frame;
      js["extreme_on_tips"] = on_tips;
      js["tips_found"] = s.tips_found;
      js["tip_distance"] = s.tip_distance;
      js["extreme_tip"] = s.extreme_tip;
      js["cycle"] = s.cycle;
    }
    shapes.push_back(js);
    std::snprintf(line, sizeof line, "| %s | %s | %+d | %+.3f | %+.3f | %d | %d | %d | %.3f | %.4f | %.4f |\n",
                  s.name.c_str(), s.in_sample ? "in" : "out", s.handedness, s.palm_frame, s.junction_frame,
                  s.features.num_extreme(), on_tips, s.tips_found, total[i] ? 1.0 * right[i] / total[i] : 0.0,
                  min_right[i] < 1e300 ? min_right[i] : NAN, max_wrong[i] > -1e300 ? max_wrong[i] : NAN);
    table += line;
  }
  out["shapes"] = shapes;
  out["pairs"] = pairs;
  out["seconds"] = seconds_since(start);
  return {out, table};
}

}  // namespace

void add_eval_chirality_command(CLI::App* eval) {
  auto args = std::make_shared<ChiralityArgs>();
  auto* cmd = add_eval_subcommand(eval, "chirality",
                                  "handedness decisions and chirality retrieval on the SHREC'07 hands and mirrors "
                                  "(issue 15, docs/chirality.md)",
                                  args, run_chirality_eval, "chirality", 1);
  cmd->add_option("--method", args->method, "the matcher's extreme search")
      ->check(CLI::IsMember({"paper", "exhaustive", "partial"}))->capture_default_str();
  cmd->add_option("--tuples", args->tuples, "tuples of the SRD cost: cyclic or all")
      ->check(CLI::IsMember({"cyclic", "all"}))->capture_default_str();
  cmd->add_option("--features-cache", args->features_cache,
                  "keep the shapes' features in DIR and reuse them (for measuring matcher changes)");
  cmd->add_option("--hands", args->hands, "the hands (default 181-200)")->delimiter(',');
  cmd->add_option("--poses", args->poses, "humanoid poses")->capture_default_str();
  cmd->add_option("--tip-radius", args->tip_radius, "geodesic radius (area 1) within which an extreme finds a tip")
      ->capture_default_str();
  cmd->add_option("--chirality-distortion-weight", args->distortion_weight,
                  "MatchOptions::chirality_distortion_weight of the kAny decision")->capture_default_str();
  cmd->add_option("--chirality-hks-weight", args->hks_weight, "MatchOptions::chirality_hks_weight of the kAny decision")
      ->capture_default_str();
  cmd->add_option("--chirality-frame-margin", args->frame_margin,
                  "MatchOptions::chirality_frame_margin: below this margin the protrusion frame decides (0: never)")
      ->capture_default_str();
  cmd->add_option("--chirality-frame-base", args->frame_base, "MatchOptions::chirality_frame_base")
      ->capture_default_str();
  cmd->add_option("--chirality-frame-assignment", args->frame_assignment,
                  "the assignment the frame is read on: the best cyclic-order one, or the match's own "
                  "(MatchOptions::chirality_frame_cyclic, docs/design.md §4.6)")
      ->check(CLI::IsMember({"cyclic", "match"}))->capture_default_str();
}

}  // namespace srd::cli
