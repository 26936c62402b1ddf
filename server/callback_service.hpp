#pragma once
// The gRPC surface of srd.v1.Srd (callback API): thin handlers that decode nothing themselves,
// call ShapeService, map its errors once (server/status.hpp mapped_status), record each request
// in RequestStats and log one line per request. Cheap calls (the store, the index, matches of
// stored features) run on gRPC's thread; mesh work (Ingest, inline meshes, consensus) runs on
// the FeaturePool, or is answered RESOURCE_EXHAUSTED when it is full. IngestStream computes up to
// ServerOptions::stream_window items at once (callback_service.cpp).

#include <mutex>
#include <string>
#include <utility>

#include <grpcpp/grpcpp.h>

#include "core/stopwatch.hpp"
#include "server/feature_pool.hpp"
#include "server/request_stats.hpp"
#include "server/shape_service.hpp"
#include "server/status.hpp"
#include "server/tsan_annotations.hpp"
#include "srd/v1/srd.grpc.pb.h"

namespace srd::server {

// The reactor of every unary handler: what ctx->DefaultReactor() does, with the hand-offs made
// visible to TSan (docs/design.md §6.9). srd reads the request and writes the response on its own
// thread (a gRPC thread or the pool's), then finish(); gRPC serialises the response on the thread
// that performs the Finish, and destroys both messages after OnDone on one of its threads.
// - A finish() before gRPC has bound the reactor (the handler has not returned yet: fast pool
//   work) is performed when it binds, on gRPC's thread. gRPC keeps that backlog under its own
//   mutex, which TSan cannot see, so this reactor keeps it under a std::mutex instead. It
//   overrides InternalBindCall, a private virtual that gRPC (1.51, Debian 12's) overrides only
//   in its own reactors and calls "not a public customization point": a newer gRPC must be
//   checked against it (TsanGate's pooled child and every Service test exercise it). The base's
//   backlog stays unused, so Finish must never be called on this reactor, only finish() (a
//   Finish before the bind would wait in the base's backlog forever).
// - finish() releases and OnDone acquires, so srd's accesses happen before the destruction; one
//   touching the messages after finish() is still reported (tests/tsan_gate.cpp).
// Inlineable like the default reactor (OnDone is trivial): OnDone runs on the thread that
// completes the call, without an executor hop.
class UnaryReactor final : public grpc::ServerUnaryReactor {
 public:
  // Built unrecorded: srd creates it and returns it to gRPC, whose threads read it (its vtable)
  // before any srd code runs on them, so no acquire can order them (server/tsan_annotations.hpp).
  static UnaryReactor* make() {
    SrdTsanIgnoreScope ignore;
    return new UnaryReactor;
  }

  void finish(grpc::Status status) {
    SRD_TSAN_RELEASE(this);
    grpc::ServerCallbackUnary* call = nullptr;
    {
      std::lock_guard lock(mutex_);
      if (call_ == nullptr) {
        backlog_ = std::move(status);
        finish_wanted_ = true;
        return;
      }
      call = call_;
    }
    call->Finish(std::move(status));
  }
  void OnDone() override {
    SRD_TSAN_ACQUIRE(this);
    delete this;
  }

 private:
  UnaryReactor() = default;

  void InternalBindCall(grpc::ServerCallbackUnary* call) override {
    bool finish = false;
    {
      std::lock_guard lock(mutex_);
      call_ = call;
      finish = finish_wanted_;
    }
    if (finish) call->Finish(std::move(backlog_));
  }
  bool InternalInlineable() override { return true; }

  std::mutex mutex_;
  grpc::ServerCallbackUnary* call_ = nullptr;  // under mutex_
  bool finish_wanted_ = false;                 // under mutex_
  grpc::Status backlog_;                       // written before finish_wanted_, read after
};

class SrdCallbackService final : public v1::Srd::CallbackService {
 public:
  // All three must outlive the service.
  SrdCallbackService(ShapeService& service, FeaturePool& pool, RequestStats& stats)
      : service_(service), pool_(pool), stats_(stats) {}

  // Validates and answers a stored id (skip_existing) at once, computes on the pool otherwise.
  grpc::ServerUnaryReactor* Ingest(grpc::CallbackServerContext* ctx, const v1::IngestRequest* request,
                                   v1::IngestResponse* response) override;
  grpc::ServerBidiReactor<v1::IngestRequest, v1::IngestStreamResponse>* IngestStream(
      grpc::CallbackServerContext* ctx) override;

