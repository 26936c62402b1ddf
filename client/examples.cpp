// One or two examples at the end of every command's --help: what a newcomer types first.

#include <map>
#include <string>

#include "client/commands.hpp"

namespace srd::cli {
namespace {

// Keyed by the command's path below `srd` ("eval correspondence").
const std::map<std::string, std::string>& examples() {
  static const std::map<std::string, std::string> table = {
      {"", "  srd generate humanoid --out body.ply && srd info body.ply\n"
           "  srd match a.off b.off --dense --out match.json"},
      {"info", "  srd info mesh.off              # counts, genus, repairs, warnings\n"
               "  srd info broken.off || echo $?  # exit 3 and one line naming the problem"},
      {"descriptor", "  srd descriptor body.ply --tuple 259,255,396,440 --bins 6 --metric chi2"},
      {"fields", "  srd fields body.ply --tuple 259,255,396,440 --out fields.ply   # also fields.field2.ply"},
      {"generate", "  srd generate humanoid --left-arm-scale 1.3 --pose 0.6,-0.4,0.8,0.5,0.5,-0.3,0.7,0.2,0.2 --out posed.ply\n"
                   "  srd generate humanoid --mirror --out mirror.ply"},
      {"features", "  srd features mesh.off --dense-basis 40 > features.json"},
      {"match", "  srd match a.off b.off --dense --out match.json\n"
                "  srd match a b --server 127.0.0.1:50051 --method partial --chirality any"},
      {"ingest", "  srd ingest meshes/ --server 127.0.0.1:50051      # ids from the file names; rerun to resume"},
      {"retrieve", "  srd retrieve body --server 127.0.0.1:50051 -k 5 --chirality same\n"
                   "  srd retrieve query.off --server 127.0.0.1:50051 --json"},
      {"list", "  srd list --server 127.0.0.1:50051 --json"},
      {"get", "  srd get body --server 127.0.0.1:50051 --features"},
      {"delete", "  srd delete body mirror --server 127.0.0.1:50051"},
      {"stats", "  srd stats --server 127.0.0.1:50051"},
      {"health", "  srd health --server 127.0.0.1:50051 --tls-ca ca.pem && echo serving"},
      {"rebalance", "  srd rebalance --from s0:50051,s1:50051,s2:50051 --to s0:50051,s1:50051,s2:50051,s3:50051   # rerun to resume"},
      {"rank", "  srd rank a.off b.off --source-points 1,2,3,4,5 --target-points 6,7,8,9,10 --method srd"},
      {"eval", "  srd eval correspondence --classes human --methods paper,partial+consensus"},
      {"eval permutation", "  srd eval permutation --bins 6 --metrics chi2 --table permutation.md"},
      {"eval correspondence", "  srd eval correspondence --classes human,hand --methods paper,partial --out klf11.json"},
      {"eval flips", "  srd eval flips --sets poses --methods paper,partial+repair --out flips.json --table flips.md"},
      {"eval chirality", "  srd eval chirality --hands 181,182,191,192 --out chirality.json --table chirality.md"},
      {"eval retrieval", "  srd eval retrieval --classes human,hand,ant --cache /tmp/srd-features --table retrieval.md"},
      {"eval loco", "  srd eval loco --classes plier,glasses --distortion-weights 0.4 --out loco.json"},
      {"eval frames", "  srd eval frames --remeshed /tmp/srd-remesh --classes human,teddy --table frames.md"},
  };
  return table;
}

void add_examples(CLI::App* app, const std::string& path) {
  const auto it = examples().find(path);
  if (it != examples().end()) app->footer("\nExamples:\n" + it->second + "\n");
  for (CLI::App* sub : app->get_subcommands({}))
    add_examples(sub, path.empty() ? sub->get_name() : path + " " + sub->get_name());
}

}  // namespace

void add_help_examples(CLI::App& app) { add_examples(&app, ""); }

}  // namespace srd::cli
