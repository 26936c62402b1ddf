#include "server/router.hpp"

#include <algorithm>
#include <atomic>
#include <cmath>
#include <condition_variable>
#include <cstdio>
#include <deque>
#include <functional>
#include <map>
#include <mutex>
#include <set>
#include <thread>
#include <tuple>

#include <grpcpp/ext/proto_server_reflection_plugin.h>
#include <grpcpp/grpcpp.h>
#include <grpcpp/health_check_service_interface.h>

#include "client/channel.hpp"
#include "core/error.hpp"
#include "core/handedness.hpp"
#include "core/retrieval.hpp"
#include "core/stopwatch.hpp"
#include "grpc/health/v1/health.grpc.pb.h"
#include "server/auth.hpp"
#include "server/convert.hpp"
#include "server/server.hpp"
#include "server/tsan_annotations.hpp"
#include "srd/v1/srd.grpc.pb.h"

namespace srd::server {

std::vector<std::string> expand_shard_template(const std::string& pattern, int count) {
  const size_t at = pattern.find("{i}");
  if (at == std::string::npos || pattern.find("{i}", at + 1) != std::string::npos)
    throw invalid_argument("a shard template has exactly one {i}: '" + pattern + "'");
  if (count < 1) throw invalid_argument("the shard count must be at least 1");
  std::vector<std::string> out;
  for (int i = 0; i < count; ++i) out.push_back(pattern.substr(0, at) + std::to_string(i) + pattern.substr(at + 3));
  return out;
}

namespace {

using grpc::Status;
using grpc::StatusCode;

struct Shard {
  std::string name;
  std::shared_ptr<grpc::Channel> channel;
  std::unique_ptr<v1::Srd::Stub> stub;
  std::unique_ptr<grpc::health::v1::Health::Stub> health;
  // What the router believes: the last health check answered SERVING and no call since was
  // answered UNAVAILABLE. Calls to a shard believed down fail fast; to one believed up they wait
  // for a reconnect in progress (RouterOptions::reconnect_wait).
  std::atomic<bool> serving{false};
};

// A shard's error as the router answers it: the code kept, the shard named.
Status from_shard(const Shard& shard, const Status& status) {
  if (status.ok()) return status;
  return Status(status.error_code(), "shard " + shard.name + ": " + status.error_message());
}

bool is_down(const Status& s) {
  return s.error_code() == StatusCode::UNAVAILABLE || s.error_code() == StatusCode::DEADLINE_EXCEEDED;
}

const char* code_name(StatusCode code) {
  switch (code) {
    case StatusCode::OK: return "OK";
    case StatusCode::CANCELLED: return "CANCELLED";
    case StatusCode::INVALID_ARGUMENT: return "INVALID_ARGUMENT";
    case StatusCode::DEADLINE_EXCEEDED: return "DEADLINE_EXCEEDED";
    case StatusCode::NOT_FOUND: return "NOT_FOUND";
    case StatusCode::ALREADY_EXISTS: return "ALREADY_EXISTS";
    case StatusCode::RESOURCE_EXHAUSTED: return "RESOURCE_EXHAUSTED";
    case StatusCode::FAILED_PRECONDITION: return "FAILED_PRECONDITION";
    case StatusCode::INTERNAL: return "INTERNAL";
    case StatusCode::UNAVAILABLE: return "UNAVAILABLE";
    default: return "ERROR";
  }
}

template <class Response>
struct Reply {
  Status status;
  Response response;
};

class RouterService final : public v1::Srd::Service {
 public:
  explicit RouterService(const RouterOptions& options) : options_(options) {
    if (options_.shards.empty()) throw invalid_argument("srd-router needs at least one shard");
    std::set<std::string> seen;
    for (const std::string& name : options_.shards) {
      if (name.empty() || name.find(':') == std::string::npos)
        throw invalid_argument("a shard is host:port, got '" + name + "'");
      if (!seen.insert(name).second) throw invalid_argument("shard '" + name + "' is named twice");
    }
    std::set<std::string> seen_previous;
    for (const std::string& name : options_.previous_shards) {
      if (name.empty() || name.find(':') == std::string::npos)
        throw invalid_argument("a previous shard is host:port, got '" + name + "'");
      if (!seen_previous.insert(name).second) throw invalid_argument("previous shard '" + name + "' is named twice");
    }
    if (options_.max_k < 1 || options_.stream_window < 1) throw invalid_argument("max_k and stream_window must be at least 1");
    grpc::ChannelArguments args;
    args.SetMaxReceiveMessageSize(options_.max_message_bytes);
    args.SetMaxSendMessageSize(options_.max_message_bytes);
    // A restarted shard is reached again within a second, not after gRPC's default backoff (up to 120 s).
    args.SetInt(GRPC_ARG_INITIAL_RECONNECT_BACKOFF_MS, 200);
    args.SetInt(GRPC_ARG_MIN_RECONNECT_BACKOFF_MS, 200);
    args.SetInt(GRPC_ARG_MAX_RECONNECT_BACKOFF_MS, 1000);
    if (options_.shard_tls_ca_file.empty()) {
      if (!options_.shard_tls_cert_file.empty() || !options_.shard_tls_key_file.empty())
        throw invalid_argument("--shard-tls-cert/--shard-tls-key need --shard-tls-ca (the CA that signed the shards' certificates)");
      if (!options_.shard_token_file.empty())
        throw Error(ErrorKind::kFailedPrecondition,
                    "a token is sent to the shards only over TLS: give --shard-tls-ca with --shard-token-file");
    }
    if (options_.shard_tls_cert_file.empty() != options_.shard_tls_key_file.empty())
      throw invalid_argument("mutual TLS to the shards needs both --shard-tls-cert and --shard-tls-key");
    cli::ChannelOptions security;
    security.tls_ca_file = options_.shard_tls_ca_file;
    security.tls_cert_file = options_.shard_tls_cert_file;
    security.tls_key_file = options_.shard_tls_key_file;
    security.token_file = options_.shard_token_file;
    security.token_from_environment = false;
    auto make_shard = [&](const std::string& name) {
      auto shard = std::make_unique<Shard>();
      shard->name = name;
      shard->channel = cli::make_channel(name, security, args);
      shard->stub = v1::Srd::NewStub(shard->channel);
      shard->health = grpc::health::v1::Health::NewStub(shard->channel);
      return shard;
    };
    for (const std::string& name : options_.shards) shards_.push_back(make_shard(name));
    // The previous set's shards: the current ones by name, the others (a shard being removed)
    // with channels of their own. They are not health-checked: a call to one is tried.
    for (const std::string& name : options_.previous_shards) {
      auto same = std::find(options_.shards.begin(), options_.shards.end(), name);
      if (same != options_.shards.end()) {
        previous_.push_back(shards_[same - options_.shards.begin()].get());
      } else {
        leaving_.push_back(make_shard(name));
        leaving_.back()->serving = true;
        previous_.push_back(leaving_.back().get());
      }
    }
  }