  grpc::ServerUnaryReactor* Get(grpc::CallbackServerContext* ctx, const v1::GetRequest* request,
                                v1::GetResponse* response) override {
    return now(ctx, "Get", request->id(), [&] { service_.get(*request, *response); });
  }
  grpc::ServerUnaryReactor* List(grpc::CallbackServerContext* ctx, const v1::ListRequest* request,
                                 v1::ListResponse* response) override {
    return now(ctx, "List", request->page_token(), [&] { service_.list(*request, *response); });
  }
  grpc::ServerUnaryReactor* Delete(grpc::CallbackServerContext* ctx, const v1::DeleteRequest* request,
                                   v1::DeleteResponse* response) override {
    return now(ctx, "Delete", request->id(), [&] { service_.remove(*request, *response); });
  }
  grpc::ServerUnaryReactor* Match(grpc::CallbackServerContext* ctx, const v1::MatchRequest* request,
                                  v1::MatchResponse* response) override {
    const std::string id = ref_name(request->source()) + "->" + ref_name(request->target());
    auto work = [this, request, response] { service_.match(*request, *response); };
    // Inline meshes, consensus and dense maps are pool work (ShapeService::pool_work).
    return ShapeService::pool_work(*request) ? pooled(ctx, "Match", id, work) : now(ctx, "Match", id, work);
  }
  grpc::ServerUnaryReactor* Retrieve(grpc::CallbackServerContext* ctx, const v1::RetrieveRequest* request,
                                     v1::RetrieveResponse* response) override {
    auto work = [this, request, response] { service_.retrieve(*request, *response); };
    const std::string id = ref_name(request->query());
    return ShapeService::needs_features(*request) ? pooled(ctx, "Retrieve", id, work) : now(ctx, "Retrieve", id, work);
  }
  grpc::ServerUnaryReactor* Stats(grpc::CallbackServerContext* ctx, const v1::StatsRequest*,
                                  v1::StatsResponse* response) override {
    return now(ctx, "Stats", "", [&] {
      stats_.fill(*response);
      service_.stats(*response);
      response->set_ingest_in_flight(pool_.in_flight());
      response->set_ingest_workers(pool_.workers());
    });
  }
  // A stored shape's records as stored, and their import (srd rebalance); shape_service_export.cpp.
  grpc::ServerUnaryReactor* Export(grpc::CallbackServerContext* ctx, const v1::ExportRequest* request,
                                   v1::ExportResponse* response) override;
  grpc::ServerUnaryReactor* Import(grpc::CallbackServerContext* ctx, const v1::ImportRequest* request,
                                   v1::ImportResponse* response) override;

 private:
  class IngestStreamReactor;

  static std::string ref_name(const v1::ShapeRef& ref) { return ref.has_mesh() ? "<mesh>" : ref.id(); }

  // Records the request and, with log_requests, logs it.
  void log(const char* method, const std::string& id, const grpc::Status& status, double ms,
           const std::string& extra = {});

  // Runs `work` now (cheap calls: the store, the index, stored-feature matching).
  template <class Work>
  grpc::ServerUnaryReactor* now(grpc::CallbackServerContext* /*ctx*/, const char* method, const std::string& id, Work&& work) {
    const auto start = Clock::now();
    auto* reactor = UnaryReactor::make();
    const grpc::Status status = mapped_status(work);
    log(method, id, status, ms_since(start));
    reactor->finish(status);
    return reactor;
  }

  // Runs `work` on the feature pool (mesh work), or answers RESOURCE_EXHAUSTED when it is full.
  template <class Work>
  grpc::ServerUnaryReactor* pooled(grpc::CallbackServerContext* ctx, const char* method, std::string id, Work work) {
    const auto start = Clock::now();
    auto* reactor = UnaryReactor::make();
    const bool queued = pool_.try_submit([this, ctx, reactor, method, id, start, work = std::move(work)] {
      const grpc::Status status = ctx->IsCancelled()
                                      ? grpc::Status(grpc::StatusCode::CANCELLED, "cancelled before the work started")
                                      : mapped_status(work);
      log(method, id, status, ms_since(start));
      reactor->finish(status);
    });
    if (!queued) {
      const grpc::Status status(grpc::StatusCode::RESOURCE_EXHAUSTED, "feature computations at their limit; retry later");
      log(method, id, status, ms_since(start));
      reactor->finish(status);
    }
    return reactor;
  }

  ShapeService& service_;
  FeaturePool& pool_;
  RequestStats& stats_;
};

}  // namespace srd::server
