#pragma once
// The srd subcommands. Each registers itself on the CLI11 app; the action it sets runs after
// parsing and throws srd::Error on bad input (main maps it to an exit code once).

#include <cstdio>
#include <string>
#include <vector>

#include <CLI/CLI.hpp>

#include "client/channel.hpp"
#include "core/features.hpp"
#include "core/matcher.hpp"
#include "core/mesh_check.hpp"

namespace srd::cli {

// A mesh file read and prepared (DESIGN §1), with the time each step took.
struct LoadedMesh {
  PreparedMesh prepared;
  double load_ms = 0, prepare_ms = 0;
};
LoadedMesh load_mesh_file(const std::string& path);

// `text` into the file `path`, or onto `otherwise` when path is empty; throws
// kInvalidArgument when the file cannot be written.
void write_text(const std::string& path, const std::string& text, std::FILE* otherwise);

// The feature options a user may set (--bins, --soft-bins, --hks-time, ...): srd features, srd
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

// The help of --orient-zoomout (srd match, srd eval correspondence).
inline constexpr const char* kOrientZoomOutHelp =
    "ZoomOut from 4, k/4 and k/2 basis pairs, keeping the refined map whose sparse points carry the angle "
    "fields best (off: from 4 only)";

void add_offline_commands(CLI::App& app);  // info, descriptor, fields, generate
void add_match_commands(CLI::App& app);    // features, match (offline, or --server with ids)
void add_rank_command(CLI::App& app);      // rank (the permutation test on one pair)
void add_eval_commands(CLI::App& app);     // eval permutation, eval correspondence (SHREC'07)
void add_service_commands(CLI::App& app);  // ingest, retrieve, list, get, delete, stats, health

// srd match --server: a Match RPC on stored ids (or mesh files sent inline) with the matcher's
// options and the stored ids of its consensus (`through`, may be empty); JSON like the offline
// match, correspondences in input vertex ids.
// `security`: TLS and token of the channel (client/channel.hpp).
void run_remote_match(const std::string& server, const ChannelOptions& security, const std::string& source,
                      const std::string& target, const MatchOptions& options, const std::vector<std::string>& through,
                      const std::string& out_path);

}  // namespace srd::cli
