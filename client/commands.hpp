#pragma once
// The srd subcommands. Each registers itself on the CLI11 app; the action it sets runs after
// parsing and throws srd::Error on bad input (main maps it to an exit code once).

#include <cstdio>
#include <limits>
#include <map>
#include <optional>
#include <string>
#include <utility>
#include <vector>

#include <CLI/CLI.hpp>
#include <nlohmann/json.hpp>

#include "client/channel.hpp"
#include "core/features.hpp"
#include "core/matcher.hpp"
#include "core/mesh_check.hpp"

namespace srd::cli {

// A mesh file read and prepared (docs/design.md §1), with the time each step took.
struct LoadedMesh {
  PreparedMesh prepared;
  double load_ms = 0, prepare_ms = 0;
};
LoadedMesh load_mesh_file(const std::string& path);

// `text` into the file `path`, or onto `otherwise` when path is empty; throws
// kInvalidArgument when the file cannot be written.
void write_text(const std::string& path, const std::string& text, std::FILE* otherwise);

// The feature options a user may set (--bins, --binning, --hks-time, ...): srd features, srd
// match and srd eval correspondence, where both shapes of a match get the same. Returns the
// options added.
std::vector<CLI::Option*> add_feature_options(CLI::App* cmd, FeatureOptions& options);

// The help of --gradient-weight (srd descriptor, srd features/match, srd eval).
inline constexpr const char* kGradientWeightHelp =
    "SRD: weight faces by min(|grad f| / median, 1)^this over their four gradients (0: area only, the paper's)";

// The help of --orient-embedding (srd match, srd eval correspondence).
inline constexpr const char* kOrientEmbeddingHelp =
    "among the embeddings of the winning extreme assignment, the one whose sparse map carries the angle fields "
    "best (off: the lowest candidate index)";

// The help of --limb-frame-side (srd match, srd eval correspondence, srd eval flips).
inline constexpr const char* kLimbFrameSideHelp =
    "the limbs' frame for chirality same/mirror (MatchOptions::limb_frame_side, docs/design.md §4.7): 0 off; the default "
    "is the in-sample choice";

// The help of --limb-frame-extremes (srd match, srd eval correspondence, srd eval flips).
inline constexpr const char* kLimbFrameExtremesHelp =
    "the limbs' frame reads only pairs whose shapes both have this many extreme points (a body's 5; 0: every pair)";

// The help of --orient-zoomout (srd match, srd eval correspondence).
inline constexpr const char* kOrientZoomOutHelp =
    "ZoomOut from 4, k/4 and k/2 basis pairs, keeping the refined map whose sparse points carry the angle "
    "fields best (off: from 4 only)";

void add_offline_commands(CLI::App& app);  // info, descriptor, fields, generate
void add_match_commands(CLI::App& app);    // features, match (offline, or --server with ids)
void add_rank_command(CLI::App& app);      // rank (the permutation test on one pair)
void add_eval_commands(CLI::App& app);     // eval permutation, eval correspondence (SHREC'07)
void add_service_commands(CLI::App& app);  // ingest, retrieve, list, get, delete, stats, health
void add_rebalance_command(CLI::App& app);  // rebalance (moves shapes between shard sets)
// After every command is added: one or two examples at the end of each --help (client/examples.cpp).
void add_help_examples(CLI::App& app);

// What `srd match` reports, offline or from srd-server, correspondences in input vertex ids;
// match_json writes it, one key set for both (the server does not send the embedding candidate's
// signs and order, the candidate count nor the Jain-Zhang agreement: null there).
struct ConsensusReport {
  std::optional<std::string> through;  // the shape whose composition won; none: the direct one stood
  int support = 0, direct_support = 0;
};
struct MatchReport {
  std::string source, target;
  MatchMethod method = MatchOptions{}.method;
  std::vector<std::pair<int, int>> extreme, sparse;
  std::optional<std::vector<int>> dense;  // per source input vertex, −1 where dropped; when asked
  std::optional<std::vector<int>> signs, order;
  double cost = 0, distortion = 0;
  bool srd_decided = true, mirrored = false;
  double chirality_margin = std::numeric_limits<double>::quiet_NaN();  // NaN: not decided
  double chirality_frame = std::numeric_limits<double>::quiet_NaN();   // NaN: the frame did not decide (offline and --server)
  double orientation_consistency = std::numeric_limits<double>::quiet_NaN();  // the flip detector; NaN: not measured
  double limb_frame = std::numeric_limits<double>::quiet_NaN();  // the limbs' frame's ρ; NaN: not read
  bool limb_frame_replaced = false;                              // it replaced the lowest-cost assignment
  std::optional<int> candidates;
  std::optional<bool> jain_zhang_choice_agrees;
  int zoomout_start = 0;  // 0: not refined by ZoomOut
  std::optional<ConsensusReport> consensus;  // when a consensus was asked (--through)
  std::vector<std::string> warnings;
  // Per part (source_features, target_features, match; from the server: match, its total) the
  // stages' milliseconds.
  std::map<std::string, std::map<std::string, double>> timings_ms;
};

// {"source", "target", "method", "extreme": [[s, t], ...], "sparse": [[s, t], ...], "dense" (when
// asked), "signs", "order", "cost", "distortion", "srd_decided", "mirrored", "chirality_margin", "chirality_frame"
// (null when not decided), "orientation_consistency" (the flip detector; null when not measured), "limb_frame" (the limbs' frame's ρ;
// null when not read), "limb_frame_replaced", "candidates",
// "jain_zhang_choice_agrees", "zoomout_start" (when refined), "consensus": {"through", "support",
// "direct_support"} (when asked), "warnings", "timings_ms"}.
nlohmann::ordered_json match_json(const MatchReport& report);

// srd match --server: a Match RPC on stored ids (or mesh files sent inline) with the matcher's
// options and the stored ids of its consensus (`through`, may be empty); `security`: TLS and token
// of the channel (client/channel.hpp).
// `srd match --through auto[:K]` (docs/design.md §3, consensus auto): K (0 for the server's 8) when
// `through` is that one word, nullopt for a list of shapes; kInvalidArgument for a bad K.
std::optional<int> consensus_auto_k(const std::vector<std::string>& through);
MatchReport remote_match(const std::string& server, const ChannelOptions& security, const std::string& source,
                         const std::string& target, const MatchOptions& options, const std::vector<std::string>& through);

// --json on a command whose only output is JSON: accepted, changes nothing (the service commands'
// --json switches from tables to JSON; every command takes the flag).
void add_json_noop(CLI::App* cmd);

// --binning hard|soft into SrdOptions::soft_bins (core/enum_names.hpp's table); the option added.
CLI::Option* add_binning_option(CLI::App* cmd, bool& soft_bins);

}  // namespace srd::cli
