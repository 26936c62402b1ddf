// srd eval permutation / srd eval correspondence: the paper's §6 on SHREC'07 (DESIGN §5).

#include <algorithm>
#include <atomic>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <map>
#include <memory>
#include <mutex>
#include <string>
#include <tuple>
#include <vector>

#include <nlohmann/json.hpp>
#include <tbb/parallel_for.h>

#include "client/commands.hpp"
#include "client/exact_geodesic.hpp"
#include "client/shrec.hpp"
#include "core/consensus.hpp"
#include "core/error.hpp"
#include "core/evaluation.hpp"
#include "core/features.hpp"
#include "core/matcher.hpp"
#include "core/mesh_check.hpp"
#include "core/mesh_io.hpp"

namespace srd::cli {
namespace {

using json = nlohmann::ordered_json;
using Clock = std::chrono::steady_clock;

double seconds_since(Clock::time_point start) {
  return std::chrono::duration<double>(Clock::now() - start).count();
}

// DESIGN §5: the classes and labels of the permutation test.
struct PermutationClass {
  std::string name;
  std::vector<int> labels;
  std::vector<int> meshes;
};

std::vector<PermutationClass> permutation_classes() {
  std::vector<int> humans;
  for (int m = 1; m <= 20; ++m)
    if (m != 16 && m != 18) humans.push_back(m);  // BIM's 18
  std::vector<int> hands, armadillos;
  for (int m = 181; m <= 200; ++m) hands.push_back(m);
  for (int m = 281; m <= 300; ++m) armadillos.push_back(m);
  return {{"human", {0, 1, 11, 12, 33}, humans},
          {"hand", {3, 5, 7, 9, 11}, hands},
          {"armadillo", {16, 22, 24, 26, 27}, armadillos}};
}
// Hand labels of the chirality test (corrs/c10.info).
constexpr int kHandLittleJunction = 2, kHandMiddleJunction = 6, kHandForeJunction = 8, kHandPalm = 12;

struct RankHistogram {
  int pairs = 0, first = 0, le2 = 0, le5 = 0, le10 = 0;
  void add(int rank) {
    ++pairs;
    first += rank == 1;
    le2 += rank <= 2;
    le5 += rank <= 5;
    le10 += rank <= 10;
  }
  json to_json() const {
    auto frac = [&](int c) { return pairs ? static_cast<double>(c) / pairs : 0.0; };
    return {{"pairs", pairs}, {"rank1", frac(first)}, {"rank_le2", frac(le2)}, {"rank_le5", frac(le5)},
            {"rank_le10", frac(le10)}};
  }
};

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

void run_permutation(const PermutationArgs& args) {
  const auto start = Clock::now();
  const ShrecData data(args.data);
  if (std::find(args.bins.begin(), args.bins.end(), args.primary_bins) == args.bins.end())
    throw invalid_argument("--primary-bins must be one of --bins");
  std::vector<PermutationClass> classes;
  for (const auto& c : permutation_classes())
    if (std::find(args.classes.begin(), args.classes.end(), c.name) != args.classes.end()) classes.push_back(c);

  // Per-mesh work once, in parallel (DESIGN §6): one task per mesh.
  struct MeshJob {
    int mesh, cls;
    PointSetData points;
    double handedness = 0;
    double seconds = 0;
  };
  std::vector<MeshJob> jobs;
  for (int c = 0; c < static_cast<int>(classes.size()); ++c)
    for (int m : classes[c].meshes) jobs.push_back({m, c, {}, 0, 0});
  PointSetOptions options;
  options.bins = args.bins;
  options.soft_bins = args.binning == "soft";
  options.gradient_weight = args.gradient_weight;
  std::mutex progress;
  std::atomic<int> done{0};
  tbb::parallel_for(0, static_cast<int>(jobs.size()), [&](int j) {
    const auto t0 = Clock::now();
    MeshJob& job = jobs[j];
    const PreparedMesh prepared = prepare_mesh(read_mesh(data.mesh_path(job.mesh)));
    const std::vector<int> labels = data.labels(job.mesh);
    auto vertex = [&](int label) {
      if (label >= static_cast<int>(labels.size()))
        throw invalid_argument("mesh " + std::to_string(job.mesh) + " has no label " + std::to_string(label));
      return prepared.to_mesh_vertex(labels[label]);
    };
    std::vector<int> points;
    for (int l : classes[job.cls].labels) points.push_back(vertex(l));
    job.points = point_set_data(prepared.mesh, points, options);
    if (classes[job.cls].name == "hand")
      job.handedness = hand_handedness(prepared.mesh, vertex(kHandPalm), vertex(kHandLittleJunction),
                                       vertex(kHandForeJunction), vertex(kHandMiddleJunction));
    job.seconds = seconds_since(t0);
    std::lock_guard lock(progress);
    std::fprintf(stderr, "[%3d/%zu] mesh %d: %d vertices, %.2f s\n", ++done, jobs.size(), job.mesh,
                 prepared.mesh.num_vertices(), job.seconds);
  });

  // Methods: SRD for every (k, metric) of the study, ICD, GDD; for hands also SRD against the
  // mirrored descriptor (chirality mirror).
  struct Method {
    std::string key;
    RankOptions options;
  };
  std::vector<Method> methods;
  for (int k : args.bins)
    for (const auto& m : args.metrics)
      methods.push_back({method_key(k, m), {PermutationMethod::kSrd, k, parse_srd_metric(m), Chirality::kSame}});
  methods.push_back({"icd", {PermutationMethod::kIcd, args.primary_bins, SrdMetric::kL1, Chirality::kSame}});
  methods.push_back({"gdd", {PermutationMethod::kGdd, args.primary_bins, SrdMetric::kL1, Chirality::kSame}});
  methods.push_back({"srd_mirror", {PermutationMethod::kSrd, args.primary_bins,
                                    parse_srd_metric(args.primary_metric), Chirality::kMirror}});
  for (Method& m : methods) m.options.tuples = parse_tuple_set(args.tuples);
  const std::string primary = method_key(args.primary_bins, args.primary_metric);

  json out = {{"data", args.data},       {"primary_srd", primary}, {"binning", args.binning},
              {"gradient_weight", args.gradient_weight}, {"tuples", args.tuples}, {"classes", json::object()}};
  for (int c = 0; c < static_cast<int>(classes.size()); ++c) {
    std::vector<const MeshJob*> members;
    for (const auto& job : jobs)
      if (job.cls == c) members.push_back(&job);
    struct PairResult {
      int a, b;
      std::string group;
      std::map<std::string, int> ranks;
    };
    std::vector<PairResult> pairs;
    for (size_t i = 0; i < members.size(); ++i)
      for (size_t j = i + 1; j < members.size(); ++j) {
        std::string group = "all";
        if (classes[c].name == "hand")
          group = (members[i]->handedness > 0) == (members[j]->handedness > 0) ? "same_chirality" : "mixed_chirality";
        pairs.push_back({members[i]->mesh, members[j]->mesh, group, {}});
      }
    tbb::parallel_for(0, static_cast<int>(pairs.size()), [&](int p) {
      const MeshJob* a = nullptr;
      const MeshJob* b = nullptr;
      for (const auto* m : members) {
        if (m->mesh == pairs[p].a) a = m;
        if (m->mesh == pairs[p].b) b = m;
      }
      for (const auto& method : methods) {
        if (method.key == "srd_mirror" && classes[c].name != "hand") continue;
        pairs[p].ranks[method.key] = rank_permutations(a->points, b->points, method.options).identity_rank;
      }
    });
    std::map<std::string, std::map<std::string, RankHistogram>> histograms;  // group → method
    json pair_json = json::array();
    for (const auto& p : pairs) {
      json ranks = json::object();
      for (const auto& [key, rank] : p.ranks) {
        histograms[p.group][key].add(rank);
        if (p.group != "all") histograms["all"][key].add(rank);
        ranks[key] = rank;
      }
      pair_json.push_back({{"a", p.a}, {"b", p.b}, {"group", p.group}, {"identity_rank", ranks}});
    }
    json groups = json::object();
    for (const auto& [group, by_method] : histograms) {
      json g = json::object();
      for (const auto& [key, h] : by_method) g[key] = h.to_json();
      groups[group] = g;
    }
    json cls = {{"labels", classes[c].labels}, {"meshes", classes[c].meshes}, {"groups", groups}, {"pairs", pair_json}};
    if (classes[c].name == "hand") {
      json hand = json::object();
      for (const auto* m : members) hand[std::to_string(m->mesh)] = m->handedness;
      cls["handedness"] = hand;
    }
    out["classes"][classes[c].name] = cls;
  }
  out["seconds"] = seconds_since(start);

  // The readable table: the primary SRD, ICD and GDD per class and group, then the study.
  std::string table = "| class | group | pairs | method | rank 1 | ≤ 2 | ≤ 5 | ≤ 10 |\n| --- | --- | --- | --- | --- | --- | --- | --- |\n";
  char line[256];
  for (const auto& [name, cls] : out["classes"].items())
    for (const auto& [group, g] : cls["groups"].items())
      for (const std::string& key : {primary, std::string("icd"), std::string("gdd"), std::string("srd_mirror")}) {
        if (!g.contains(key)) continue;
        const auto& h = g[key];
        std::snprintf(line, sizeof line, "| %s | %s | %d | %s | %.3f | %.3f | %.3f | %.3f |\n", name.c_str(),
                      group.c_str(), h["pairs"].get<int>(), key.c_str(), h["rank1"].get<double>(),
                      h["rank_le2"].get<double>(), h["rank_le5"].get<double>(), h["rank_le10"].get<double>());
        table += line;
      }
  table += "\nParameter study, SRD identity ranked first (fraction of pairs):\n\n| k | metric |";
  std::vector<std::pair<std::string, std::string>> columns;
  for (const auto& [name, cls] : out["classes"].items())
    for (const auto& [group, g] : cls["groups"].items())
      if (!(name == "hand" && group == "all")) columns.emplace_back(name, group);
  for (const auto& [name, group] : columns) table += " " + name + (group == "all" ? "" : " " + group) + " |";
  table += "\n| --- | --- |";
  for (size_t i = 0; i < columns.size(); ++i) table += " --- |";
  table += "\n";
  for (int k : args.bins)
    for (const auto& m : args.metrics) {
      table += "| " + std::to_string(k) + " | " + m + " |";
      for (const auto& [name, group] : columns) {
        std::snprintf(line, sizeof line, " %.3f |",
                      out["classes"][name]["groups"][group][method_key(k, m)]["rank1"].get<double>());
        table += line;
      }
      table += "\n";
    }
  std::fprintf(stderr, "permutation test: %.1f s\n", out["seconds"].get<double>());
  write_text(args.table, table, stderr);
  write_text(args.out, out.dump(2) + "\n", stdout);
}

// ---- The KLF11 correspondence protocol (DESIGN §5) ----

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
  int zoomout = 40;  // ZoomOut's last basis size for the methods with "+zoomout"
};

constexpr double kCurveMax = 0.25, kCurveStep = 0.005;

struct PairOutcome {
  int source = 0, target = 0;
  std::vector<double> errors;  // per label
  double mean_error = 0, mean_symmetric_error = 0;
  bool flipped = false;
  double match_seconds = 0;
  // +consensus: the mesh whose composition replaced the direct assignment (−1: none), the supports.
  int consensus_through = -1, consensus_support = 0, direct_support = 0;
};

double median_of(std::vector<double> v) {
  if (v.empty()) return 0;
  std::sort(v.begin(), v.end());
  const size_t h = v.size() / 2;
  return v.size() % 2 ? v[h] : 0.5 * (v[h - 1] + v[h]);
}

json curve_json(const std::vector<double>& errors) {
  json xs = json::array(), fs = json::array();
  const int steps = static_cast<int>(std::lround(kCurveMax / kCurveStep));
  for (int i = 0; i <= steps; ++i) {
    const double x = i * kCurveStep;
    const auto within = std::count_if(errors.begin(), errors.end(), [&](double e) { return e <= x + 1e-12; });
    xs.push_back(x);
    fs.push_back(errors.empty() ? 0.0 : static_cast<double>(within) / errors.size());
  }
  return {{"x", xs}, {"fraction", fs}};
}

json summary_json(const std::vector<double>& errors, int pairs, int flipped, std::vector<double> seconds) {
  auto frac = [&](double x) {
    return errors.empty() ? 0.0
                          : static_cast<double>(std::count_if(errors.begin(), errors.end(), [&](double e) { return e <= x; })) /
                                errors.size();
  };
  double mean = 0;
  for (double e : errors) mean += e;
  mean /= std::max<size_t>(1, errors.size());
  const double median = median_of(seconds);
  return {{"pairs", pairs}, {"points", errors.size()}, {"within_0.10", frac(0.10)}, {"within_0.25", frac(0.25)},
          {"mean_error", mean}, {"flipped_pairs", flipped}, {"median_seconds_per_pair", median},
          {"curve", curve_json(errors)}};
}

void run_correspondence(const CorrespondenceArgs& args) {
  const auto start = Clock::now();
  const ShrecData data(args.data);
  std::vector<int> class_ids;
  for (const auto& name : args.classes) class_ids.push_back(shrec_class(name).id);
  std::vector<std::pair<int, int>> pairs;
  for (const auto& p : data.bim_pairs())
    if (std::find(class_ids.begin(), class_ids.end(), shrec_class_of_mesh(p.first)) != class_ids.end())
      pairs.push_back(p);
  // "method[:chirality][+consensus][+zoomout]": paper, exhaustive, partial, paper:any, partial+consensus,
  // paper+zoomout, ... (chirality same by default; +consensus checks each pair's extreme assignment
  // against its compositions through the other meshes of the class, core/consensus.hpp; +zoomout
  // refines the dense map, core/zoomout.hpp).
  struct MethodSpec {
    MatchMethod method;
    Chirality chirality;
    bool consensus = false, refine = false;
  };
  std::vector<MethodSpec> methods;
  bool any_refine = false;
  for (const std::string& name : args.methods) {
    size_t plus = name.find('+');
    const std::string base = name.substr(0, plus);
    const auto colon = base.find(':');
    MethodSpec spec{parse_match_method(base.substr(0, colon)),
                    parse_chirality(colon == std::string::npos ? "same" : base.substr(colon + 1))};
    while (plus != std::string::npos) {
      const size_t next = name.find('+', plus + 1);
      const std::string modifier = name.substr(plus + 1, next == std::string::npos ? std::string::npos : next - plus - 1);
      bool& flag = modifier == "consensus" ? spec.consensus : spec.refine;
      if ((modifier != "consensus" && modifier != "zoomout") || flag)
        throw invalid_argument("--methods: '" + name + "': '+" + modifier +
                               "' is not +consensus or +zoomout, or comes twice");
      flag = true;
      plus = next;
    }
    any_refine |= spec.refine;
    methods.push_back(spec);
  }
  FeatureOptions feature_options = args.features;  // with ZoomOut's basis when a method refines
  if (any_refine) feature_options.dense_basis = args.zoomout;

  // Per mesh once, in parallel: the prepared mesh, its features (dense data on), and for
  // targets the evaluation distances from every labelled vertex.
  struct MeshJob {
    int mesh = 0;
    bool is_target = false;
    PreparedMesh prepared;
    ShapeFeatures features;
    std::vector<int> labels;     // prepared vertex per label
    Eigen::MatrixXd label_distances;  // V × labels, Steiner-graph geodesics (area 1)
    double features_seconds = 0, geodesic_seconds = 0;
    double exact_mean = -1, exact_max = -1;  // Steiner vs CGAL on label 0 (validated meshes)
  };
  std::map<int, int> index;  // mesh → job
  std::vector<MeshJob> jobs;
  for (const auto& [s, t] : pairs)
    for (int m : {s, t})
      if (!index.count(m)) {
        index[m] = static_cast<int>(jobs.size());
        jobs.push_back({});
        jobs.back().mesh = m;
      }
  for (const auto& p : pairs) jobs[index[p.second]].is_target = true;
  int validated = 0;
  std::vector<char> validate(jobs.size(), 0);
  for (size_t j = 0; j < jobs.size() && validated < args.validate_exact; ++j)
    if (jobs[j].is_target) validate[j] = 1, ++validated;
  std::mutex progress;
  std::atomic<int> done{0};
  tbb::parallel_for(0, static_cast<int>(jobs.size()), [&](int j) {
    MeshJob& job = jobs[j];
    auto t0 = Clock::now();
    job.prepared = prepare_mesh(read_mesh(data.mesh_path(job.mesh)));
    for (int id : data.labels(job.mesh)) job.labels.push_back(job.prepared.to_mesh_vertex(id));
    job.features = compute_features(job.prepared, feature_options);
    job.features_seconds = seconds_since(t0);
    if (job.is_target) {
      t0 = Clock::now();
      job.label_distances = SteinerGeodesicDistance(job.prepared.mesh, args.steiner_points).distances(job.labels);
      job.geodesic_seconds = seconds_since(t0);
      if (validate[j]) {
        const Eigen::MatrixXd exact = exact_geodesic_distances(job.prepared.mesh, {job.labels[0]});
        double sum = 0, mx = 0;
        int n = 0;
        for (Eigen::Index v = 0; v < exact.rows(); ++v)
          if (exact(v, 0) > 0.05) {
            const double r = job.label_distances(v, 0) / exact(v, 0) - 1;
            sum += std::abs(r);
            mx = std::max(mx, std::abs(r));
            ++n;
          }
        job.exact_mean = sum / std::max(1, n);
        job.exact_max = mx;
      }
    }
    std::lock_guard lock(progress);
    std::fprintf(stderr, "[%3d/%zu] mesh %d: features %.2f s, %d extreme points, geodesics %.2f s\n", ++done,
                 jobs.size(), job.mesh, job.features_seconds, job.features.num_extreme(), job.geodesic_seconds);
  });

  // Every pair and method; matches are independent (read-only features): in parallel.
  struct Task {
    int pair;
    int method;
    PairOutcome outcome;
  };
  std::vector<Task> tasks;
  for (int p = 0; p < static_cast<int>(pairs.size()); ++p)
    for (int m = 0; m < static_cast<int>(methods.size()); ++m) tasks.push_back({p, m, {}});
  std::vector<std::vector<int>> symmetric(21);
  for (int k : class_ids) symmetric[k] = data.symmetric_label(k);
  auto match_options = [&](const MethodSpec& spec) {
    MatchOptions options;
    options.method = spec.method;
    options.chirality = spec.chirality;
    options.tuples = parse_tuple_set(args.tuples);
    options.metric = parse_srd_metric(args.metric);
    options.orient_embedding = args.orient_embedding;
    options.orient_zoomout = args.orient_zoomout;
    return options;
  };
  // For +consensus: the extreme assignment of every ordered pair of meshes of a class (the meshes
  // the pairs load), per method, with the seconds each took.
  struct Pairwise {
    std::vector<int> assignment;
    double seconds = 0;
  };
  std::vector<std::map<std::pair<int, int>, Pairwise>> pairwise(methods.size());
  std::vector<int> table_of(methods.size());  // methods whose pairwise matches are the same share a table
  for (int m = 0; m < static_cast<int>(methods.size()); ++m) {
    table_of[m] = m;
    for (int e = 0; e < m; ++e)
      if (methods[e].consensus && methods[e].method == methods[m].method && methods[e].chirality == methods[m].chirality) {
        table_of[m] = e;
        break;
      }
  }
  std::map<int, std::vector<int>> class_meshes;  // class → its loaded meshes
  for (const MeshJob& job : jobs) class_meshes[shrec_class_of_mesh(job.mesh)].push_back(job.mesh);
  {
    std::vector<std::tuple<int, int, int>> work;  // method, source, target
    for (int m = 0; m < static_cast<int>(methods.size()); ++m)
      if (methods[m].consensus && table_of[m] == m)
        for (const auto& [k, meshes] : class_meshes)
          for (int x : meshes)
            for (int y : meshes)
              if (x != y) work.emplace_back(m, x, y), pairwise[m][{x, y}] = {};
    tbb::parallel_for(0, static_cast<int>(work.size()), [&](int i) {
      const auto [m, x, y] = work[i];
      const auto t0 = Clock::now();
      Pairwise& p = pairwise[m].at({x, y});  // the map's nodes exist: no insertion here
      p.assignment = Matcher(match_options(methods[m])).match(jobs[index.at(x)].features, jobs[index.at(y)].features)
                         .extreme_assignment;
      p.seconds = seconds_since(t0);
    });
    if (!work.empty()) std::fprintf(stderr, "consensus: %zu pairwise extreme assignments\n", work.size());
  }
  tbb::parallel_for(0, static_cast<int>(tasks.size()), [&](int i) {
    Task& task = tasks[i];
    const auto [s, t] = pairs[task.pair];
    const MeshJob& a = jobs[index.at(s)];
    const MeshJob& b = jobs[index.at(t)];
    const MethodSpec& spec = methods[task.method];
    MatchOptions options = match_options(spec);
    options.dense = true;
    options.zoomout = spec.refine;  // the basis is in the features when any method refines
    PairOutcome& o = task.outcome;
    const auto t0 = Clock::now();
    MatchResult r;
    if (spec.consensus) {
      // Its own pairwise matches count in its time: s → x and x → t for every x, and s → t.
      const auto& table = pairwise[table_of[task.method]];
      double pairwise_seconds = table.at({s, t}).seconds;
      std::vector<std::vector<int>> compositions;
      std::vector<int> through;
      for (int x : class_meshes.at(shrec_class_of_mesh(s))) {
        if (x == s || x == t) continue;
        compositions.push_back(compose_assignments(table.at({s, x}).assignment, table.at({x, t}).assignment));
        through.push_back(x);
        pairwise_seconds += table.at({s, x}).seconds + table.at({x, t}).seconds;
      }
      const ConsensusResult c = consensus_assignment(table.at({s, t}).assignment, compositions);
      o.consensus_through = c.through < 0 ? -1 : through[c.through];
      o.consensus_support = c.support;
      o.direct_support = c.direct_support;
      r = match_as_decided(Matcher(options), a.features, b.features, c);
      o.match_seconds = pairwise_seconds;
    } else {
      r = Matcher(options).match(a.features, b.features);
    }
    o.source = s;
    o.target = t;
    o.match_seconds += seconds_since(t0);
    const auto& sym = symmetric[shrec_class_of_mesh(s)];
    const int n = static_cast<int>(std::min(a.labels.size(), b.labels.size()));
    for (int l = 0; l < n; ++l) {
      const int image = r.dense[a.labels[l]];
      o.errors.push_back(b.label_distances(image, l));
      o.mean_error += b.label_distances(image, l);
      o.mean_symmetric_error += b.label_distances(image, sym.at(l));
    }
    o.mean_error /= n;
    o.mean_symmetric_error /= n;
    o.flipped = o.mean_symmetric_error < o.mean_error;
  });

  const SrdOptions& srd = args.features.srd;
  json out = {{"data", args.data},
              {"steiner_points_per_edge", args.steiner_points},
              {"matcher", {{"metric", args.metric}, {"tuples", args.tuples}, {"orient_embedding", args.orient_embedding},
                           {"orient_zoomout", args.orient_zoomout},
                           {"bins", srd.bins},
                           {"binning", srd.soft_bins ? "soft" : "hard"}, {"gradient_weight", srd.gradient_weight}}},
              {"classes", json::object()}};
  std::string table =
      "| class | method | pairs | points | ≤ 0.10 | ≤ 0.25 | mean error | flipped pairs | median s per pair |\n"
      "| --- | --- | --- | --- | --- | --- | --- | --- | --- |\n";
  char line[320];
  auto add_row = [&](const std::string& cls, const std::string& method, const json& j) {
    std::snprintf(line, sizeof line, "| %s | %s | %d | %d | %.3f | %.3f | %.3f | %d | %.2f |\n", cls.c_str(),
                  method.c_str(), j["pairs"].get<int>(), j["points"].get<int>(), j["within_0.10"].get<double>(),
                  j["within_0.25"].get<double>(), j["mean_error"].get<double>(), j["flipped_pairs"].get<int>(),
                  j["median_seconds_per_pair"].get<double>());
    table += line;
  };
  for (size_t c = 0; c < class_ids.size(); ++c) {
    const int k = class_ids[c];
    json cls = json::object();
    for (int m = 0; m < static_cast<int>(methods.size()); ++m) {
      std::vector<double> errors, seconds;
      int flipped = 0, count = 0;
      json per_pair = json::array();
      for (const auto& task : tasks) {
        const auto& o = task.outcome;
        if (task.method != m || shrec_class_of_mesh(o.source) != k) continue;
        errors.insert(errors.end(), o.errors.begin(), o.errors.end());
        // Time per pair as if both shapes were new: both feature computations plus the match.
        seconds.push_back(jobs[index.at(o.source)].features_seconds + jobs[index.at(o.target)].features_seconds +
                          o.match_seconds);
        flipped += o.flipped;
        ++count;
        per_pair.push_back({{"source", o.source}, {"target", o.target}, {"mean_error", o.mean_error},
                            {"mean_symmetric_error", o.mean_symmetric_error}, {"flipped", o.flipped},
                            {"match_seconds", o.match_seconds}, {"errors", o.errors}});
        if (methods[m].consensus) {
          per_pair.back()["consensus_through"] = o.consensus_through;
          per_pair.back()["consensus_support"] = o.consensus_support;
          per_pair.back()["direct_support"] = o.direct_support;
        }
      }
      json summary = summary_json(errors, count, flipped, seconds);
      std::vector<double> match_seconds;
      for (const auto& p : per_pair) match_seconds.push_back(p["match_seconds"].get<double>());
      summary["median_match_seconds"] = median_of(match_seconds);
      summary["pairs_detail"] = per_pair;
      add_row(args.classes[c], args.methods[m], summary);
      cls[args.methods[m]] = summary;
    }
    // BIM on the same pairs, from its own files (Stats section).
    std::vector<double> errors, seconds;
    int count = 0, flipped = 0;
    for (const auto& [s, t] : pairs) {
      if (shrec_class_of_mesh(s) != k) continue;
      const auto [e, time] = data.bim_result(s, t);
      errors.insert(errors.end(), e.begin(), e.end());
      seconds.push_back(time);
      ++count;
      // BIM's flips: its own StatsWithFlip verdict (the results hold errors, not its map).
      flipped += data.bim_flipped(s, t);
    }
    json bim = summary_json(errors, count, flipped, seconds);
    add_row(args.classes[c], "BIM (its files)", bim);
    cls["bim"] = bim;
    out["classes"][args.classes[c]] = cls;
  }
  json validation = json::array();
  for (const auto& job : jobs)
    if (job.exact_mean >= 0)
      validation.push_back({{"mesh", job.mesh}, {"label", 0}, {"mean_relative_error", job.exact_mean},
                            {"max_relative_error", job.exact_max}});
  out["steiner_vs_exact"] = validation;
  out["seconds"] = seconds_since(start);
  table += "\nEvaluation geodesics (Steiner graph, m = " + std::to_string(args.steiner_points) +
           ") against CGAL's exact ones, from label 0, vertices farther than 0.05:\n\n| mesh | mean rel. error | max rel. error |\n| --- | --- | --- |\n";
  for (const auto& v : validation) {
    std::snprintf(line, sizeof line, "| %d | %.4f | %.4f |\n", v["mesh"].get<int>(), v["mean_relative_error"].get<double>(),
                  v["max_relative_error"].get<double>());
    table += line;
  }
  std::fprintf(stderr, "correspondence: %.1f s\n", out["seconds"].get<double>());
  write_text(args.table, table, stderr);
  write_text(args.out, out.dump(1) + "\n", stdout);
}

}  // namespace

