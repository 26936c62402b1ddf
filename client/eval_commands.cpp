// srd eval permutation / srd eval correspondence: the paper's §6 on SHREC'07 (DESIGN §5).

#include <algorithm>
#include <atomic>
#include <chrono>
#include <cstdio>
#include <fstream>
#include <map>
#include <memory>
#include <mutex>
#include <string>
#include <vector>

#include <nlohmann/json.hpp>
#include <tbb/parallel_for.h>

#include "client/commands.hpp"
#include "client/shrec.hpp"
#include "core/error.hpp"
#include "core/evaluation.hpp"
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
  std::string primary_metric = "l1";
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
  const std::string primary = method_key(args.primary_bins, args.primary_metric);

  json out = {{"data", args.data}, {"primary_srd", primary}, {"classes", json::object()}};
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
  if (!args.table.empty()) {
    std::ofstream file(args.table);
    if (!(file << table)) throw invalid_argument("cannot write " + args.table);
  } else {
    std::fprintf(stderr, "%s", table.c_str());
  }
  const std::string text = out.dump(2);
  if (!args.out.empty()) {
    std::ofstream file(args.out);
    if (!(file << text << "\n")) throw invalid_argument("cannot write " + args.out);
  } else {
    std::printf("%s\n", text.c_str());
  }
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
  perm->add_option("--classes", args->classes, "human, hand, armadillo")->delimiter(',')
      ->check(CLI::IsMember({"human", "hand", "armadillo"}))->capture_default_str();
  perm->callback([args] { run_permutation(*args); });
}

}  // namespace srd::cli