  int size() const { return static_cast<int>(shards_.size()); }
  Shard& owner(const std::string& id) { return *shards_[owner_of(options_.shards, id)]; }
  // During a rebalance, the owner of `id` under the previous shards when it is another shard
  // than its owner now; null otherwise (no previous set, or the id does not move).
  Shard* previous_owner(const std::string& id) {
    if (previous_.empty()) return nullptr;
    Shard* before = previous_[owner_of(options_.previous_shards, id)];
    return before == &owner(id) ? nullptr : before;
  }

  // A read of `id` (call(shard, context, first) with first = true for the owner): on its owner,
  // and when that answers NOT_FOUND during a rebalance, on its previous owner (the shape may
  // not have moved yet). `moved_from` is set to the previous owner when that one answered.
  template <class Call>
  Status read_by_id(const grpc::ServerContext* ctx, const std::string& id, Call call, Shard** moved_from = nullptr) {
    Shard& shard = owner(id);
    Status s = on_shard(shard, ctx, options_.read_deadline, [&](grpc::ClientContext* c) { return call(shard, c); });
    Shard* before = s.error_code() == StatusCode::NOT_FOUND ? previous_owner(id) : nullptr;
    if (!before) return s;
    const Status second =
        on_shard(*before, ctx, options_.read_deadline, [&](grpc::ClientContext* c) { return call(*before, c); });
    if (second.error_code() == StatusCode::NOT_FOUND) return s;  // on neither: the owner's answer
    if (second.ok() && moved_from) *moved_from = before;
    return second;
  }

  // One call to `shard`: first a reconnect in progress is awaited (await_reconnect), then
  // `call(context)`; an UNAVAILABLE answer marks the shard down until its next health check.
  template <class Call>
  Status on_shard(Shard& shard, const grpc::ServerContext* ctx, std::chrono::milliseconds limit, Call call) {
    auto c = shard_context(ctx, limit);
    await_reconnect({&shard}, c->deadline());
    Status s = call(c.get());
    noticed(shard, s);
    return from_shard(shard, s);
  }

  // True when every shard answers SERVING now (one Check each, in parallel). The checks wait for
  // a channel that is reconnecting (wait_for_ready, 1 s at most), so a restarted shard is seen
  // SERVING as soon as it is reached again, and only then do calls go to it without delay.
  bool check_health() {
    auto replies = scatter<grpc::health::v1::HealthCheckResponse>(
        nullptr, std::chrono::milliseconds(1000),
        [&](int i, grpc::ClientContext* c, auto* out, auto done) {
          static const grpc::health::v1::HealthCheckRequest request;
          c->set_wait_for_ready(true);
          shards_[i]->health->async()->Check(c, &request, out, std::move(done));
        },
        /*await=*/false);
    bool all = true;
    for (int i = 0; i < size(); ++i) {
      const bool up = replies[i].status.ok() &&
                      replies[i].response.status() == grpc::health::v1::HealthCheckResponse::SERVING;
      shards_[i]->serving = up;
      all = all && up;
    }
    return all;
  }

  Status Ingest(grpc::ServerContext* ctx, const v1::IngestRequest* request, v1::IngestResponse* response) override {
    return logged("Ingest", request->id(), [&] {
      Shard& shard = owner(request->id());
      return on_shard(shard, ctx, options_.write_deadline,
                      [&](grpc::ClientContext* c) { return shard.stub->Ingest(c, *request, response); });
    });
  }

  Status Get(grpc::ServerContext* ctx, const v1::GetRequest* request, v1::GetResponse* response) override {
    return logged("Get", request->id(), [&] {
      return read_by_id(ctx, request->id(), [&](Shard& shard, grpc::ClientContext* c) {
        response->Clear();
        return shard.stub->Get(c, *request, response);
      });
    });
  }

  // On the owner; during a rebalance also on the previous owner (a copy may be on both while it
  // moves). OK when either held it.
  Status Delete(grpc::ServerContext* ctx, const v1::DeleteRequest* request, v1::DeleteResponse* response) override {
    return logged("Delete", request->id(), [&] {
      Shard& shard = owner(request->id());
      const Status s = on_shard(shard, ctx, options_.write_deadline,
                                [&](grpc::ClientContext* c) { return shard.stub->Delete(c, *request, response); });
      Shard* before = previous_owner(request->id());
      if (!before || !(s.ok() || s.error_code() == StatusCode::NOT_FOUND)) return s;
      v1::DeleteResponse there;
      const Status second = on_shard(*before, ctx, options_.write_deadline,
                                     [&](grpc::ClientContext* c) { return before->stub->Delete(c, *request, &there); });
      if (second.ok()) {
        response->set_deleted(true);
        return second;
      }
      return second.error_code() == StatusCode::NOT_FOUND ? s : second;
    });
  }

  // A stored shape's records as stored (srd rebalance reads them from the shards directly;
  // through the router they come from the owner, or its previous owner during a move).
  Status Export(grpc::ServerContext* ctx, const v1::ExportRequest* request, v1::ExportResponse* response) override {
    return logged("Export", request->id(), [&] {
      return read_by_id(ctx, request->id(), [&](Shard& shard, grpc::ClientContext* c) {
        response->Clear();
        return shard.stub->Export(c, *request, response);
      });
    });
  }

  Status Import(grpc::ServerContext* ctx, const v1::ImportRequest* request, v1::ImportResponse* response) override {
    const std::string& id = request->record().summary().id();
    return logged("Import", id, [&] {
      Shard& shard = owner(id);
      return on_shard(shard, ctx, options_.write_deadline,
                      [&](grpc::ClientContext* c) { return shard.stub->Import(c, *request, response); });
    });
  }

