// srd eval permutation / srd eval correspondence: the paper's §6 on SHREC'07 (docs/design.md §5). The
// subcommands live in eval_permutation.cpp and eval_correspondence.cpp; the evaluation itself in
// the srd_eval library (client/eval/).

#include "client/eval_commands.hpp"

#include <cstdio>

#include "client/commands.hpp"

namespace srd::cli {

void write_eval_output(const EvalOutput& output, const char* what, int indent, const std::string& table_path,
                       const std::string& out_path) {
  std::fprintf(stderr, "%s: %.1f s\n", what, output.json["seconds"].get<double>());
  write_text(table_path, output.table, stderr);
  write_text(out_path, output.json.dump(indent) + "\n", stdout);
}

void add_eval_output_options(CLI::App* cmd, std::string& data, std::string& out, std::string& table) {
  cmd->add_option("--data", data, "the shrec07 folder")->capture_default_str();
  cmd->add_option("--out", out, "write the JSON here instead of stdout");
  cmd->add_option("--table", table, "write the markdown tables here instead of stderr");
}

void add_eval_commands(CLI::App& app) {
  auto* eval = app.add_subcommand("eval", "the paper's §6 evaluation on SHREC'07 (docs/design.md §5)");
  eval->require_subcommand(1);
  add_eval_permutation_command(eval);
  add_eval_correspondence_command(eval);
  add_eval_flips_command(eval);
  add_eval_chirality_command(eval);
  add_eval_retrieval_command(eval);
  add_eval_loco_command(eval);
  add_eval_frames_command(eval);
}

}  // namespace srd::cli
