// srd — the command-line interface: offline commands on mesh files, and the client of srd-server.

#include <cstdio>
#include <exception>
#include <functional>

#include <CLI/CLI.hpp>

#include "client/commands.hpp"
#include "client/exit_codes.hpp"

int main(int argc, char** argv) {
  CLI::App app{"srd: Symmetry Robust Descriptor — non-rigid shape matching that tells left from right"};
  app.require_subcommand(1);
  srd::cli::add_offline_commands(app);
  srd::cli::add_match_commands(app);
  srd::cli::add_service_commands(app);
  srd::cli::add_rebalance_command(app);
  srd::cli::add_rank_command(app);
  srd::cli::add_eval_commands(app);
  srd::cli::add_help_examples(app);
  try {
    app.parse(argc, argv);
  } catch (const CLI::ParseError& e) {
    const int code = app.exit(e);
    return code == 0 ? srd::cli::kExitOk : srd::cli::kExitUsage;
  } catch (const srd::Error& e) {
    std::fprintf(stderr, "srd: %s\n", e.what());
    return srd::cli::exit_code(e.kind());
  } catch (const std::exception& e) {
    std::fprintf(stderr, "srd: internal error: %s\n", e.what());
    return srd::cli::kExitInternal;
  }
  return srd::cli::kExitOk;
}