  // Every shard's page from the same token (the last id shown: a shard lists the ids after it,
  // whether it holds that id or not), merged in id order; more remain when any shard had more.
  Status List(grpc::ServerContext* ctx, const v1::ListRequest* request, v1::ListResponse* response) override {
    return logged("List", request->page_token(), [&] {
      if (request->page_size() < 0) return Status(StatusCode::INVALID_ARGUMENT, "page_size must not be negative");
      const int wanted = request->page_size() == 0 ? 100 : std::min(request->page_size(), 1000);
      v1::ListRequest page = *request;
      page.set_page_size(wanted);
      auto replies = scatter<v1::ListResponse>(ctx, options_.read_deadline, [&](int i, auto* c, auto* out, auto done) {
        shards_[i]->stub->async()->List(c, &page, out, std::move(done));
      });
      std::vector<v1::ShapeSummary*> all;
      bool more = false;
      int64_t total = 0;
      for (int i = 0; i < size(); ++i) {
        if (!replies[i].status.ok()) return from_shard(*shards_[i], replies[i].status);
        total += replies[i].response.total();
        more = more || !replies[i].response.next_page_token().empty();
        for (auto& s : *replies[i].response.mutable_shapes()) all.push_back(&s);
      }
      std::sort(all.begin(), all.end(), [](const auto* a, const auto* b) { return a->id() < b->id(); });
      // During a rebalance a moving shape may be on two shards at once: listed once.
      all.erase(std::unique(all.begin(), all.end(), [](const auto* a, const auto* b) { return a->id() == b->id(); }),
                all.end());
      if (static_cast<int>(all.size()) > wanted) {
        more = true;
        all.resize(wanted);
      }
      for (auto* s : all) *response->add_shapes() = std::move(*s);
      if (more && response->shapes_size() > 0)
        response->set_next_page_token(response->shapes(response->shapes_size() - 1).id());
      response->set_total(total);
      return Status::OK;
    });
  }

  // The shards' counts summed and histograms added bucket by bucket (same bounds on every
  // srd-server); the feature parameters are the first shard's, and differing ones are an error.
  Status Stats(grpc::ServerContext* ctx, const v1::StatsRequest* request, v1::StatsResponse* response) override {
    return logged("Stats", "", [&] {
      auto replies = scatter<v1::StatsResponse>(ctx, options_.read_deadline, [&](int i, auto* c, auto* out, auto done) {
        shards_[i]->stub->async()->Stats(c, request, out, std::move(done));
      });
      std::map<std::string, v1::MethodStats> methods;
      for (int i = 0; i < size(); ++i) {
        if (!replies[i].status.ok()) return from_shard(*shards_[i], replies[i].status);
        const v1::StatsResponse& r = replies[i].response;
        if (i == 0) *response->mutable_parameters() = r.parameters();
        else if (r.parameters().SerializeAsString() != response->parameters().SerializeAsString())
          return Status(StatusCode::FAILED_PRECONDITION, "shard " + shards_[i]->name + " has other feature parameters than " +
                                                             shards_[0]->name);
        response->set_stored_shapes(response->stored_shapes() + r.stored_shapes());
        response->set_ingest_in_flight(response->ingest_in_flight() + r.ingest_in_flight());
        response->set_ingest_workers(response->ingest_workers() + r.ingest_workers());
        for (const v1::MethodStats& m : r.methods()) {
          auto [it, fresh] = methods.try_emplace(m.method(), m);
          if (fresh) continue;
          v1::MethodStats& sum = it->second;
          if (sum.bucket_count_size() != m.bucket_count_size())
            return Status(StatusCode::INTERNAL, "shard " + shards_[i]->name + " has other latency buckets");
          sum.set_count(sum.count() + m.count());
          sum.set_errors(sum.errors() + m.errors());
          sum.set_total_ms(sum.total_ms() + m.total_ms());
          for (int b = 0; b < m.bucket_count_size(); ++b) sum.set_bucket_count(b, sum.bucket_count(b) + m.bucket_count(b));
        }
      }
      for (auto& [name, m] : methods) *response->add_methods() = std::move(m);
      return Status::OK;
    });
  }

  // Runs on one shard: the source's owner (or the target's, or the first shard for two inline
  // meshes). A side stored on another shard travels as its owner's features (ShapeRef.features);
  // a dense Match needs the dense data, which never leaves its shard, so both sides must then
  // live on one shard (FAILED_PRECONDITION otherwise), and so must the consensus_ids.
  Status Match(grpc::ServerContext* ctx, const v1::MatchRequest* request, v1::MatchResponse* response) override {
    const std::string name = ref_name(request->source()) + "->" + ref_name(request->target());
    return logged("Match", name, [&]() -> Status {
      const std::string& anchor = request->source().has_id() ? request->source().id() : request->target().id();
      const int home = request->source().has_id() || request->target().has_id() ? owner_of(options_.shards, anchor) : 0;
      v1::MatchRequest forwarded = *request;
      for (const std::string& id : request->consensus_ids()) {
        if ((request->source().has_id() && id == request->source().id()) ||
            (request->target().has_id() && id == request->target().id()))
          return Status(StatusCode::INVALID_ARGUMENT, "consensus_ids must not name the source or the target ('" + id + "')");
        if (owner_of(options_.shards, id) != home)
          return Status(StatusCode::FAILED_PRECONDITION,
                        "consensus shape '" + id + "' is on shard " + owner(id).name + ", the match runs on " +
                            shards_[home]->name + ": srd-router does not yet send consensus shapes across shards");
      }
      for (v1::ShapeRef* ref : {forwarded.mutable_source(), forwarded.mutable_target()}) {
        if (!ref->has_id() || owner_of(options_.shards, ref->id()) == home) continue;
        if (request->dense())
          return Status(StatusCode::FAILED_PRECONDITION,
                        "a dense Match needs both shapes on one shard (their dense data stays there): '" + ref->id() +
                            "' is on " + owner(ref->id()).name + ", '" + anchor + "' on " + shards_[home]->name);
        const std::string id = ref->id();
        v1::ShapeFeatures features;
        if (Status s = fetch_features(ctx, id, features); !s.ok()) return s;
        *ref->mutable_features() = std::move(features);
      }
      Shard& shard = *shards_[home];
      const Status s = on_shard(shard, ctx, options_.read_deadline,
                                [&](grpc::ClientContext* c) { return shard.stub->Match(c, forwarded, response); });
      if (s.error_code() != StatusCode::NOT_FOUND || previous_.empty()) return s;
      return match_during_move(ctx, *request, home, response);
    });
  }

