// srd eval correspondence: the KLF11 protocol on the BIM pairs of SHREC'07 (docs/design.md §5), in
// stages: the pairs of the chosen classes → every mesh loaded once (features; for targets the
// evaluation geodesics) → for +consensus every pairwise extreme assignment of a class → every
// pair matched by every method, its errors per label → per class and method the KLF11 summary,
// beside BIM's own → JSON and the markdown table. For +auto the consensus collection of s → t is
// s's top K by Retrieve's order over every mesh of the data (core/consensus_auto.hpp), not its class.

#include <algorithm>
#include <atomic>
#include <cmath>
#include <cstdio>
#include <map>
#include <memory>
#include <mutex>
#include <string>
#include <tuple>
#include <utility>
#include <vector>

#include <nlohmann/json.hpp>
#include <tbb/parallel_for.h>

#include "client/commands.hpp"
#include "client/eval/exact_geodesic.hpp"
#include "client/eval/klf11.hpp"
#include "client/eval/shrec.hpp"
#include "client/eval_commands.hpp"
#include "client/eval_feature_cache.hpp"
#include "core/consensus.hpp"
#include "core/consensus_auto.hpp"
#include "core/error.hpp"
#include "core/features.hpp"
#include "core/flip_repair.hpp"
#include "core/matcher.hpp"
#include "core/mesh_check.hpp"
#include "core/mesh_io.hpp"
#include "core/orientation_consistency.hpp"
#include "core/retrieval.hpp"

