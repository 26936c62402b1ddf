// srd rebalance --from A,B,C --to A,B,C,D: moves the stored shapes whose owner changes when the
// shard set changes (docs/deploy.md "Rebalance", docs/design.md §6.3). Every shard of both sets is
// listed (paged List); each id held by another shard than its owner under --to (srd-router's
// rendezvous placement, server/placement.hpp) is exported from its holder (the records as stored,
// nothing recomputed), imported into its new owner, read back from there (Export, byte-equal to
// what left), and only then deleted from the holder. Every step is idempotent, so a rebalance
// killed at any point resumes by running it again.

#include <chrono>
#include <cstdio>
#include <map>
#include <memory>
#include <set>
#include <sstream>
#include <string>
#include <vector>

#include <grpcpp/grpcpp.h>
#include <nlohmann/json.hpp>

#include "client/channel.hpp"
#include "client/commands.hpp"
#include "core/error.hpp"
#include "server/convert.hpp"
#include "server/placement.hpp"
#include "srd/v1/srd.grpc.pb.h"

namespace srd::cli {
namespace {

using json = nlohmann::ordered_json;

struct RebalanceArgs {
  std::string from, to;
  ChannelOptions security;
  int timeout_s = 600;
  int page_size = 500;
  int max_moves = -1;  // stop after this many moves (< 0: no limit)
  bool json_out = false;
};

// "A,B,C" → its shards, each host:port and named once.
std::vector<std::string> shard_list(const std::string& text, const char* flag) {
  std::vector<std::string> out;
  std::set<std::string> seen;
  std::stringstream in(text);
  for (std::string name; std::getline(in, name, ',');) {
    if (name.empty() || name.find(':') == std::string::npos)
      throw invalid_argument(std::string(flag) + ": a shard is host:port, got '" + name + "'");
    if (!seen.insert(name).second) throw invalid_argument(std::string(flag) + ": shard '" + name + "' is named twice");
    out.push_back(name);
  }
  if (out.empty()) throw invalid_argument(std::string(flag) + " names no shard");
  return out;
}

std::string status_text(const grpc::Status& s) {
  static const char* names[] = {"OK", "CANCELLED", "UNKNOWN", "INVALID_ARGUMENT", "DEADLINE_EXCEEDED",
                                "NOT_FOUND", "ALREADY_EXISTS", "PERMISSION_DENIED", "RESOURCE_EXHAUSTED",
                                "FAILED_PRECONDITION", "ABORTED", "OUT_OF_RANGE", "UNIMPLEMENTED", "INTERNAL",
                                "UNAVAILABLE", "DATA_LOSS", "UNAUTHENTICATED"};
  const int code = s.error_code();
  return std::string(code >= 0 && code <= 16 ? names[code] : "UNKNOWN") + ": " + s.error_message();
}

class Rebalancer {
 public:
  explicit Rebalancer(const RebalanceArgs& args)
      : args_(args), from_(shard_list(args.from, "--from")), to_(shard_list(args.to, "--to")) {
    for (const auto& list : {from_, to_})
      for (const std::string& name : list)
        if (!stubs_.count(name)) {
          order_.push_back(name);
          stubs_[name] = v1::Srd::NewStub(make_channel(name, args.security));
        }
  }

  void run() {
    const auto start = std::chrono::steady_clock::now();
    // Everything is listed before anything moves: a shard that cannot be listed stops the run
    // with nothing changed.
    std::vector<std::pair<std::string, std::string>> held;  // (holder, id)
    for (const std::string& shard : order_)
      for (std::string& id : list(shard)) held.emplace_back(shard, std::move(id));
    bool complete = true;
    for (const auto& [holder, id] : held) {
      const std::string& owner = to_[server::owner_of(to_, id)];
      if (owner == holder) {
        ++kept_;
        continue;
      }
      if (args_.max_moves >= 0 && moved_ >= args_.max_moves) {
        complete = false;
        break;
      }
      move(id, holder, owner);
    }
    const double seconds = std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
    if (args_.json_out) {
      json failures = json::array();
      for (const auto& f : failures_) failures.push_back({{"id", f.id}, {"from", f.from}, {"to", f.to}, {"error", f.error}});
      json moves = json::array();
      for (const auto& m : moves_) moves.push_back({{"id", m.id}, {"from", m.from}, {"to", m.to}});
      const json out = {{"moved", moved_}, {"kept", kept_}, {"failed", static_cast<int>(failures_.size())},
                        {"vanished", vanished_}, {"complete", complete}, {"seconds", seconds},
                        {"moves", moves}, {"failures", failures}};
      std::printf("%s\n", out.dump(2).c_str());
    } else {
      for (const auto& m : moves_) std::printf("moved %s %s -> %s\n", m.id.c_str(), m.from.c_str(), m.to.c_str());
      for (const auto& f : failures_)
        std::printf("FAILED %s %s -> %s: %s\n", f.id.c_str(), f.from.c_str(), f.to.c_str(), f.error.c_str());
      std::printf("moved %d, kept %d, failed %zu%s in %.1f s%s\n", moved_, kept_, failures_.size(),
                  vanished_ ? (", vanished " + std::to_string(vanished_)).c_str() : "", seconds,
                  complete ? "" : " (stopped at --max-moves: run again to go on)");
    }
    std::fflush(stdout);
    if (!failures_.empty())
      throw Error(ErrorKind::kInternal, std::to_string(failures_.size()) +
                                            " shapes did not move (left where they were); run srd rebalance again");
  }

