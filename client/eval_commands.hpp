#pragma once
// srd eval's two subcommands (the paper's §6 on SHREC'07, docs/design.md §5), each in its own file:
// eval_permutation.cpp and eval_correspondence.cpp; eval_commands.cpp registers "eval" and
// writes what they return.

#include <memory>
#include <string>

#include <CLI/CLI.hpp>
#include <nlohmann/json.hpp>

#include "core/stopwatch.hpp"

namespace srd::cli {

inline double seconds_since(Clock::time_point start) { return ms_since(start) / 1000; }

void add_eval_permutation_command(CLI::App* eval);     // srd eval permutation
void add_eval_correspondence_command(CLI::App* eval);  // srd eval correspondence
void add_eval_flips_command(CLI::App* eval);           // srd eval flips (eval_flips.cpp)
void add_eval_chirality_command(CLI::App* eval);       // srd eval chirality (eval_chirality.cpp)
void add_eval_retrieval_command(CLI::App* eval);       // srd eval retrieval
void add_eval_loco_command(CLI::App* eval);            // srd eval loco (eval_loco.cpp)
void add_eval_frames_command(CLI::App* eval);          // srd eval frames (eval_frames.cpp)

// What an evaluation returns: its JSON (with the total "seconds") and its markdown tables.
struct EvalOutput {
  nlohmann::ordered_json json;
  std::string table;
};

// How each subcommand ends: "`what`: seconds s" on stderr, then the tables into `table_path`
// (else stderr) and the JSON, indented by `indent`, into `out_path` (else stdout).
void write_eval_output(const EvalOutput& output, const char* what, int indent, const std::string& table_path,
                       const std::string& out_path);

// The options both share: --data (the shrec07 folder), --out (JSON, else stdout) and --table
// (markdown, else stderr).
void add_eval_output_options(CLI::App* cmd, std::string& data, std::string& out, std::string& table);

// The subcommand `name` of srd eval with those three options bound to args->data, args->out and
// args->table; once parsed it runs run(*args) and writes its output (write_eval_output).
template <class Args>
CLI::App* add_eval_subcommand(CLI::App* eval, const char* name, const char* description, std::shared_ptr<Args> args,
                              EvalOutput (*run)(const Args&), const char* what, int indent) {
  CLI::App* cmd = eval->add_subcommand(name, description);
  add_eval_output_options(cmd, args->data, args->out, args->table);
  cmd->callback([args, run, what, indent] { write_eval_output(run(*args), what, indent, args->table, args->out); });
  return cmd;
}

}  // namespace srd::cli