  // Exact scatter-gather in three phases (docs/design.md §6.2): one server's Retrieve run over
  // the shards' stores. One srd-server ranks every compatible shape by its retrieval distance
  // expanded with the query's E = query_expansion nearest stored shapes, then reranks in batches
  // of rerank_batch in that order until rerank_decided (or exactly `rerank` of them), at most
  // max_rerank, and answers the first k in handedness order. Here:
  //  1. NEIGHBOURS: each shard's E nearest by raw distance, with their vectors; the global E
  //     nearest by (distance, id) are among them, so the router has one server's neighbours.
  //  2. CANDIDATES: each shard's first R = min(rerank or max_rerank, max_rerank, considered) by
  //     the distance expanded with those E vectors (exactly one server's numbers); the global
  //     first R by (distance, id) are in their union.
  //  3. RERANK: the router runs one server's batched loop over that global order, asking each
  //     batch's owners to match their candidates (the scores of a pair do not depend on the
  //     shard), and orders the reranked ones by core handedness_order (group; fused score, or for the
  //     rest the margin; then this order: distance, id).
  // A stored query is sent by id to its owner (which leaves it out, as one server does) and as
  // its features to the others; an inline mesh goes to every shard. A shard that does not answer
  // a phase in time is left out of the later ones and named in missing_shards: the answer is the
  // exact one over the shards that answered.
  Status Retrieve(grpc::ServerContext* ctx, const v1::RetrieveRequest* request, v1::RetrieveResponse* response) override {
    return logged("Retrieve", ref_name(request->query()), [&]() -> Status {
      if (request->k() < 1 || request->k() > options_.max_k)
        return Status(StatusCode::INVALID_ARGUMENT, "k must be in [1, " + std::to_string(options_.max_k) + "], got " +
                                                        std::to_string(request->k()));
      if (request->rerank() < 0) return Status(StatusCode::INVALID_ARGUMENT, "rerank must not be negative");
      if (request->stage() != v1::RETRIEVE_STAGE_FULL || request->expansion_vectors_size() > 0 ||
          request->rerank_ids_size() > 0 || request->rerank_distances_size() > 0)
        return Status(StatusCode::INVALID_ARGUMENT, "srd-router answers whole Retrieves: stage, expansion_vectors, "
                                                    "rerank_ids and rerank_distances are for its shards");
      Chirality chirality;
      switch (request->chirality()) {
        case v1::CHIRALITY_SAME: chirality = Chirality::kSame; break;
        case v1::CHIRALITY_MIRROR: chirality = Chirality::kMirror; break;
        case v1::CHIRALITY_ANY: chirality = Chirality::kAny; break;
        default: return Status(StatusCode::INVALID_ARGUMENT, "unknown chirality " + std::to_string(request->chirality()));
      }
      return RetrieveCall(*this, ctx, *request, chirality, *response).run();
    });
  }

  // Items go to their owners as unary Ingests, at most stream_window in flight per shard (a
  // full shard stops the reading, so back-pressure reaches the client); answers are written in
  // completion order, each with its own status (UNAVAILABLE for an item whose shard is down).
  Status IngestStream(grpc::ServerContext* ctx,
                      grpc::ServerReaderWriter<v1::IngestStreamResponse, v1::IngestRequest>* stream) override {
    const auto start = Clock::now();
    std::mutex mutex;
    std::condition_variable changed;
    std::deque<v1::IngestStreamResponse> answers;
    std::vector<int> in_flight(size(), 0);
    int total_in_flight = 0, stored = 0, failed = 0;
    bool read_done = false;
    std::thread writer([&] {
      bool broken = false;
      for (;;) {
        v1::IngestStreamResponse answer;
        {
          std::unique_lock lock(mutex);
          changed.wait(lock, [&] { return !answers.empty() || (read_done && total_in_flight == 0); });
          if (answers.empty()) return;
          answer = std::move(answers.front());
          answers.pop_front();
        }
        if (!broken && !stream->Write(answer)) broken = true;  // the client is gone: answers dropped
      }
    });
    struct Call {
      grpc::ClientContext context;
      v1::IngestRequest request;
      v1::IngestResponse response;
    };
    uint64_t sequence = 0;
    v1::IngestRequest request;
    while (stream->Read(&request)) {
      const int i = owner_of(options_.shards, request.id());
      {
        std::unique_lock lock(mutex);
        changed.wait(lock, [&] { return in_flight[i] < options_.stream_window; });
        ++in_flight[i];
        ++total_in_flight;
      }
      auto call = [] {  // its response is parsed on gRPC's thread: built unrecorded, as in scatter
        SrdTsanIgnoreScope ignore;
        return std::make_shared<Call>();
      }();
      call->request = std::move(request);
      request.Clear();
      call->context.set_deadline(deadline(ctx, options_.write_deadline));
      await_reconnect({shards_[i].get()}, call->context.deadline());
      shards_[i]->stub->async()->Ingest(
          &call->context, &call->request, &call->response, ordered_completion([&, call, i, seq = sequence++](Status status) {
            v1::IngestStreamResponse answer;
            answer.set_sequence(seq);
            answer.set_id(call->request.id());
            noticed(*shards_[i], status);
            status = from_shard(*shards_[i], status);
            answer.set_code(status.error_code());
            answer.set_message(status.error_message());
            if (status.ok()) *answer.mutable_result() = std::move(call->response);
            std::lock_guard lock(mutex);
            (status.ok() ? stored : failed) += 1;
            --in_flight[i];
            --total_in_flight;
            answers.push_back(std::move(answer));
            changed.notify_all();
          }));
    }
    {
      std::lock_guard lock(mutex);
      read_done = true;
      changed.notify_all();
    }
    writer.join();
    log("IngestStream", "", Status::OK, ms_since(start),
        " items=" + std::to_string(sequence) + " ok=" + std::to_string(stored) + " failed=" + std::to_string(failed));
    return Status::OK;
  }