void add_eval_commands(CLI::App& app) {
  auto* eval = app.add_subcommand("eval", "the paper's §6 evaluation on SHREC'07 (DESIGN §5)");
  eval->require_subcommand(1);
  auto* perm = eval->add_subcommand("permutation", "permutation test: rank of the label-preserving permutation");
  auto args = std::make_shared<PermutationArgs>();
  perm->add_option("--data", args->data, "the shrec07 folder")->capture_default_str();
  perm->add_option("--out", args->out, "write the JSON here instead of stdout");
  perm->add_option("--table", args->table, "write the markdown tables here instead of stderr");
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
  perm->add_option("--gradient-weight", args->gradient_weight,
                   kGradientWeightHelp)
      ->check(CLI::Range(0.0, 4.0))->capture_default_str();
  perm->add_option("--classes", args->classes, "human, hand, armadillo")->delimiter(',')
      ->check(CLI::IsMember({"human", "hand", "armadillo"}))->capture_default_str();
  perm->callback([args] { run_permutation(*args); });

  auto* corr = eval->add_subcommand("correspondence", "the KLF11 protocol on the BIM pairs, against BIM's own results");
  auto c_args = std::make_shared<CorrespondenceArgs>();
  corr->add_option("--data", c_args->data, "the shrec07 folder")->capture_default_str();
  corr->add_option("--out", c_args->out, "write the JSON here instead of stdout");
  corr->add_option("--table", c_args->table, "write the markdown tables here instead of stderr");
  std::vector<std::string> names;
  for (const auto& c : shrec_classes()) names.push_back(c.name);
  corr->add_option("--classes", c_args->classes, "BIM classes")->delimiter(',')
      ->check(CLI::IsMember(names))->capture_default_str();
  corr->add_option("--methods", c_args->methods,
                   "paper, exhaustive, partial, each optionally :same, :mirror or :any (the matcher's chirality; "
                   "default same), then optionally +consensus (each pair's extreme assignment checked against its "
                   "compositions through the class's other meshes) and +zoomout (ZoomOut refinement of the dense map)")
      ->delimiter(',')->capture_default_str();
  add_feature_options(corr, c_args->features);
  corr->add_option("--max-extreme-points", c_args->features.sampling.max_extreme_points,
                   "at most this many extreme points per shape (highest HKS first)")->capture_default_str();
  corr->add_option("--zoomout", c_args->zoomout,
                   "ZoomOut's last basis size for the methods with +zoomout")->check(CLI::Range(8, 200))->capture_default_str();
  corr->add_option("--tuples", c_args->tuples, "tuples of the matcher's SRD cost: cyclic (the paper's) or all")
      ->check(CLI::IsMember({"cyclic", "all"}))->capture_default_str();
  corr->add_option("--metric", c_args->metric, "the matcher's SRD distance: l1, l2, chi2")
      ->check(CLI::IsMember({"l1", "l2", "chi2"}))->capture_default_str();
  corr->add_flag("--orient-embedding,!--no-orient-embedding", c_args->orient_embedding, kOrientEmbeddingHelp)
      ->capture_default_str();
  corr->add_flag("--orient-zoomout,!--no-orient-zoomout", c_args->orient_zoomout, kOrientZoomOutHelp)->capture_default_str();
  corr->add_option("--steiner-points", c_args->steiner_points, "evaluation geodesics: Steiner points per edge")
      ->capture_default_str();
  corr->add_option("--validate-exact", c_args->validate_exact,
                   "target meshes whose label-0 distances are also computed exactly (CGAL) and compared")
      ->capture_default_str();
  corr->callback([c_args] { run_correspondence(*c_args); });
}

}  // namespace srd::cli
