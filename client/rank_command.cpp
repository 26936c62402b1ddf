// srd rank: the permutation test (paper §6, docs/design.md §5) on one pair of mesh files.

#include <cstdio>
#include <memory>
#include <string>
#include <vector>

#include <nlohmann/json.hpp>
#include <tbb/parallel_invoke.h>

#include "client/commands.hpp"
#include "client/eval/evaluation.hpp"
#include "core/error.hpp"
#include "core/mesh_check.hpp"
#include "core/mesh_io.hpp"

namespace srd::cli {
namespace {

using json = nlohmann::ordered_json;
using eval::PermutationMethod;
using eval::PointSetData;
using eval::RankOptions;

struct RankArgs {
  std::string source, target, method = "srd", metric = srd_metric_name(RankOptions{}.metric);
  std::vector<int> source_points, target_points;
  int bins = 6;
};

PointSetData file_point_set(const std::string& path, const std::vector<int>& input_ids, int bins) {
  const PreparedMesh prepared = prepare_mesh(read_mesh(path));
  std::vector<int> points;
  for (int id : input_ids) points.push_back(prepared.to_mesh_vertex(id));
  eval::PointSetOptions options;
  options.bins = {bins};
  return eval::point_set_data(prepared.mesh, points, options);
}

void run_rank(const RankArgs& args) {
  if (args.source_points.size() != args.target_points.size())
    throw invalid_argument("--source-points has " + std::to_string(args.source_points.size()) +
                           " ids, --target-points " + std::to_string(args.target_points.size()));
  RankOptions options;
  options.method = eval::parse_permutation_method(args.method);
  options.metric = parse_srd_metric(args.metric);
  options.bins = args.bins;
  PointSetData a, b;
  tbb::parallel_invoke([&] { a = file_point_set(args.source, args.source_points, args.bins); },
                       [&] { b = file_point_set(args.target, args.target_points, args.bins); });
  const eval::PermutationRanking ranking = eval::rank_permutations(a, b, options);
  json perms = json::array();
  for (const auto& p : ranking.permutations) perms.push_back({{"perm", p.perm}, {"score", p.score}});
  json out = {{"method", args.method}, {"permutations", perms}, {"identity_rank", ranking.identity_rank}};
  if (options.method == PermutationMethod::kSrd) {
    out["bins"] = args.bins;
    out["metric"] = args.metric;
  }
  std::printf("%s\n", out.dump(2).c_str());
}

}  // namespace

void add_rank_command(CLI::App& app) {
  auto* rank = app.add_subcommand(
      "rank", "score every permutation of the target points against the source points in order (JSON)");
  auto args = std::make_shared<RankArgs>();
  rank->add_option("SOURCE", args->source, "source mesh")->required();
  rank->add_option("TARGET", args->target, "target mesh")->required();
  rank->add_option("--source-points", args->source_points, "source vertex ids v1,...,vn (input ids, label order)")
      ->required()->delimiter(',');
  rank->add_option("--target-points", args->target_points, "target vertex ids w1,...,wn (the same labels)")
      ->required()->delimiter(',');
  rank->add_option("--method", args->method, "srd, icd or gdd")
      ->check(CLI::IsMember({"srd", "icd", "gdd"}))->capture_default_str();
  rank->add_option("--bins", args->bins, "SRD bins k (even)")->capture_default_str();
  rank->add_option("--metric", args->metric, "SRD distance: l1, l2, chi2")
      ->check(CLI::IsMember({"l1", "l2", "chi2"}))->capture_default_str();
  rank->callback([args] { run_rank(*args); });
}

}  // namespace srd::cli