 private:
  // One Retrieve through the router, its three phases as steps (docs/design.md §6.2; the
  // comment above Retrieve): the shards' requests, which shards are still live, and what each
  // phase hands the next.
  class RetrieveCall {
   public:
    RetrieveCall(RouterService& router, grpc::ServerContext* ctx, const v1::RetrieveRequest& request, Chirality chirality,
                 v1::RetrieveResponse& response)
        : router_(router), ctx_(ctx), request_(request), chirality_(chirality), response_(response),
          requests_(router.size(), request), live_(router.size(), true) {}

    Status run() {
      if (Status s = send_query(); !s.ok()) return s;
      Replies first;
      if (Status s = neighbours(first); !s.ok()) return s;
      std::vector<const v1::RetrieveHit*> nearest;
      int max_rerank = 0;
      if (Status s = collection_nearest(first, nearest, max_rerank); !s.ok()) return s;
      const int limit = std::min({request_.rerank() > 0 ? request_.rerank() : max_rerank, max_rerank,
                                  considered_incompatible(first).first});
      Replies second;
      std::vector<Candidate> candidates;
      if (collection_.method != CollectionRerank::kNone) {
        // The collection re-rank (docs/design.md §6.10): `nearest` is the collection's pool, which
        // the router re-ranks as one server; the rest of the candidates come by raw distance.
        if (Status s = candidates_by_expanded_distance({}, limit, second, candidates); !s.ok()) return s;
        rerank_by_collection(nearest, candidates, limit);
      } else if (Status s = candidates_by_expanded_distance(nearest, limit, second, candidates); !s.ok()) {
        return s;
      }
      const auto [considered, incompatible] = considered_incompatible(limit > 0 ? second : first);
      int reranked = 0;
      if (Status s = rerank(candidates, std::min<int>(limit, candidates.size()), reranked); !s.ok()) return s;
      response_.set_partial(response_.missing_shards_size() > 0);
      response_.set_considered(considered);
      response_.set_incompatible(incompatible);
      response_.set_reranked(reranked);
      return Status::OK;
    }

   private:
    using Replies = std::vector<Reply<v1::RetrieveResponse>>;
    struct Candidate {
      const v1::RetrieveHit* hit;
      int shard;
      double distance;  // one server's: the (expanded or collection re-ranked) prefilter distance
    };

    int size() const { return router_.size(); }

    // A stored query is sent by id to its owner and as its features to the others (with its id
    // to leave out: during a rebalance its previous owner may still hold it).
    Status send_query() {
      query_id_ = request_.query().has_features() ? request_.exclude_id() : std::string();
      if (!request_.query().has_id()) return Status::OK;
      query_id_ = request_.query().id();
      v1::ShapeFeatures features;
      bool moving = false;  // (rebalance) the query is still on its previous owner only
      if (Status s = router_.fetch_features(ctx_, query_id_, features, &moving); !s.ok()) return s;
      const int home = moving ? -1 : owner_of(router_.options_.shards, query_id_);  // -1: inline to every shard
      for (int i = 0; i < size(); ++i)
        if (i != home) {
          *requests_[i].mutable_query()->mutable_features() = features;
          requests_[i].set_exclude_id(query_id_);  // (rebalance) its previous owner leaves it out too
        }
      return Status::OK;
    }

    // One phase: `prepare(i, request)` sets shard i's request, and every asked shard's answer is
    // checked; a shard that is down or late leaves the answer (missing_shards).
    template <class Prepare>
    Status phase(Prepare prepare, const std::vector<bool>& asked, Replies& replies) {
      for (int i = 0; i < size(); ++i)
        if (asked[i]) prepare(i, requests_[i]);
      replies = router_.scatter<v1::RetrieveResponse>(
          ctx_, router_.options_.read_deadline, [&](int i, auto* c, auto* out, auto done) {
            if (!asked[i]) return done(Status::OK);
            router_.shards_[i]->stub->async()->Retrieve(c, &requests_[i], out, std::move(done));
          });
      for (int i = 0; i < size(); ++i) {
        if (!asked[i]) continue;
        const Status& s = replies[i].status;
        if (is_down(s)) {
          live_[i] = false;
          response_.add_missing_shards(router_.shards_[i]->name);
        } else if (!s.ok()) {
          return from_shard(*router_.shards_[i], s);
        }
      }
      if (std::none_of(live_.begin(), live_.end(), [](bool b) { return b; }))
        return Status(StatusCode::UNAVAILABLE, "no shard answered (" + replies[0].status.error_message() + ")");
      return Status::OK;
    }

    std::pair<int, int> considered_incompatible(const Replies& replies) const {
      int considered = 0, incompatible = 0;
      for (int i = 0; i < size(); ++i)
        if (live_[i]) considered += replies[i].response.considered(), incompatible += replies[i].response.incompatible();
      return {considered, incompatible};
    }

    // 1. Every live shard's NEIGHBOURS. An inline mesh goes to one shard first, whose reply
    // carries the features computed from it: the others and the later phases get those (one
    // feature computation, not one per shard and phase).
    Status neighbours(Replies& first) {
      auto neighbours_stage = [](int, v1::RetrieveRequest& r) { r.set_stage(v1::RETRIEVE_STAGE_NEIGHBOURS); };
      first.assign(size(), {});
      std::vector<bool> rest = live_;
      if (request_.query().has_mesh()) {
        for (int h = 0; h < size(); ++h) {
          if (!live_[h]) continue;
          std::vector<bool> one(size(), false);
          one[h] = true;
          Replies replies;
          const Status status = phase(neighbours_stage, one, replies);
          rest[h] = false;
          if (!status.ok()) return status;
          if (!live_[h]) continue;  // down: the next shard
          first[h] = std::move(replies[h]);
          for (int i = 0; i < size(); ++i) *requests_[i].mutable_query()->mutable_features() = first[h].response.query_features();
          first[h].response.clear_query_features();
          break;
        }
        for (int i = 0; i < size(); ++i) rest[i] = rest[i] && live_[i];
      }
      if (std::none_of(rest.begin(), rest.end(), [](bool b) { return b; })) return Status::OK;
      Replies replies;
      if (Status s = phase(neighbours_stage, rest, replies); !s.ok()) return s;
      for (int i = 0; i < size(); ++i)
        if (rest[i]) first[i] = std::move(replies[i]);
      return Status::OK;
    }

