#pragma once
// The srd subcommands. Each registers itself on the CLI11 app; the action it sets runs after
// parsing and throws srd::Error on bad input (main maps it to an exit code once).

#include <CLI/CLI.hpp>

namespace srd::cli {

void add_offline_commands(CLI::App& app);  // info, descriptor, fields, generate
void add_match_commands(CLI::App& app);    // features, match
void add_rank_command(CLI::App& app);      // rank (the permutation test on one pair)
void add_eval_commands(CLI::App& app);     // eval permutation, eval correspondence (SHREC'07)

}  // namespace srd::cli