namespace srd::cli {
namespace {

using json = nlohmann::ordered_json;
using eval::ShrecData;
using eval::shrec_class_of_mesh;

struct CorrespondenceArgs {
  std::string data = std::string(SRD_DATA_DIR) + "/shrec07";
  std::string out, table;
  std::vector<std::string> classes = {"human", "hand", "armadillo"};
  std::vector<std::string> methods = {"paper", "exhaustive"};
  int steiner_points = 3;
  int validate_exact = 3;  // target meshes whose first label is also solved exactly (CGAL)
  FeatureOptions features;
  std::string tuples = tuple_set_name(MatchOptions{}.tuples);
  std::string metric = srd_metric_name(MatchOptions{}.metric);
  bool orient_embedding = MatchOptions{}.orient_embedding;
  bool orient_zoomout = MatchOptions{}.orient_zoomout;
  double limb_frame_side = MatchOptions{}.limb_frame_side;
  int limb_frame_extremes = MatchOptions{}.limb_frame_extremes;
  int zoomout = 40;  // ZoomOut's last basis size for the methods with "+zoomout"
  int auto_k = kConsensusAutoK;  // +auto: the consensus collection's size
  std::string cache;             // +auto: the features cache of every mesh (srd eval retrieval --cache)
};

// "method[:chirality][+consensus|+auto][+zoomout][+repair]": paper, exhaustive, partial, paper:any,
// partial+consensus, partial+auto, paper+zoomout, paper+repair, ... (chirality same by default;
// +consensus checks each pair's extreme assignment against its compositions through the other
// meshes of the class, core/consensus.hpp; +auto the same through the source's top --auto-k
// retrieval hits among every mesh of the data, the target left out — no class label reaches the
// matcher, docs/design.md §3 consensus auto; +zoomout refines the dense map, core/zoomout.hpp; +repair tries the
// flip repair's alternatives on a flagged match, core/flip_repair.hpp — always made and recorded
// per pair, so the detector's threshold can be studied from the JSON).
struct MethodSpec {
  MatchMethod method;
  Chirality chirality;
  bool consensus = false, refine = false, repair = false;
  bool auto_consensus = false;  // +auto
  bool uses_consensus() const { return consensus || auto_consensus; }
};

MethodSpec parse_method_spec(const std::string& name) {
  size_t plus = name.find('+');
  const std::string base = name.substr(0, plus);
  const auto colon = base.find(':');
  MethodSpec spec{parse_match_method(base.substr(0, colon)),
                  parse_chirality(colon == std::string::npos ? "same" : base.substr(colon + 1))};
  while (plus != std::string::npos) {
    const size_t next = name.find('+', plus + 1);
    const std::string modifier = name.substr(plus + 1, next == std::string::npos ? std::string::npos : next - plus - 1);
    bool& flag = modifier == "consensus" ? spec.consensus
                 : modifier == "auto"    ? spec.auto_consensus
                 : modifier == "repair"  ? spec.repair
                                         : spec.refine;
    if ((modifier != "consensus" && modifier != "auto" && modifier != "zoomout" && modifier != "repair") || flag)
      throw invalid_argument("--methods: '" + name + "': '+" + modifier +
                             "' is not +consensus, +auto, +zoomout or +repair, or comes twice");
    flag = true;
    plus = next;
  }
  if (spec.consensus && spec.auto_consensus)
    throw invalid_argument("--methods: '" + name + "': +consensus (the class) and +auto (retrieval) are two collections; give one");
  return spec;
}

MatchOptions match_options(const MethodSpec& spec, const CorrespondenceArgs& args) {
  MatchOptions options;
  options.method = spec.method;
  options.chirality = spec.chirality;
  options.tuples = parse_tuple_set(args.tuples);
  options.metric = parse_srd_metric(args.metric);
  options.orient_embedding = args.orient_embedding;
  options.orient_zoomout = args.orient_zoomout;
  options.limb_frame_side = args.limb_frame_side;
  options.limb_frame_extremes = args.limb_frame_extremes;
  return options;
}

// One mesh, loaded once: the prepared mesh, its features (dense data on), and for targets the
// evaluation distances from every labelled vertex.
struct MeshJob {
  int mesh = 0;
  bool is_target = false, validate = false;  // validate: also solve label 0 exactly (CGAL)
  PreparedMesh prepared;
  ShapeFeatures features;
  std::vector<int> labels;          // prepared vertex per label
  Eigen::MatrixXd label_distances;  // V × labels, Steiner-graph geodesics (area 1)
  double features_seconds = 0, geodesic_seconds = 0;
  double exact_mean = -1, exact_max = -1;  // Steiner vs CGAL on label 0 (validated meshes)
};

// The meshes of the pairs, each once, in the order the pairs name them.
struct MeshSet {
  std::vector<MeshJob> jobs;
  std::map<int, int> index;  // mesh → job
  const MeshJob& at(int mesh) const { return jobs[index.at(mesh)]; }
};

MeshSet mesh_set(const std::vector<std::pair<int, int>>& pairs, int validate_exact) {
  MeshSet set;
  for (const auto& [s, t] : pairs)
    for (int m : {s, t})
      if (!set.index.count(m)) {
        set.index[m] = static_cast<int>(set.jobs.size());
        set.jobs.push_back({});
        set.jobs.back().mesh = m;
      }
  for (const auto& p : pairs) set.jobs[set.index[p.second]].is_target = true;
  int validated = 0;
  for (size_t j = 0; j < set.jobs.size() && validated < validate_exact; ++j)
    if (set.jobs[j].is_target) set.jobs[j].validate = true, ++validated;
  return set;
}

void load_mesh(MeshJob& job, const ShrecData& data, const FeatureOptions& feature_options, int steiner_points) {
  auto t0 = Clock::now();
  job.prepared = prepare_mesh(read_mesh(data.mesh_path(job.mesh)));
  job.labels = data.label_vertices(job.mesh, job.prepared);
  job.features = compute_features(job.prepared, feature_options);
  job.features_seconds = seconds_since(t0);
  if (!job.is_target) return;
  t0 = Clock::now();
  job.label_distances = eval::SteinerGeodesicDistance(job.prepared.mesh, steiner_points).distances(job.labels);
  job.geodesic_seconds = seconds_since(t0);
  if (!job.validate) return;
  const Eigen::MatrixXd exact = eval::exact_geodesic_distances(job.prepared.mesh, {job.labels[0]});
  const eval::RelativeErrors e = eval::relative_errors(job.label_distances.leftCols(1), exact, 0.05);
  job.exact_mean = e.mean;
  job.exact_max = e.max;
}

// Per mesh once, in parallel.
void load_meshes(MeshSet& set, const ShrecData& data, const FeatureOptions& feature_options, int steiner_points) {
  std::mutex progress;
  std::atomic<int> done{0};
  tbb::parallel_for(0, static_cast<int>(set.jobs.size()), [&](int j) {
    MeshJob& job = set.jobs[j];
    load_mesh(job, data, feature_options, steiner_points);
    std::lock_guard lock(progress);
    std::fprintf(stderr, "[%3d/%zu] mesh %d: features %.2f s, %d extreme points, geodesics %.2f s\n", ++done,
                 set.jobs.size(), job.mesh, job.features_seconds, job.features.num_extreme(), job.geodesic_seconds);
  });
}

// For +auto: every mesh of the data (all classes), its features without dense data (from
// --cache when it holds them) and retrieval vector; per pair s → t its consensus collection, the
// first --auto-k of s's retrieval order over the other meshes with t left out — what srd-server's
// consensus_auto takes from its own Retrieve over a store of these meshes.
struct AutoCollections {
  std::map<int, ShapeFeatures> features;                    // mesh → features (every mesh of the data)
  std::map<std::pair<int, int>, std::vector<int>> through;  // pair → its collection, best first
};

AutoCollections auto_collections(const std::vector<std::pair<int, int>>& pairs, const ShrecData& data,
                                 const CorrespondenceArgs& args) {
  AutoCollections a;
  std::vector<int> all;
  for (const auto& c : eval::shrec_classes())
    for (int i = 0; i < 20; ++i) all.push_back(c.first_mesh + i);
  std::vector<ShapeFeatures> features(all.size());
  std::atomic<int> done{0};
  tbb::parallel_for(0, static_cast<int>(all.size()), [&](int i) {
    features[i] = cached_mesh_features(all[i], data, args.features, args.cache);
    std::fprintf(stderr, "\r[%3d/%zu] +auto: features of every mesh", ++done, all.size());
  });
  std::fprintf(stderr, "\n");
  const RetrievalOptions retrieval;  // srd-server's defaults (ServerOptions::retrieval)
  std::vector<std::vector<float>> vectors;
  for (const ShapeFeatures& f : features) vectors.push_back(retrieval_vector(f, retrieval.weights));
  std::map<int, std::vector<int>> ranked;  // source → the other meshes in its retrieval order
  for (const auto& [s, t] : pairs) {
    if (ranked.count(s)) continue;
    std::vector<int> others;
    std::vector<const std::vector<float>*> collection;
    int query = -1;
    for (size_t i = 0; i < all.size(); ++i)
      if (all[i] == s) query = static_cast<int>(i);
      else others.push_back(all[i]), collection.push_back(&vectors[i]);
    if (query < 0) throw invalid_argument("+auto: mesh " + std::to_string(s) + " is not one of the data's meshes");
    for (int position : retrieval_order(vectors[query], collection, retrieval))
      ranked[s].push_back(others[position]);
  }
  for (const auto& p : pairs) a.through[p] = consensus_auto_collection(ranked.at(p.first), p.second, args.auto_k);
  for (size_t i = 0; i < all.size(); ++i) a.features[all[i]] = std::move(features[i]);
  return a;
}

// For +consensus: the extreme assignment of every ordered pair of meshes of a class (the meshes
// the pairs load), per method, with the seconds each took; for +auto those of s → t, s → x and
// x → t for every x of each pair's collection. Methods whose pairwise matches are the same
// (method and chirality) share a table.
struct Pairwise {
  std::vector<int> assignment;
  double seconds = 0;
};
struct ConsensusTables {
  std::vector<std::map<std::pair<int, int>, Pairwise>> tables;  // per method
  std::vector<int> table_of;                                   // method → the method whose table it uses
  std::map<int, std::vector<int>> class_meshes;                // class → its loaded meshes
  AutoCollections auto_collections;                            // +auto's (empty without)
  // A mesh's features: the loaded ones (as +consensus matches them), else +auto's.
  const ShapeFeatures& features(const MeshSet& meshes, int mesh) const {
    return meshes.index.count(mesh) ? meshes.at(mesh).features : auto_collections.features.at(mesh);
  }
};

ConsensusTables consensus_tables(const std::vector<MethodSpec>& methods, const MeshSet& meshes,
                                 const std::vector<std::pair<int, int>>& pairs, const ShrecData& data,
                                 const CorrespondenceArgs& args) {
  ConsensusTables c;
  c.tables.resize(methods.size());
  c.table_of.resize(methods.size());
  for (int m = 0; m < static_cast<int>(methods.size()); ++m) {
    c.table_of[m] = m;
    for (int e = 0; e < m; ++e)
      if (methods[e].uses_consensus() && methods[e].method == methods[m].method &&
          methods[e].chirality == methods[m].chirality) {
        c.table_of[m] = e;
        break;
      }
  }
  for (const MeshJob& job : meshes.jobs) c.class_meshes[shrec_class_of_mesh(job.mesh)].push_back(job.mesh);
  if (std::any_of(methods.begin(), methods.end(), [](const MethodSpec& m) { return m.auto_consensus; }))
    c.auto_collections = auto_collections(pairs, data, args);
  std::vector<std::tuple<int, int, int>> work;  // method, source, target
  auto need = [&](int m, int x, int y) {
    if (c.tables[m].emplace(std::pair{x, y}, Pairwise{}).second) work.emplace_back(m, x, y);
  };
  for (int m = 0; m < static_cast<int>(methods.size()); ++m) {
    if (!methods[m].uses_consensus()) continue;
    const int table = c.table_of[m];
    if (methods[m].consensus)
      for (const auto& [k, class_meshes] : c.class_meshes)
        for (int x : class_meshes)
          for (int y : class_meshes)
            if (x != y) need(table, x, y);
    if (methods[m].auto_consensus)
      for (const auto& [s, t] : pairs) {
        need(table, s, t);
        for (int x : c.auto_collections.through.at({s, t})) need(table, s, x), need(table, x, t);
      }
  }
  tbb::parallel_for(0, static_cast<int>(work.size()), [&](int i) {
    const auto [m, x, y] = work[i];
    const auto t0 = Clock::now();
    Pairwise& p = c.tables[m].at({x, y});  // the map's nodes exist: no insertion here
    p.assignment = Matcher(match_options(methods[m], args)).match(c.features(meshes, x), c.features(meshes, y))
                       .extreme_assignment;
    p.seconds = seconds_since(t0);
  });
  if (!work.empty()) std::fprintf(stderr, "consensus: %zu pairwise extreme assignments\n", work.size());
  return c;
}

struct PairOutcome {
  int source = 0, target = 0;
  eval::PairErrors errors;
  double match_seconds = 0;
  // +consensus: the mesh whose composition replaced the direct assignment (−1: none), the supports.
  int consensus_through = -1, consensus_support = 0, direct_support = 0;
  std::vector<int> consensus_collection;  // +auto: the meshes it went through, best first
  // +consensus: the best-supported composition whether or not it passed the margin (−1: none
  // beat the direct assignment), and its match's errors, so that the margin can be chosen from
  // the JSON (support / direct_support ≥ margin keeps it; docs/flips.md, leave-one-class-out).
  int candidate_through = -1;
  eval::PairErrors candidate_errors;
  // The flip detector on the kept map: dense (the match's orientation_consistency) and on its
  // sparse map alone (what a match without a dense map reports).
  OrientationConsistency dense_consistency, sparse_consistency;
  // +repair: whether the direct match was flagged, the candidate kept (−1: none), and every
  // candidate tried with its detector value and its own KLF11 errors.
  struct Alternative {
    std::string origin;
    int rank = 0;
    double consistency = 0, sparse_consistency = 0;
    eval::PairErrors errors;
  };
  bool repair = false, flagged = false;
  int kept = -1;
  eval::PairErrors direct_errors;
  OrientationConsistency direct_dense_consistency;
  std::vector<Alternative> alternatives;
};

// The detector on a match's sparse map alone (the dense map set aside).
OrientationConsistency sparse_only(const ShapeFeatures& source, const ShapeFeatures& target, MatchResult r,
                                   Chirality chirality) {
  r.dense.clear();
  return match_orientation_consistency(source, target, r, chirality);
}

// The +consensus match of s → t: the direct assignment checked against its compositions through
// every other mesh of the class (+auto: through the pair's retrieval collection). Its own
// pairwise matches count in its time.
MatchResult consensus_match(const Matcher& matcher, int s, int t, const MeshSet& meshes,
                            const ConsensusTables& consensus, int method, bool by_retrieval,
                            const std::vector<int>& symmetric_label, PairOutcome& o) {
  const auto& table = consensus.tables[consensus.table_of[method]];
  double pairwise_seconds = table.at({s, t}).seconds;
  std::vector<std::vector<int>> compositions;
  std::vector<int> through;
  if (by_retrieval) o.consensus_collection = consensus.auto_collections.through.at({s, t});
  for (int x : by_retrieval ? o.consensus_collection : consensus.class_meshes.at(shrec_class_of_mesh(s))) {
    if (x == s || x == t) continue;
    compositions.push_back(compose_assignments(table.at({s, x}).assignment, table.at({x, t}).assignment));
    through.push_back(x);
    pairwise_seconds += table.at({s, x}).seconds + table.at({x, t}).seconds;
  }
  const ConsensusResult c = consensus_assignment(table.at({s, t}).assignment, compositions);
  o.consensus_through = c.through < 0 ? -1 : through[c.through];
  o.consensus_support = c.support;
  o.direct_support = c.direct_support;
  o.match_seconds = pairwise_seconds;
  const ConsensusResult best = consensus_assignment(table.at({s, t}).assignment, compositions, {.margin = 0.0});
  o.candidate_through = best.through < 0 ? -1 : through[best.through];
  MatchResult r = match_as_decided(matcher, meshes.at(s).features, meshes.at(t).features, c);
  if (best.through >= 0) {
    const MatchResult candidate =
        c.through == best.through ? r : match_as_decided(matcher, meshes.at(s).features, meshes.at(t).features, best);
    o.candidate_errors = eval::pair_errors(candidate.dense, meshes.at(s).labels, meshes.at(t).label_distances,
                                           symmetric_label);
  }
  return r;
}

// One pair by one method: the dense map, and its KLF11 errors at the labels.
PairOutcome match_pair(int s, int t, int method, const std::vector<MethodSpec>& methods, const MeshSet& meshes,
                       const ConsensusTables& consensus, const std::vector<int>& symmetric_label,
                       const CorrespondenceArgs& args) {
  const MethodSpec& spec = methods[method];
  MatchOptions options = match_options(spec, args);
  options.dense = true;
  options.zoomout = spec.refine;  // the basis is in the features when any method refines
  PairOutcome o;
  const ShapeFeatures &fs = meshes.at(s).features, &ft = meshes.at(t).features;
  auto errors_of = [&](const MatchResult& r) {
    return eval::pair_errors(r.dense, meshes.at(s).labels, meshes.at(t).label_distances, symmetric_label);
  };
  const auto t0 = Clock::now();
  MatchResult r = spec.uses_consensus()
                      ? consensus_match(Matcher(options), s, t, meshes, consensus, method, spec.auto_consensus,
                                        symmetric_label, o)
                      : Matcher(options).match(fs, ft);
  if (spec.repair) {
    o.repair = true;
    o.direct_errors = errors_of(r);
    o.direct_dense_consistency = match_orientation_consistency(fs, ft, r, options.chirality);
    FlipRepair repaired = repair_flips(fs, ft, options, std::move(r), {}, {}, /*always_try=*/true);
    o.flagged = repaired.flagged;
    o.kept = repaired.kept;
    for (const RepairCandidate& c : repaired.candidates)
      o.alternatives.push_back({c.origin, c.rank, c.consistency(),
                                sparse_only(fs, ft, c.match, options.chirality).consistency, errors_of(c.match)});
    r = std::move(repaired.match);
  }
  o.source = s;
  o.target = t;
  o.match_seconds += seconds_since(t0);
  o.errors = errors_of(r);
  o.dense_consistency = match_orientation_consistency(fs, ft, r, options.chirality);
  o.sparse_consistency = sparse_only(fs, ft, r, options.chirality);
  return o;
}

// Every pair and method; matches are independent (read-only features): in parallel. Pair-major.
struct Task {
  int pair;
  int method;
  PairOutcome outcome;
};

std::vector<Task> match_all(const std::vector<std::pair<int, int>>& pairs, const std::vector<MethodSpec>& methods,
                            const MeshSet& meshes, const ConsensusTables& consensus,
                            const std::map<int, std::vector<int>>& symmetric, const CorrespondenceArgs& args) {
  std::vector<Task> tasks;
  for (int p = 0; p < static_cast<int>(pairs.size()); ++p)
    for (int m = 0; m < static_cast<int>(methods.size()); ++m) tasks.push_back({p, m, {}});
  tbb::parallel_for(0, static_cast<int>(tasks.size()), [&](int i) {
    const auto [s, t] = pairs[tasks[i].pair];
    tasks[i].outcome = match_pair(s, t, tasks[i].method, methods, meshes, consensus,
                                  symmetric.at(shrec_class_of_mesh(s)), args);
  });
  return tasks;
}

json summary_json(const eval::Klf11Summary& s) {
  return {{"pairs", s.pairs},
          {"points", s.points},
          {"within_0.10", s.within_010},
          {"within_0.25", s.within_025},
          {"mean_error", s.mean_error},
          {"flipped_pairs", s.flipped_pairs},
          {"median_seconds_per_pair", s.median_seconds_per_pair},
          {"curve", {{"x", s.curve.x}, {"fraction", s.curve.fraction}}}};
}

json outcome_json(const PairOutcome& o, bool consensus) {
  json j = {{"source", o.source}, {"target", o.target}, {"mean_error", o.errors.mean_error},
            {"mean_symmetric_error", o.errors.mean_symmetric_error}, {"flipped", o.errors.flipped},
            {"match_seconds", o.match_seconds}, {"errors", o.errors.errors}};
  if (consensus) {
    j["consensus_through"] = o.consensus_through;
    j["consensus_support"] = o.consensus_support;
    j["direct_support"] = o.direct_support;
    j["consensus_candidate"] = o.candidate_through < 0
                                   ? json()
                                   : json{{"through", o.candidate_through},
                                          {"mean_error", o.candidate_errors.mean_error},
                                          {"mean_symmetric_error", o.candidate_errors.mean_symmetric_error},
                                          {"flipped", o.candidate_errors.flipped},
                                          {"errors", o.candidate_errors.errors}};
  }
  if (!o.consensus_collection.empty()) {  // +auto: its collection, and how much of it is the source's class
    j["consensus_collection"] = o.consensus_collection;
    j["collection_same_class"] = std::count_if(o.consensus_collection.begin(), o.consensus_collection.end(), [&](int x) {
      return shrec_class_of_mesh(x) == shrec_class_of_mesh(o.source);
    });
  }
  auto number = [](double x) { return std::isfinite(x) ? json(x) : json(); };
  j["orientation_consistency"] = number(o.dense_consistency.consistency);
  j["sparse_orientation_consistency"] = number(o.sparse_consistency.consistency);
  j["angle_agreement"] = number(o.dense_consistency.agreement);
  if (o.repair) {
    json alternatives = json::array();
    for (const auto& a : o.alternatives)
      alternatives.push_back({{"origin", a.origin}, {"rank", a.rank}, {"orientation_consistency", number(a.consistency)},
                              {"sparse_orientation_consistency", number(a.sparse_consistency)},
                              {"mean_error", a.errors.mean_error}, {"mean_symmetric_error", a.errors.mean_symmetric_error},
                              {"flipped", a.errors.flipped}});
    j["repair"] = {{"flagged", o.flagged}, {"kept", o.kept},
                   {"direct", {{"orientation_consistency", number(o.direct_dense_consistency.consistency)},
                               {"mean_error", o.direct_errors.mean_error},
                               {"mean_symmetric_error", o.direct_errors.mean_symmetric_error},
                               {"flipped", o.direct_errors.flipped}}},
                   {"alternatives", alternatives}};
  }
  return j;
}

// One method on one class: the KLF11 summary over its pairs, the median match time, each pair.
json method_summary(const std::vector<Task>& tasks, int method, int class_id, bool consensus, const MeshSet& meshes) {
  std::vector<double> errors, seconds, match_seconds;
  int flipped = 0, count = 0;
  json per_pair = json::array();
  for (const auto& task : tasks) {
    const auto& o = task.outcome;
    if (task.method != method || shrec_class_of_mesh(o.source) != class_id) continue;
    errors.insert(errors.end(), o.errors.errors.begin(), o.errors.errors.end());
    // Time per pair as if both shapes were new: both feature computations plus the match.
    seconds.push_back(meshes.at(o.source).features_seconds + meshes.at(o.target).features_seconds + o.match_seconds);
    match_seconds.push_back(o.match_seconds);
    flipped += o.errors.flipped;
    ++count;
    per_pair.push_back(outcome_json(o, consensus));
  }
  json summary = summary_json(eval::klf11_summary(errors, count, flipped, seconds));
  summary["median_match_seconds"] = eval::median_of(match_seconds);
  int all_same_class = 0, same_class = 0, collected = 0;  // +auto: what retrieval gave the consensus
  for (const auto& p : per_pair)
    if (p.contains("consensus_collection")) {
      const int n = static_cast<int>(p["consensus_collection"].size()), same = p["collection_same_class"].get<int>();
      all_same_class += same == n, same_class += same, collected += n;
    }
  if (collected > 0) {
    summary["auto_all_same_class_pairs"] = all_same_class;
    summary["auto_same_class_fraction"] = static_cast<double>(same_class) / collected;
  }
  summary["pairs_detail"] = per_pair;
  return summary;
}

// BIM on the same pairs, from its own files (Stats section); its flips are its own StatsWithFlip
// verdict (the results hold errors, not its map).
json bim_summary(const ShrecData& data, const std::vector<std::pair<int, int>>& pairs, int class_id) {
  std::vector<double> errors, seconds;
  int count = 0, flipped = 0;
  for (const auto& [s, t] : pairs) {
    if (shrec_class_of_mesh(s) != class_id) continue;
    const auto [e, time] = data.bim_result(s, t);
    errors.insert(errors.end(), e.begin(), e.end());
    seconds.push_back(time);
    ++count;
    flipped += data.bim_flipped(s, t);
  }
  return summary_json(eval::klf11_summary(errors, count, flipped, seconds));
}

std::string table_row(const std::string& cls, const std::string& method, const json& j) {
  char line[320];
  std::snprintf(line, sizeof line, "| %s | %s | %d | %d | %.3f | %.3f | %.3f | %d | %.2f |\n", cls.c_str(),
                method.c_str(), j["pairs"].get<int>(), j["points"].get<int>(), j["within_0.10"].get<double>(),
                j["within_0.25"].get<double>(), j["mean_error"].get<double>(), j["flipped_pairs"].get<int>(),
                j["median_seconds_per_pair"].get<double>());
  return line;
}

// The Steiner graph against CGAL on the validated meshes: JSON and its table.
json validation_json(const MeshSet& meshes) {
  json validation = json::array();
  for (const auto& job : meshes.jobs)
    if (job.exact_mean >= 0)
      validation.push_back({{"mesh", job.mesh}, {"label", 0}, {"mean_relative_error", job.exact_mean},
                            {"max_relative_error", job.exact_max}});
  return validation;
}

std::string validation_table(const json& validation, int steiner_points) {
  std::string table = "\nEvaluation geodesics (Steiner graph, m = " + std::to_string(steiner_points) +
                      ") against CGAL's exact ones, from label 0, vertices farther than 0.05:\n\n"
                      "| mesh | mean rel. error | max rel. error |\n| --- | --- | --- |\n";
  char line[320];
  for (const auto& v : validation) {
    std::snprintf(line, sizeof line, "| %d | %.4f | %.4f |\n", v["mesh"].get<int>(), v["mean_relative_error"].get<double>(),
                  v["max_relative_error"].get<double>());
    table += line;
  }
  return table;
}

json matcher_json(const CorrespondenceArgs& args) {
  const SrdOptions& srd = args.features.srd;
  json out = {{"metric", args.metric},
          {"tuples", args.tuples},
          {"orient_embedding", args.orient_embedding},
          {"orient_zoomout", args.orient_zoomout},
          {"bins", srd.bins},
          {"binning", srd.soft_bins ? "soft" : "hard"},
          {"gradient_weight", srd.gradient_weight}};
  if (args.limb_frame_side > 0) {  // absent when off, as before it existed
    out["limb_frame_side"] = args.limb_frame_side;
    out["limb_frame_extremes"] = args.limb_frame_extremes;
  }
  return out;
}

// The BIM pairs (bim/Corr_SHREC.query) whose source is of one of the classes.
std::vector<std::pair<int, int>> class_pairs(const ShrecData& data, const std::vector<int>& class_ids) {
  std::vector<std::pair<int, int>> pairs;
  for (const auto& p : data.bim_pairs())
    if (std::find(class_ids.begin(), class_ids.end(), shrec_class_of_mesh(p.first)) != class_ids.end())
      pairs.push_back(p);
  return pairs;
}

// Per class, each method's summary and BIM's (JSON "classes"), with the table's rows.
std::pair<json, std::string> summarise_classes(const std::vector<Task>& tasks, const std::vector<int>& class_ids,
                                               const std::vector<MethodSpec>& methods, const MeshSet& meshes,
                                               const ShrecData& data, const std::vector<std::pair<int, int>>& pairs,
                                               const CorrespondenceArgs& args) {
  json classes = json::object();
  std::string table =
      "| class | method | pairs | points | ≤ 0.10 | ≤ 0.25 | mean error | flipped pairs | median s per pair |\n"
      "| --- | --- | --- | --- | --- | --- | --- | --- | --- |\n";
  for (size_t c = 0; c < class_ids.size(); ++c) {
    json cls = json::object();
    for (int m = 0; m < static_cast<int>(methods.size()); ++m) {
      cls[args.methods[m]] = method_summary(tasks, m, class_ids[c], methods[m].uses_consensus(), meshes);
      table += table_row(args.classes[c], args.methods[m], cls[args.methods[m]]);
    }
    cls["bim"] = bim_summary(data, pairs, class_ids[c]);
    table += table_row(args.classes[c], "BIM (its files)", cls["bim"]);
    classes[args.classes[c]] = cls;
  }
  return {classes, table};
}

EvalOutput run_correspondence(const CorrespondenceArgs& args) {
  const auto start = Clock::now();
  const ShrecData data(args.data);
  std::vector<int> class_ids;
  for (const auto& name : args.classes) class_ids.push_back(eval::shrec_class(name).id);
  const std::vector<std::pair<int, int>> pairs = class_pairs(data, class_ids);
  std::vector<MethodSpec> methods;
  FeatureOptions feature_options = args.features;  // with ZoomOut's basis when a method refines
  for (const std::string& name : args.methods) {
    methods.push_back(parse_method_spec(name));
    if (methods.back().refine) feature_options.dense_basis = args.zoomout;
  }

  MeshSet meshes = mesh_set(pairs, args.validate_exact);
  load_meshes(meshes, data, feature_options, args.steiner_points);
  std::map<int, std::vector<int>> symmetric;  // class → label → its symmetric label
  for (int k : class_ids) symmetric[k] = data.symmetric_label(k);
  const ConsensusTables consensus = consensus_tables(methods, meshes, pairs, data, args);
  const std::vector<Task> tasks = match_all(pairs, methods, meshes, consensus, symmetric, args);

  auto [classes, table] = summarise_classes(tasks, class_ids, methods, meshes, data, pairs, args);
  json out = {{"data", args.data}, {"steiner_points_per_edge", args.steiner_points}, {"matcher", matcher_json(args)},
              {"classes", classes}};
  if (!consensus.auto_collections.through.empty()) out["auto_k"] = args.auto_k;
  out["steiner_vs_exact"] = validation_json(meshes);
  out["seconds"] = seconds_since(start);
  table += validation_table(out["steiner_vs_exact"], args.steiner_points);
  return {out, table};
}

}  // namespace

void add_eval_correspondence_command(CLI::App* eval) {
  auto args = std::make_shared<CorrespondenceArgs>();
  auto* corr = add_eval_subcommand(eval, "correspondence", "the KLF11 protocol on the BIM pairs, against BIM's own results",
                                   args, run_correspondence, "correspondence", 1);
  std::vector<std::string> names;
  for (const auto& c : eval::shrec_classes()) names.push_back(c.name);
  corr->add_option("--classes", args->classes, "BIM classes")->delimiter(',')
      ->check(CLI::IsMember(names))->capture_default_str();
  corr->add_option("--methods", args->methods,
                   "paper, exhaustive, partial, each optionally :same, :mirror or :any (the matcher's chirality; "
                   "default same), then optionally +consensus (each pair's extreme assignment checked against its "
                   "compositions through the class's other meshes) or +auto (the same through the source's top --auto-k "
                   "retrieval hits among every mesh of the data, the target left out: no class label), +zoomout (ZoomOut refinement of the dense map) and +repair "
                   "(the flip repair on a flagged match, core/flip_repair.hpp; its candidates recorded per pair)")
      ->delimiter(',')->capture_default_str();
  add_feature_options(corr, args->features);
  corr->add_option("--max-extreme-points", args->features.sampling.max_extreme_points,
                   "at most this many extreme points per shape (highest HKS first)")->capture_default_str();
  corr->add_option("--zoomout", args->zoomout,
                   "ZoomOut's last basis size for the methods with +zoomout")->check(CLI::Range(8, 200))->capture_default_str();
  corr->add_option("--tuples", args->tuples, "tuples of the matcher's SRD cost: cyclic (the paper's) or all")
      ->check(CLI::IsMember({"cyclic", "all"}))->capture_default_str();
  corr->add_option("--metric", args->metric, "the matcher's SRD distance: l1, l2, chi2")
      ->check(CLI::IsMember({"l1", "l2", "chi2"}))->capture_default_str();
  corr->add_flag("--orient-embedding,!--no-orient-embedding", args->orient_embedding, kOrientEmbeddingHelp)
      ->capture_default_str();
  corr->add_flag("--orient-zoomout,!--no-orient-zoomout", args->orient_zoomout, kOrientZoomOutHelp)->capture_default_str();
  corr->add_option("--limb-frame-side", args->limb_frame_side, kLimbFrameSideHelp)->capture_default_str();
  corr->add_option("--limb-frame-extremes", args->limb_frame_extremes, kLimbFrameExtremesHelp)->capture_default_str();
  corr->add_option("--auto-k", args->auto_k, "+auto: the consensus collection's size (srd-server's consensus_auto default)")
      ->check(CLI::Range(1, 219))->capture_default_str();
  corr->add_option("--cache", args->cache,
                   "+auto: a directory for every mesh's features without dense data (srd eval retrieval --cache's; "
                   "reused when computed with the same parameters, else written)");
  corr->add_option("--steiner-points", args->steiner_points, "evaluation geodesics: Steiner points per edge")
      ->capture_default_str();
  corr->add_option("--validate-exact", args->validate_exact,
                   "target meshes whose label-0 distances are also computed exactly (CGAL) and compared")
      ->capture_default_str();
}

}  // namespace srd::cli