    // The collection's E nearest by (raw distance, id) from the shards' NEIGHBOURS, and the
    // shards' common max_rerank (shards that differ in it or in E: FAILED_PRECONDITION).
    Status collection_nearest(const Replies& first, std::vector<const v1::RetrieveHit*>& nearest, int& max_rerank) {
      int expansion = -1;
      max_rerank = -1;
      std::set<std::string> seen;  // (rebalance) a shape on two shards while it moves counts once
      const v1::CollectionRerank* collection = nullptr;
      for (int i = 0; i < size(); ++i) {
        if (!live_[i]) continue;
        const v1::RetrieveResponse& r = first[i].response;
        if (expansion < 0) expansion = r.query_expansion(), max_rerank = r.max_rerank(), collection = &r.collection_rerank();
        if (canonical_bytes(r.collection_rerank()) != canonical_bytes(*collection))
          return Status(StatusCode::FAILED_PRECONDITION, "the shards differ in their collection re-rank (shard " +
                                                             router_.shards_[i]->name +
                                                             "): one server's answer is not defined");
        if (r.query_expansion() != expansion || r.max_rerank() != max_rerank)
          return Status(StatusCode::FAILED_PRECONDITION,
                        "the shards differ in query expansion or max_rerank (shard " + router_.shards_[i]->name + ": " +
                            std::to_string(r.query_expansion()) + ", " + std::to_string(r.max_rerank()) + "; another: " +
                            std::to_string(expansion) + ", " + std::to_string(max_rerank) +
                            "): one server's answer is not defined");
        for (const v1::RetrieveHit& h : r.hits())
          if (h.id() != query_id_ && seen.insert(h.id()).second) {  // (rebalance) dedupe
            nearest.push_back(&h);
            nearest_shard_[&h] = i;
          }
      }
      if (collection && (collection->method() < 0 || collection->method() > 3))
        return Status(StatusCode::FAILED_PRECONDITION,
                      "a shard names an unknown collection re-rank " + std::to_string(collection->method()));
      if (collection) {
        collection_ = from_proto(*collection);
        if (collection_.method != CollectionRerank::kNone) expansion = collection_.pool;  // the pool, not E
      }
      std::sort(nearest.begin(), nearest.end(), [](const v1::RetrieveHit* a, const v1::RetrieveHit* b) {
        return a->retrieval_distance() != b->retrieval_distance() ? a->retrieval_distance() < b->retrieval_distance()
                                                                  : a->id() < b->id();
      });
      if (static_cast<int>(nearest.size()) > expansion) nearest.resize(expansion);
      return Status::OK;
    }

    // 2. Each live shard's first `limit` by the distance expanded with `nearest`, merged in
    // (expanded distance, id) order. `second` keeps the hits `candidates` point into.
    Status candidates_by_expanded_distance(const std::vector<const v1::RetrieveHit*>& nearest, int limit, Replies& second,
                                           std::vector<Candidate>& candidates) {
      if (limit <= 0) return Status::OK;
      const Status status = phase(
          [&](int, v1::RetrieveRequest& r) {
            r.set_stage(v1::RETRIEVE_STAGE_CANDIDATES);
            r.set_k(limit);
            r.set_rerank(0);
            for (const v1::RetrieveHit* h : nearest) r.add_expansion_vectors()->mutable_values()->CopyFrom(h->retrieval_vector());
          },
          live_, second);
      if (!status.ok()) return status;
      std::set<std::string> seen;  // (rebalance) a shape on two shards while it moves counts once
      for (int i = 0; i < size(); ++i)
        if (live_[i])
          for (const v1::RetrieveHit& h : second[i].response.hits())
            if (h.id() != query_id_ && seen.insert(h.id()).second)  // (rebalance) dedupe
              candidates.push_back({&h, i, h.prefilter_distance()});
      sort_candidates(candidates);
      return Status::OK;
    }

    static void sort_candidates(std::vector<Candidate>& candidates) {
      std::sort(candidates.begin(), candidates.end(), [](const Candidate& a, const Candidate& b) {
        return a.distance != b.distance ? a.distance < b.distance : a.hit->id() < b.hit->id();
      });
    }

    // The collection re-rank of one server over the collection's pool `nearest` (NEIGHBOURS:
    // the first pool by raw distance, then id, with their vectors): core
    // collection_reranked_distances on the same distances; every other candidate (CANDIDATES,
    // by raw distance) after the pool, as one server places it. The pool joins the candidates.
    void rerank_by_collection(const std::vector<const v1::RetrieveHit*>& nearest, std::vector<Candidate>& candidates,
                              int limit) {
      std::vector<double> raw;
      std::vector<std::vector<float>> vectors;
      for (const v1::RetrieveHit* h : nearest)
        raw.push_back(h->retrieval_distance()), vectors.emplace_back(h->retrieval_vector().begin(), h->retrieval_vector().end());
      std::vector<const std::vector<float>*> pointers;
      for (const std::vector<float>& v : vectors) pointers.push_back(&v);
      const std::vector<double> pool = collection_reranked_distances(raw, pointers, collection_);
      const double top = pool.empty() ? 0.0 : *std::max_element(pool.begin(), pool.end());
      std::map<std::string, double> in_pool;
      for (size_t i = 0; i < nearest.size(); ++i) in_pool[nearest[i]->id()] = pool[i];
      std::vector<Candidate> out;
      for (size_t i = 0; i < nearest.size(); ++i) out.push_back({nearest[i], nearest_shard_.at(nearest[i]), pool[i]});
      for (const Candidate& c : candidates)
        if (!in_pool.count(c.hit->id())) out.push_back({c.hit, c.shard, top + 1 + c.hit->retrieval_distance()});
      sort_candidates(out);
      if (static_cast<int>(out.size()) > limit) out.resize(limit);
      candidates = std::move(out);
    }

