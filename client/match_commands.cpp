// srd features / match: the paper's §5 pipeline on mesh files, no server.

#include <chrono>
#include <cmath>
#include <cstdio>
#include <memory>
#include <optional>
#include <string>
#include <vector>

#include <nlohmann/json.hpp>
#include <tbb/parallel_for.h>

#include "client/commands.hpp"
#include "core/consensus.hpp"
#include "core/enum_names.hpp"
#include "core/error.hpp"
#include "core/features.hpp"
#include "core/matcher.hpp"
#include "core/mesh_check.hpp"
#include "core/mesh_io.hpp"

namespace srd::cli {
namespace {

using json = nlohmann::ordered_json;

struct FileFeatures {
  std::string path;
  PreparedMesh prepared;
  ShapeFeatures features;
  double load_ms = 0;
};

FileFeatures file_features(const std::string& path, const FeatureOptions& options) {
  FileFeatures out;
  out.path = path;
  LoadedMesh loaded = load_mesh_file(path);
  out.prepared = std::move(loaded.prepared);
  out.load_ms = loaded.load_ms + loaded.prepare_ms;
  out.features = compute_features(out.prepared, options);
  return out;
}

json timings_json(const std::map<std::string, double>& timings) {
  json j = json::object();
  for (const auto& [name, ms] : timings) j[name] = ms;
  return j;
}

json features_json(const FileFeatures& f) {
  const ShapeFeatures& s = f.features;
  json sparse = json::array(), extreme = json::array();
  for (int v : s.sparse) sparse.push_back(s.input_vertex[v]);
  for (int i = 0; i < s.num_extreme(); ++i) extreme.push_back(s.input_vertex[s.extreme_vertex(i)]);
  json timings = timings_json(s.timings_ms);
  timings["load_and_prepare"] = f.load_ms;
  return json{{"mesh", f.path},
              {"vertices", s.num_input_vertices},
              {"prepared_vertices", s.num_vertices},
              {"faces", s.num_faces},
              {"sparse_count", s.sparse.size()},
              {"extreme_count", s.num_extreme()},
              {"sparse_radius", s.sparse_radius},
              {"hks_time", s.hks_time},
              {"sparse", sparse},
              {"extreme", extreme},
              {"eigenvalues", std::vector<double>(s.eigenvalues.data(), s.eigenvalues.data() + s.eigenvalues.size())},
              {"embedding_eigenvalues", std::vector<double>(s.embedding_eigenvalues.data(),
                                                            s.embedding_eigenvalues.data() + s.embedding_eigenvalues.size())},
              {"tuple_srds", s.tuple_srds.histograms().size() / std::max(1, 3 * s.tuple_srds.bins() * s.tuple_srds.bins()) * 24},
              {"warnings", s.warnings},
              {"timings_ms", timings}};
}

// Figure 8 of the paper: matched points coloured the same. Every source vertex takes the colour
// of its geodesically nearest source sparse point; every target vertex the colour of the source
// sparse point matched to its nearest target sparse point (unmatched target points are grey).
Eigen::Matrix<unsigned char, Eigen::Dynamic, 3> sparse_palette(int n) {
  Eigen::Matrix<unsigned char, Eigen::Dynamic, 3> colors(n, 3);
  for (int i = 0; i < n; ++i) {
    const double h = std::fmod(i * 0.618033988749895, 1.0) * 6.0;  // golden-ratio hues
    const double x = 1.0 - std::abs(std::fmod(h, 2.0) - 1.0);
    double rgb[3] = {0, 0, 0};
    const int sector = static_cast<int>(h);
    const int big[6] = {0, 1, 1, 2, 2, 0}, small[6] = {1, 0, 2, 1, 0, 2};
    rgb[big[sector]] = 1.0;
    rgb[small[sector]] = x;
    for (int c = 0; c < 3; ++c) colors(i, c) = static_cast<unsigned char>(40 + 215 * rgb[c]);
  }
  return colors;
}

void write_correspondence_plys(const std::string& prefix, const FileFeatures& a, const FileFeatures& b,
                               const MatchResult& result) {
  const int n = static_cast<int>(a.features.sparse.size());
  const auto palette = sparse_palette(n);
  std::vector<int> target_position(b.features.num_vertices, -1);
  for (size_t i = 0; i < b.features.sparse.size(); ++i) target_position[b.features.sparse[i]] = static_cast<int>(i);
  std::vector<int> colour_of_target_sparse(b.features.sparse.size(), -1);
  for (int i = 0; i < n; ++i) {
    const int t = target_position[result.sparse[i].second];
    if (colour_of_target_sparse[t] < 0) colour_of_target_sparse[t] = i;
  }
  const std::vector<int> na = nearest_sparse(a.features), nb = nearest_sparse(b.features);
  PlyProperties pa, pb;
  pa.vertex_colors.resize(a.features.num_vertices, 3);
  for (int v = 0; v < a.features.num_vertices; ++v) pa.vertex_colors.row(v) = palette.row(na[v]);
  pb.vertex_colors.resize(b.features.num_vertices, 3);
  for (int v = 0; v < b.features.num_vertices; ++v) {
    const int c = colour_of_target_sparse[nb[v]];
    if (c >= 0) pb.vertex_colors.row(v) = palette.row(c);
    else pb.vertex_colors.row(v) << 128, 128, 128;
  }
  write_ply(prefix + "source.ply", a.prepared.mesh, pa);
  write_ply(prefix + "target.ply", b.prepared.mesh, pb);
}

struct MatchArgs {
  std::string source, target, out, ply_out, server;
  std::string method = match_method_name(MatchOptions{}.method);
  std::string metric = srd_metric_name(MatchOptions{}.metric);
  std::string chirality = chirality_name(MatchOptions{}.chirality);
  bool dense = MatchOptions{}.dense, one_to_one = MatchOptions{}.one_to_one_sparse, zoomout = MatchOptions{}.zoomout,
       orient_embedding = MatchOptions{}.orient_embedding, orient_zoomout = MatchOptions{}.orient_zoomout;
  double limb_frame_side = MatchOptions{}.limb_frame_side;
  int limb_frame_extremes = MatchOptions{}.limb_frame_extremes;
  ChannelOptions security;           // with --server: TLS and token
  std::vector<std::string> through;  // consensus shapes: mesh files, or with --server stored ids
  FeatureOptions features;
  std::vector<CLI::Option*> local_only;  // options a match with --server cannot honour
};

MatchReport offline_match(const MatchArgs& args, const MatchOptions& options) {
  if (consensus_auto_k(args.through))
    throw invalid_argument("--through auto takes the source's Retrieve hits from a store: it needs --server");
  const FeatureOptions& feature_options = args.features;
  FileFeatures a, b;
  // The shapes' pipelines are independent: one task each (docs/design.md §6); the consensus shapes need
  // no dense data.
  std::vector<FileFeatures> through(args.through.size());
  FeatureOptions through_options = feature_options;
  through_options.dense_data = false;
  tbb::parallel_for(-2, static_cast<int>(through.size()), [&](int i) {
    if (i == -2) a = file_features(args.source, feature_options);
    else if (i == -1) b = file_features(args.target, feature_options);
    else through[i] = file_features(args.through[i], through_options);
  });
  MatchReport report;
  MatchResult r;
  if (through.empty()) {
    r = Matcher(options).match(a.features, b.features);
  } else {
    std::vector<const ShapeFeatures*> collection;
    for (const FileFeatures& x : through) collection.push_back(&x.features);
    ConsensusMatch c = consensus_match(a.features, b.features, collection, options);
    r = std::move(c.match);
    report.consensus = ConsensusReport{
        c.consensus.through < 0 ? std::nullopt : std::optional(args.through[c.consensus.through]),
        c.consensus.support, c.consensus.direct_support};
  }
  report.source = args.source;
  report.target = args.target;
  report.method = options.method;
  report.extreme = input_vertex_pairs(a.features, b.features, r.extreme);
  report.sparse = input_vertex_pairs(a.features, b.features, r.sparse);
  if (args.dense) report.dense = input_vertex_dense_map(a.features, b.features, r.dense);
  const MatchCandidate& chosen = r.chosen_candidate();
  report.signs = chosen.signs;
  report.order = chosen.order;
  report.cost = r.cost;
  report.distortion = r.distortion;
  report.srd_decided = r.srd_decided;
  report.mirrored = chosen.mirrored;
  report.chirality_margin = r.chirality_margin;
  report.chirality_frame = r.chirality_frame;
  report.orientation_consistency = r.orientation_consistency;
  report.limb_frame = r.limb_frame;
  report.limb_frame_replaced = r.limb_frame_replaced;
  report.candidates = static_cast<int>(r.candidates.size());
  report.jain_zhang_choice_agrees = r.jain_zhang_choice == r.chosen;
  report.zoomout_start = r.zoomout_start;
  report.warnings = r.warnings;
  for (const auto& w : a.features.warnings) report.warnings.push_back("source: " + w);
  for (const auto& w : b.features.warnings) report.warnings.push_back("target: " + w);
  report.timings_ms = {{"source_features", a.features.timings_ms},
                       {"target_features", b.features.timings_ms},
                       {"match", r.timings_ms}};
  if (!args.ply_out.empty()) write_correspondence_plys(args.ply_out, a, b, r);
  return report;
}

void run_match(const MatchArgs& args) {
  MatchOptions options;
  options.method = parse_match_method(args.method);
  options.metric = parse_srd_metric(args.metric);
  options.chirality = parse_chirality(args.chirality);
  options.dense = args.dense;
  options.one_to_one_sparse = args.one_to_one;
  options.orient_embedding = args.orient_embedding;
  options.zoomout = args.zoomout;
  options.orient_zoomout = args.orient_zoomout;
  options.limb_frame_side = args.limb_frame_side;
  options.limb_frame_extremes = args.limb_frame_extremes;
  MatchReport report;
  if (!args.server.empty()) {  // SOURCE and TARGET are stored ids (or files sent inline)
    // The server computes features with its own parameters and has no mesh to colour.
    for (const CLI::Option* option : args.local_only)
      if (option->count() > 0)
        throw invalid_argument(option->get_name(false, true) +
                               " cannot be used with --server (the server's stored features apply; no mesh is read here)");
    report = remote_match(args.server, args.security, args.source, args.target, options, args.through);
  } else {
    report = offline_match(args, options);
  }
  write_text(args.out, match_json(report).dump(args.out.empty() ? 2 : -1) + "\n", stdout);
}

}  // namespace

std::optional<int> consensus_auto_k(const std::vector<std::string>& through) {
  if (through.size() != 1 || through[0].rfind("auto", 0) != 0) return std::nullopt;
  if (through[0] == "auto") return 0;
  const std::string k = through[0].substr(4);
  if (k.size() < 2 || k[0] != ':' || k.find_first_not_of("0123456789", 1) != std::string::npos || k.size() > 4 ||
      std::stoi(k.substr(1)) < 1)
    throw invalid_argument("--through: '" + through[0] + "' is not auto or auto:K with K ≥ 1");
  return std::stoi(k.substr(1));
}

nlohmann::ordered_json match_json(const MatchReport& r) {
  auto pairs = [](const std::vector<std::pair<int, int>>& p) {
    json out = json::array();
    for (const auto& [s, t] : p) out.push_back({s, t});
    return out;
  };
  auto or_null = [](const auto& value) { return value ? json(*value) : json(nullptr); };
  auto finite_or_null = [](double value) { return std::isfinite(value) ? json(value) : json(nullptr); };  // NaN: not decided / read
  json out = {{"source", r.source}, {"target", r.target}, {"method", match_method_name(r.method)},
              {"extreme", pairs(r.extreme)}, {"sparse", pairs(r.sparse)}};
  if (r.dense) out["dense"] = *r.dense;
  out["signs"] = or_null(r.signs);
  out["order"] = or_null(r.order);
  out["cost"] = r.cost;
  out["distortion"] = r.distortion;
  out["srd_decided"] = r.srd_decided;
  out["mirrored"] = r.mirrored;
  out["chirality_margin"] = finite_or_null(r.chirality_margin);
  out["chirality_frame"] = finite_or_null(r.chirality_frame);
  out["orientation_consistency"] = finite_or_null(r.orientation_consistency);
  out["limb_frame"] = finite_or_null(r.limb_frame);
  out["limb_frame_replaced"] = r.limb_frame_replaced;
  out["candidates"] = or_null(r.candidates);
  out["jain_zhang_choice_agrees"] = or_null(r.jain_zhang_choice_agrees);
  if (r.zoomout_start > 0) out["zoomout_start"] = r.zoomout_start;
  if (r.consensus)
    out["consensus"] = {{"through", or_null(r.consensus->through)},
                        {"support", r.consensus->support},
                        {"direct_support", r.consensus->direct_support}};
  out["warnings"] = r.warnings;
  json timings = json::object();
  for (const auto& [part, stages] : r.timings_ms) timings[part] = timings_json(stages);
  out["timings_ms"] = timings;
  return out;
}

CLI::Option* add_binning_option(CLI::App* cmd, bool& soft_bins) {
  return cmd
      ->add_option_function<std::string>(
          "--binning", [&soft_bins](const std::string& name) { soft_bins = parse_binning(name); },
          "SRD histogram binning: soft (bilinear, circular across +-pi) or hard")
      ->check(CLI::IsMember(enum_names(kBinningNames)))
      ->default_str(binning_name(soft_bins));
}

void add_json_noop(CLI::App* cmd) {
  cmd->add_flag("--json")->description("accepted and ignored: JSON is this command's only output");
}

std::vector<CLI::Option*> add_feature_options(CLI::App* cmd, FeatureOptions& o) {
  std::vector<CLI::Option*> added;
  auto add = [&](CLI::Option* option) { added.push_back(option); };
  add(cmd->add_option("--bins", o.srd.bins, "SRD bins k per angle (even)")->capture_default_str());
  add(add_binning_option(cmd, o.srd.soft_bins));
  add(cmd->add_option("--gradient-threshold", o.srd.gradient_threshold,
                      "leave out faces whose gradient is below this fraction of the field's median")
          ->capture_default_str());
  add(cmd->add_option("--gradient-weight", o.srd.gradient_weight, kGradientWeightHelp)->capture_default_str());
  add(cmd->add_option("--eigenpairs", o.spectrum.num_eigenpairs, "Laplace-Beltrami eigenpairs for the HKS")
          ->capture_default_str());
  add(cmd->add_option("--hks-time", o.hks_time_factor, "HKS time in units of 1/lambda_1")->capture_default_str());
  add(cmd->add_option("--sparse-points", o.sampling.target_sparse_points, "about this many sparse points")
          ->capture_default_str());
  add(cmd->add_option("--dense-basis", o.dense_basis,
                      "keep this many eigenvectors for the ZoomOut refinement of dense maps (0: none)")
          ->capture_default_str());
  return added;
}

void add_match_commands(CLI::App& app) {
  auto* features = app.add_subcommand("features", "the per-shape features a match needs (JSON)");
  auto path = std::make_shared<std::string>();
  auto options = std::make_shared<FeatureOptions>();
  features->add_option("MESH", *path, "mesh file")->required();
  add_feature_options(features, *options);
  add_json_noop(features);
  features->callback([path, options] {
    std::printf("%s\n", features_json(file_features(*path, *options)).dump(2).c_str());
  });

  auto* match = app.add_subcommand("match", "match two shapes: extreme, sparse and dense correspondences (JSON)");
  auto args = std::make_shared<MatchArgs>();
  match->add_option("SOURCE", args->source, "source mesh (with --server: a stored id)")->required();
  match->add_option("TARGET", args->target, "target mesh (with --server: a stored id)")->required();
  match->add_option("--server", args->server, "ask srd-server at host:port (stored features, no mesh work)");
  add_channel_options(match, args->security);
  match->add_flag("--dense", args->dense, "also map every source vertex");
  match->add_option("--method", args->method,
                    "paper (sign search by SRD), exhaustive (extremes first) or partial (extremes first, "
                    "some may stay unmatched)")
      ->check(CLI::IsMember(enum_names(kMatchMethodNames)))->capture_default_str();
  match->add_option("--metric", args->metric, "SRD distance: " + enum_choices(kSrdMetricNames))
      ->check(CLI::IsMember(enum_names(kSrdMetricNames)))->capture_default_str();
  match->add_option("--chirality", args->chirality, enum_choices(kChiralityNames) + " (docs/design.md §3)")
      ->check(CLI::IsMember(enum_names(kChiralityNames)))->capture_default_str();
  args->local_only = add_feature_options(match, args->features);
  match->add_flag("--one-to-one", args->one_to_one, "one-to-one sparse matching (Hungarian)");
  match->add_flag("--orient-embedding,!--no-orient-embedding", args->orient_embedding, kOrientEmbeddingHelp)
      ->capture_default_str();
  match->add_flag("!--no-zoomout", args->zoomout,
                  "do not refine the dense map by ZoomOut (it is refined when both features carry --dense-basis)");
  match->add_flag("--orient-zoomout,!--no-orient-zoomout", args->orient_zoomout, kOrientZoomOutHelp)->capture_default_str();
  match->add_option("--limb-frame-side", args->limb_frame_side, kLimbFrameSideHelp)->capture_default_str();
  match->add_option("--limb-frame-extremes", args->limb_frame_extremes, kLimbFrameExtremesHelp)->capture_default_str();
  match->add_option("--through", args->through,
                    "collection consensus: check the extreme assignment against its compositions through these "
                    "shapes (mesh files; with --server stored ids), core/consensus.hpp; with --server, auto[:K] "
                    "takes the source's own top K Retrieve hits (default 8)")
      ->delimiter(',');
  match->add_option("--out", args->out, "write the JSON here instead of stdout");
  add_json_noop(match);
  args->local_only.push_back(match->add_option("--ply-out", args->ply_out,
                                               "write PREFIXsource.ply and PREFIXtarget.ply coloured by correspondence"));
  match->callback([args] { run_match(*args); });
}

}  // namespace srd::cli