 private:
  struct Move {
    std::string id, from, to, error;
  };

  std::unique_ptr<grpc::ClientContext> context() const {
    auto ctx = std::make_unique<grpc::ClientContext>();
    ctx->set_deadline(std::chrono::system_clock::now() + std::chrono::seconds(args_.timeout_s));
    return ctx;
  }

  std::vector<std::string> list(const std::string& shard) {
    std::vector<std::string> ids;
    v1::ListRequest request;
    request.set_page_size(args_.page_size);
    for (;;) {
      v1::ListResponse page;
      const grpc::Status s = stubs_[shard]->List(context().get(), request, &page);
      if (!s.ok())
        throw Error(ErrorKind::kInternal, "list " + shard + ": " + status_text(s) + " (nothing was moved)");
      for (const auto& shape : page.shapes()) ids.push_back(shape.id());
      if (page.next_page_token().empty()) return ids;
      request.set_page_token(page.next_page_token());
    }
  }

  // Export from the holder, Import to the owner, Export back from the owner and compare, Delete
  // from the holder. A failed step leaves the shape on its holder (a copy may stay on the owner:
  // the next run's Import of the same records is OK and it goes on from there).
  void move(const std::string& id, const std::string& holder, const std::string& owner) {
    auto fail = [&](const std::string& error) { failures_.push_back({id, holder, owner, error}); };
    v1::ExportRequest get;
    get.set_id(id);
    v1::ExportResponse shape;
    grpc::Status s = stubs_[holder]->Export(context().get(), get, &shape);
    if (s.error_code() == grpc::StatusCode::NOT_FOUND) {  // deleted since it was listed
      ++vanished_;
      return;
    }
    if (!s.ok()) return fail("export from " + holder + ": " + status_text(s));
    v1::ImportRequest put;
    *put.mutable_record() = shape.record();
    *put.mutable_dense() = shape.dense();
    v1::ImportResponse imported;
    s = stubs_[owner]->Import(context().get(), put, &imported);
    if (!s.ok()) return fail("import into " + owner + ": " + status_text(s));
    v1::ExportResponse back;
    s = stubs_[owner]->Export(context().get(), get, &back);
    if (!s.ok()) return fail("read back from " + owner + ": " + status_text(s));
    if (server::canonical_bytes(back.record()) != server::canonical_bytes(shape.record()) ||
        server::canonical_bytes(back.dense()) != server::canonical_bytes(shape.dense()))
      return fail("the records read back from " + owner + " differ from those exported (not deleted from " + holder + ")");
    v1::DeleteRequest del;
    del.set_id(id);
    v1::DeleteResponse deleted;
    s = stubs_[holder]->Delete(context().get(), del, &deleted);
    if (!s.ok() && s.error_code() != grpc::StatusCode::NOT_FOUND)
      return fail("delete from " + holder + " (now also on " + owner + "): " + status_text(s));
    ++moved_;
    moves_.push_back({id, holder, owner, ""});
  }

  const RebalanceArgs& args_;
  const std::vector<std::string> from_, to_;
  std::vector<std::string> order_;  // every shard of both sets once, --from's first
  std::map<std::string, std::unique_ptr<v1::Srd::Stub>> stubs_;
  int moved_ = 0, kept_ = 0, vanished_ = 0;
  std::vector<Move> moves_, failures_;
};

}  // namespace

void add_rebalance_command(CLI::App& app) {
  auto* cmd = app.add_subcommand(
      "rebalance",
      "move the stored shapes whose owner changes from shard set --from to --to (srd-router's placement), resumably");
  auto args = std::make_shared<RebalanceArgs>();
  cmd->add_option("--from", args->from, "the shards before: host:port, comma-separated")->required();
  cmd->add_option("--to", args->to, "the shards after (the router's new --shards)")->required();
  cmd->add_option("--timeout", args->timeout_s, "deadline per call, seconds")->capture_default_str();
  cmd->add_option("--page-size", args->page_size, "ids per List request")->check(CLI::Range(1, 1000))->capture_default_str();
  cmd->add_option("--max-moves", args->max_moves, "stop after this many moves (a run again goes on)")
      ->check(CLI::NonNegativeNumber);
  cmd->add_flag("--json", args->json_out, "JSON output: moved, kept, failed, vanished, complete, moves, failures");
  add_channel_options(cmd, args->security);
  cmd->callback([args] { Rebalancer(*args).run(); });
}

}  // namespace srd::cli