    // 3. One server's rerank loop over the first `total` candidates, each batch matched by its
    // candidates' shards, then the answer in handedness order.
    Status rerank(const std::vector<Candidate>& candidates, int total, int& reranked) {
      for (int i = 0; i < size(); ++i) {
        requests_[i].set_stage(v1::RETRIEVE_STAGE_RERANK);
        requests_[i].set_k(request_.k());
      }
      std::vector<v1::RetrieveHit> done;
      std::vector<bool> mirrored;
      std::vector<double> fused, margin;
      reranked = 0;
      while (reranked < total) {
        // One server's batches (core rerank_batch), so the count reranked is one server's too.
        const int batch = request_.rerank() > 0 ? total - reranked
                                                : rerank_batch(mirrored, fused, request_.k(), chirality_,
                                                               candidates[reranked].distance, total - reranked);
        std::vector<bool> asked(size(), false);
        for (int i = 0; i < size(); ++i) requests_[i].clear_rerank_ids(), requests_[i].clear_rerank_distances();
        for (int p = reranked; p < reranked + batch; ++p) {
          const int shard = candidates[p].shard;
          if (!live_[shard]) continue;
          asked[shard] = true;
          requests_[shard].add_rerank_ids(candidates[p].hit->id());
          if (collection_.method != CollectionRerank::kNone) requests_[shard].add_rerank_distances(candidates[p].distance);
        }
        Replies replies;
        if (Status s = phase([](int, v1::RetrieveRequest&) {}, asked, replies); !s.ok()) return s;
        for (int p = reranked; p < reranked + batch; ++p) {  // in rerank order; a left-out one has no hit
          const int shard = candidates[p].shard;
          if (!live_[shard]) continue;
          for (v1::RetrieveHit& h : *replies[shard].response.mutable_hits())
            if (h.id() == candidates[p].hit->id()) {
              mirrored.push_back(h.mirrored());
              fused.push_back(h.score());
              margin.push_back(h.has_chirality_margin() ? h.chirality_margin() : std::nan(""));
              done.push_back(std::move(h));
              break;
            }
        }
        reranked += batch;
        if (request_.rerank() > 0) continue;  // an explicit count: rerank that many
        if (reranked >= total ||
            rerank_decided(mirrored, fused, request_.k(), chirality_, candidates[reranked].distance))
          break;
      }
      const std::vector<int> order = handedness_order(mirrored, fused, margin, chirality_);
      for (int i = 0; i < std::min<int>(request_.k(), done.size()); ++i) *response_.add_hits() = std::move(done[order[i]]);
      return Status::OK;
    }

    RouterService& router_;
    grpc::ServerContext* ctx_;
    const v1::RetrieveRequest& request_;
    const Chirality chirality_;
    v1::RetrieveResponse& response_;
    std::vector<v1::RetrieveRequest> requests_;  // shard i's, changed by each phase
    std::vector<bool> live_;                     // shards that have answered every phase so far
    std::string query_id_;                       // the stored query, left out of every answer
    CollectionRerankOptions collection_;         // the shards' (NEIGHBOURS), the same on each
    std::map<const v1::RetrieveHit*, int> nearest_shard_;  // NEIGHBOURS hits: their shard
  };

  static std::string ref_name(const v1::ShapeRef& ref) { return ref.has_id() ? ref.id() : "<mesh>"; }

  std::chrono::system_clock::time_point deadline(const grpc::ServerContext* ctx, std::chrono::milliseconds limit) const {
    const auto mine = std::chrono::system_clock::now() + limit;
    return ctx ? std::min(mine, ctx->deadline()) : mine;
  }

  std::unique_ptr<grpc::ClientContext> shard_context(const grpc::ServerContext* ctx, std::chrono::milliseconds limit) const {
    auto c = std::make_unique<grpc::ClientContext>();
    c->set_deadline(deadline(ctx, limit));
    return c;
  }

  // One call per shard in parallel (start(i, context, response, done) begins shard i's); waits
  // for every answer, each within its deadline. With `await`, reconnects in progress are awaited
  // first and UNAVAILABLE answers mark their shards down (the health check does neither).
  template <class Response, class Start>
  std::vector<Reply<Response>> scatter(const grpc::ServerContext* ctx, std::chrono::milliseconds limit, Start start,
                                       bool await = true) {
    // gRPC parses each answer into its reply on a completion thread before any srd code runs
    // there: built unrecorded (server/tsan_annotations.hpp); the callbacks are ordered after this.
    std::vector<Reply<Response>> replies = [&] {
      SrdTsanIgnoreScope ignore;
      return std::vector<Reply<Response>>(size());
    }();
    std::vector<std::unique_ptr<grpc::ClientContext>> contexts;
    for (int i = 0; i < size(); ++i) contexts.push_back(shard_context(ctx, limit));
    if (await) {
      std::vector<Shard*> all;
      for (auto& shard : shards_) all.push_back(shard.get());
      await_reconnect(all, contexts[0]->deadline());
    }
    std::mutex mutex;
    std::condition_variable done;
    int left = size();
    for (int i = 0; i < size(); ++i) {
      start(i, contexts[i].get(), &replies[i].response, ordered_completion([&, i](Status s) {
              std::lock_guard lock(mutex);
              replies[i].status = std::move(s);
              if (--left == 0) done.notify_all();
            }));
    }
    std::unique_lock lock(mutex);
    done.wait(lock, [&] { return left == 0; });
    if (await)
      for (int i = 0; i < size(); ++i) noticed(*shards_[i], replies[i].status);
    return replies;
  }

  // The shards of `which` that the router believes SERVING but whose channel is not connected (a
  // reconnect after a restart: gRPC would fail a call at once while its backoff runs) are waited
  // for, in parallel, reconnect_wait at most and never past `until`. A shard believed down is not
  // waited for: its calls fail fast (UNAVAILABLE) until a health check sees it SERVING again.
  void await_reconnect(const std::vector<Shard*>& which, std::chrono::system_clock::time_point until) {
    const auto limit = std::min(until, std::chrono::system_clock::now() + options_.reconnect_wait);
    std::vector<std::thread> waits;
    for (Shard* shard : which) {
      if (!shard->serving || shard->channel->GetState(/*try_to_connect=*/true) == GRPC_CHANNEL_READY) continue;
      waits.emplace_back([shard, limit] { shard->channel->WaitForConnected(limit); });
    }
    for (std::thread& t : waits) t.join();
  }

  // An UNAVAILABLE answer (the connection refused or lost) marks the shard down until the next
  // health check, so the calls after it fail fast instead of each awaiting a reconnect.
  static void noticed(Shard& shard, const Status& status) {
    if (status.error_code() == StatusCode::UNAVAILABLE) shard.serving = false;
  }

  // A Match whose shard answered NOT_FOUND during a rebalance (a side not moved yet, or moved
  // while the other was not). Not dense: every stored side travels as its features (from its
  // owner or its previous owner) to the match's shard. Dense (the dense data stays on its
  // shard): run where the previous set places both sides, when that is one shard.
  Status match_during_move(const grpc::ServerContext* ctx, const v1::MatchRequest& request, int home,
                           v1::MatchResponse* response) {
    v1::MatchRequest forwarded = request;
    Shard* shard = shards_[home].get();
    if (request.dense()) {
      std::set<Shard*> before;
      for (const v1::ShapeRef& ref : {request.source(), request.target()})
        if (ref.has_id()) before.insert(previous_[owner_of(options_.previous_shards, ref.id())]);
      if (before.size() != 1)
        return Status(StatusCode::FAILED_PRECONDITION, "a dense Match during a rebalance needs both shapes on one shard "
                                                       "of the previous set");
      shard = *before.begin();
    } else {
      for (v1::ShapeRef* ref : {forwarded.mutable_source(), forwarded.mutable_target()}) {
        if (!ref->has_id()) continue;
        v1::ShapeFeatures features;
        if (Status s = fetch_features(ctx, ref->id(), features); !s.ok()) return s;
        *ref->mutable_features() = std::move(features);
      }
    }
    response->Clear();
    return on_shard(*shard, ctx, options_.read_deadline,
                    [&](grpc::ClientContext* c) { return shard->stub->Match(c, forwarded, response); });
  }

  // A stored shape's features from its owner (Get with include_features), or during a
  // rebalance from its previous owner when the owner lacks it (then `moving` is set true).
  Status fetch_features(const grpc::ServerContext* ctx, const std::string& id, v1::ShapeFeatures& out,
                        bool* moving = nullptr) {
    v1::GetRequest get;
    get.set_id(id);
    get.set_include_features(true);
    v1::GetResponse got;
    Shard* moved_from = nullptr;
    const Status s = read_by_id(ctx, id, [&](Shard& shard, grpc::ClientContext* c) {
      got.Clear();
      return shard.stub->Get(c, get, &got);
    }, &moved_from);
    if (moving) *moving = moved_from != nullptr;
    if (!s.ok()) return Status(s.error_code(), "'" + id + "' from its shard: " + s.error_message());
    if (!got.record().summary().parameters_match())
      return Status(StatusCode::FAILED_PRECONDITION, "'" + id + "' was computed with other feature parameters");
    out = std::move(*got.mutable_record()->mutable_features());
    return Status::OK;
  }

  template <class Work>
  Status logged(const char* method, const std::string& id, Work&& work) {
    const auto start = Clock::now();
    Status status;
    try {
      status = work();
    } catch (const std::exception& e) {
      status = Status(StatusCode::INTERNAL, std::string("internal error: ") + e.what());
    }
    log(method, id, status, ms_since(start));
    return status;
  }

  void log(const char* method, const std::string& id, const Status& status, double ms, const std::string& extra = {}) {
    if (!options_.log_requests) return;
    std::fprintf(stderr, "srd-router: %s id=%s status=%s ms=%.2f%s%s\n", method, id.c_str(), code_name(status.error_code()),
                 ms, extra.c_str(), status.ok() ? "" : (" error=\"" + status.error_message() + "\"").c_str());
  }

  const RouterOptions& options_;
  std::vector<std::unique_ptr<Shard>> shards_;
  // During a rebalance: the previous set in options_.previous_shards' order (pointers into
  // shards_, or into leaving_ for a shard not in the current set).
  std::vector<Shard*> previous_;
  std::vector<std::unique_ptr<Shard>> leaving_;
};

}  // namespace

struct Router::Impl {
  explicit Impl(RouterOptions o) : options(std::move(o)), service(options) {
    grpc::EnableDefaultHealthCheckService(true);
    grpc::reflection::InitProtoReflectionServerBuilderPlugin();
    grpc::ServerBuilder builder;
    ServerOptions security;  // the listening side's security, checked as srd-server's
    security.listen = options.listen;
    security.tls_cert_file = options.tls_cert_file;
    security.tls_key_file = options.tls_key_file;
    security.tls_client_ca_file = options.tls_client_ca_file;
    security.auth_token_file = options.auth_token_file;
    security.insecure = options.insecure;
    builder.AddListeningPort(options.listen, server_credentials(security), &port);
    builder.SetMaxReceiveMessageSize(options.max_message_bytes);
    builder.SetMaxSendMessageSize(options.max_message_bytes);
    builder.RegisterService(&service);
    server = builder.BuildAndStart();
    if (!server || port == 0) throw Error(ErrorKind::kFailedPrecondition, "cannot listen on " + options.listen);
    set_serving(false);  // until the shards are seen SERVING
    health = std::thread([this] {
      std::unique_lock lock(mutex);
      while (!stopping) {
        lock.unlock();
        const bool all = service.check_health();
        lock.lock();
        if (stopping) break;
        set_serving(all);
        wake.wait_for(lock, options.health_interval, [&] { return stopping; });
      }
    });
  }

  // The router is SERVING only while every shard is: a missing shard makes Retrieve partial and
  // its writes fail, so orchestration (readiness) should see it. Liveness should not follow it.
  void set_serving(bool serving) {
    server->GetHealthCheckService()->SetServingStatus(serving);
  }

  ~Impl() {
    {
      std::lock_guard lock(mutex);
      stopping = true;
    }
    wake.notify_all();
    health.join();
    server->Shutdown(std::chrono::system_clock::now() + options.shutdown_grace);
    server->Wait();
  }

  RouterOptions options;
  RouterService service;
  int port = 0;
  std::unique_ptr<grpc::Server> server;
  std::mutex mutex;
  std::condition_variable wake;
  bool stopping = false;
  std::thread health;
};

Router::Router(RouterOptions options) : impl_(std::make_unique<Impl>(std::move(options))) {}
Router::~Router() = default;

int Router::port() const { return impl_->port; }

std::string Router::address() const {
  const std::string& listen = impl_->options.listen;
  return listen.substr(0, listen.rfind(':')) + ":" + std::to_string(impl_->port);
}

}  // namespace srd::server
